//! The console binary as the window tests run it: on `$DISPLAY` when there is one, else under
//! `xvfb-run` (installed by `.ci/setup`).

/// A command that runs `groundstation` where a window can open.
pub fn console() -> std::process::Command {
    let bin = env!("CARGO_BIN_EXE_groundstation");
    if std::env::var_os("DISPLAY").is_some() {
        std::process::Command::new(bin)
    } else {
        let mut c = std::process::Command::new("xvfb-run");
        c.args(["-a", "-s", "-screen 0 1280x900x24", bin]);
        c
    }
}
