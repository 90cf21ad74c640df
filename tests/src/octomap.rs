//! OctoMap itself, through the C++ harness in `tests/octomap/harness.cpp`: building it against
//! the system's liboctomap-dev (pkg-config), the scan file it reads, and the voxel lists it
//! prints. Used by the map tests and the map benchmark.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use assist::octree::OcKey;
use link::{Scene, Simulator, VehicleCommand};

/// One scan: sensor origin and world points.
pub type Scan = ([f32; 3], Vec<[f32; 3]>);

/// Flies `scene` under `command(t)` until the sensor has delivered `count` scans, and returns
/// them as the octree takes them.
pub fn simulated_scans(scene: &Scene, count: usize, command: impl Fn(f64) -> VehicleCommand) -> Vec<Scan> {
    let mut sim = Simulator::new(scene);
    let mut scans = Vec::with_capacity(count);
    let mut t = 0.0;
    while scans.len() < count {
        sim.step(&command(t), 0.01);
        t += 0.01;
        if let Some(scan) = sim.take_scan() {
            scans.push(app::octree_scan(&scan));
        }
    }
    scans
}

/// Builds the harness into `dir` (once per call; a few seconds) and returns its path.
pub fn build_harness(dir: &Path) -> PathBuf {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("octomap/harness.cpp");
    let out = dir.join("octomap-harness");
    let flags = Command::new("pkg-config")
        .args(["--cflags", "--libs", "octomap"])
        .output()
        .expect("pkg-config (bash .ci/setup installs it)");
    assert!(flags.status.success(), "OctoMap not found by pkg-config: install liboctomap-dev (bash .ci/setup does)");
    let flags = String::from_utf8_lossy(&flags.stdout);
    let status = Command::new("c++")
        .args(["-O2", "-std=c++14", "-o"])
        .arg(&out)
        .arg(&source)
        .args(flags.split_whitespace())
        .status()
        .expect("a C++ compiler (build-essential)");
    assert!(status.success(), "building {}", source.display());
    out
}

/// Writes scans in the harness's format.
pub fn write_scans(path: &Path, scans: &[Scan]) {
    let mut out = Vec::new();
    out.extend_from_slice(&(scans.len() as u32).to_le_bytes());
    for (origin, points) in scans {
        for c in origin {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&(points.len() as u32).to_le_bytes());
        for p in points {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(&out))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

/// Runs the harness and parses the voxel keys it prints, sorted.
pub fn run(harness: &Path, args: &[&str]) -> Vec<OcKey> {
    let out = Command::new(harness).args(args).output().expect("run the harness");
    assert!(out.status.success(), "harness {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    let mut keys: Vec<OcKey> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: Vec<u16> = l.split_whitespace().map(|x| x.parse().expect("a key")).collect();
            OcKey([v[0], v[1], v[2]])
        })
        .collect();
    keys.sort_unstable();
    keys
}

/// Share of voxels in both lists among those in either.
pub fn agreement(a: &[OcKey], b: &[OcKey]) -> f64 {
    let (sa, sb): (std::collections::HashSet<_>, std::collections::HashSet<_>) =
        (a.iter().collect(), b.iter().collect());
    let union = sa.union(&sb).count();
    if union == 0 {
        return 1.0;
    }
    sa.intersection(&sb).count() as f64 / union as f64
}
