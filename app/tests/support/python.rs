//! The Python the interop tests run: `GROUNDSTATION_PYTHON`, else the virtualenv `.ci/test`
//! makes in the target folder, with the tools no one here wrote (the MCAP readers, Ray).
//! Neither is a failure that says how to get one, never a skip.

/// The Python with the packages of `tests/python/requirements.txt`.
pub fn python_with_tools() -> std::path::PathBuf {
    if let Some(python) = std::env::var_os("GROUNDSTATION_PYTHON") {
        return python.into();
    }
    let venv = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("../mcap-venv/bin/python");
    assert!(
        venv.exists(),
        "no Python with the interop tools: run `bash .ci/test` (it makes {}), or make one: \
         python3 -m venv V && V/bin/pip install -r tests/python/requirements.txt, then set GROUNDSTATION_PYTHON=V/bin/python",
        venv.display()
    );
    venv
}
