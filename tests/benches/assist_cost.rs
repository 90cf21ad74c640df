//! The assist's cost per control cycle, on the hazard memory against the latest scan alone (the
//! code before the memory, still `hazard_memory = false`), in the same run: each scene flown
//! headless both ways, the runner's own timing. Prints, per scene and way, the mean per cycle
//! with the scan work amortised in, the split (scan work per scan, cycle work per cycle), the
//! points handed to the assist per cycle, ns per raw return (the mean per cycle over the returns
//! of a scan), whether it collided, and the runner's real-time factor.
//!
//! `cargo bench -p e2e --bench assist_cost [-- SCENE ...] [--memory-only | --latest-only]`
//! (default: the thesis scenes and the dense corridor, both ways).

use app::{run_scene, RunOptions};
use link::Scene;

const SCENES: [&str; 9] = [
    "wall-ahead",
    "corner",
    "protrusion",
    "sloped-wall-passage",
    "slope-yz",
    "moving-approach",
    "moving-crossing",
    "moving-two",
    "dense-corridor",
];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let named: Vec<String> = args.iter().filter(|a| !a.starts_with("--")).cloned().collect();
    let ways: &[bool] = if args.iter().any(|a| a == "--memory-only") {
        &[true]
    } else if args.iter().any(|a| a == "--latest-only") {
        &[false]
    } else {
        &[false, true]
    };
    let scenes: Vec<String> = if named.is_empty() { SCENES.iter().map(|s| (*s).to_owned()).collect() } else { named };
    println!(
        "| scene | assist on | per cycle | scan work per scan | cycle work | points per cycle | returns per scan | ns per return | collided | real time |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for name in &scenes {
        let path = e2e::scene_path(name);
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        for &memory in ways {
            let mut flown = scene.clone();
            flown.assist.0.insert("hazard_memory".into(), memory.into());
            let r = run_scene(&flown, &path, &RunOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}")).report;
            println!(
                "| {name} | {} | {:.0} us | {:.0} us | {:.0} us | {:.0} | {:.0} | {:.1} | {} | {:.1}x |",
                if memory { "memory" } else { "latest scan" },
                r.assist_mean_us,
                r.assist_scan_mean_us,
                r.assist_cycle_mean_us,
                r.points_per_step,
                r.raw_points_per_scan,
                r.assist_mean_us * 1000.0 / r.raw_points_per_scan.max(1.0),
                r.collided,
                r.realtime_factor
            );
        }
    }
}
