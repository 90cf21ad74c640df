//! The sharded benchmark across a Ray cluster: `assets/scripts/bench_ray.py` fans the shards out
//! as tasks of a local cluster with two workers (Ray from PyPI, `tests/python/requirements.txt`),
//! and the merged summary equals one unsharded run's.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/python.rs"]
mod python;

use std::process::Command;

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("bench-ray");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The summaries without the timing figure, the one thing that differs between runs.
fn untimed(path: &std::path::Path) -> serde_json::Value {
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for summary in value.as_array_mut().expect("a list of summaries") {
        summary.as_object_mut().unwrap().remove("assist_mean_us").expect("a timing field");
    }
    value
}

#[test]
fn shards_flown_as_ray_tasks_merge_into_the_summary_of_one_run() {
    let python = python::python_with_tools();
    let has_ray = Command::new(&python).args(["-c", "import ray"]).output().unwrap();
    assert!(
        has_ray.status.success(),
        "{} cannot import ray: install tests/python/requirements.txt into it ({})",
        python.display(),
        String::from_utf8_lossy(&has_ray.stderr).trim()
    );
    let binary = env!("CARGO_BIN_EXE_groundstation");
    let bench = ["--flights", "6", "--seed", "4", "--modes", "none,sepf+guard"];
    let (merged, single, parts) = (tmp("merged.json"), tmp("single.json"), tmp("parts"));
    let script = format!("{}/../assets/scripts/bench_ray.py", env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(&python)
        .arg(&script)
        .args(["--shards", "3", "--local-cpus", "2", "--shared-binary", "--binary", binary])
        .args(["--parts-dir", parts.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--"])
        .args(bench)
        .env("RAY_ADDRESS", "")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("merged from 3 parts"));
    for k in 1..=3 {
        assert!(parts.join(format!("part-{k}-of-3.json")).exists(), "part {k}");
    }
    let run = Command::new(binary)
        .args(["bench", "safety"])
        .args(bench)
        .args(["--out", single.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(untimed(&merged), untimed(&single));
}
