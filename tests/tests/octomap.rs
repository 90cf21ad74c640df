//! Our occupancy octree against OctoMap 1.9 itself (Debian's liboctomap-dev, through
//! `tests/octomap/harness.cpp`): the same simulated scans inserted in both must give the same
//! occupied voxels, and each must read the other's `.bt` (and OctoMap our `.ot`).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use assist::octree::{OccupancyOctree, OccupancyParams};
use e2e::octomap::{agreement, build_harness, run, simulated_scans, write_scans, Scan};
use link::{Scene, VehicleCommand};
use nalgebra::Vector3;

/// Scans from the playground scene while the vehicle flies a loop.
fn playground_scans(count: usize) -> Vec<Scan> {
    let scene = Scene::load(&e2e::scene_path("playground")).unwrap();
    simulated_scans(&scene, count, |t| {
        let v = Vector3::new(1.2 * (0.4 * t).cos(), 1.2 * (0.4 * t).sin(), 0.2 * (0.7 * t).sin());
        VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: 0.3 }
    })
}

#[test]
fn our_map_and_octomaps_agree_voxel_for_voxel_and_read_each_others_files() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("octomap");
    std::fs::create_dir_all(&dir).unwrap();
    let harness = build_harness(&dir);
    let scans = playground_scans(30);
    let scan_file = dir.join("scans.bin");
    write_scans(&scan_file, &scans);

    for res in [0.1, 0.2] {
        let theirs_bt = dir.join(format!("octomap-{res}.bt"));
        let theirs =
            run(&harness, &["insert", &res.to_string(), scan_file.to_str().unwrap(), theirs_bt.to_str().unwrap()]);
        let mut ours = OccupancyOctree::new(OccupancyParams::new(res));
        for (origin, points) in &scans {
            ours.insert_scan(*origin, points);
        }
        let mine = ours.occupied_voxels();
        let agree = agreement(&mine, &theirs);
        println!(
            "resolution {res} m: {} occupied voxels ours, {} OctoMap's, agreement {:.4} %",
            mine.len(),
            theirs.len(),
            agree * 100.0
        );
        assert!(theirs.len() > 1000, "the scans see something: {}", theirs.len());
        assert!(agree >= 0.999, "agreement {:.4} % at {res} m", agree * 100.0);

        // OctoMap reads our .bt and .ot, we read its .bt.
        let ours_bt = dir.join(format!("ours-{res}.bt"));
        std::fs::write(&ours_bt, ours.to_bt()).unwrap();
        assert_eq!(run(&harness, &["read-bt", ours_bt.to_str().unwrap()]), mine, "OctoMap reading our .bt");
        let ours_ot = dir.join(format!("ours-{res}.ot"));
        std::fs::write(&ours_ot, ours.to_ot()).unwrap();
        assert_eq!(run(&harness, &["read-ot", ours_ot.to_str().unwrap()]), mine, "OctoMap reading our .ot");
        let read = OccupancyOctree::from_bt(&std::fs::read(&theirs_bt).unwrap()).unwrap();
        assert_eq!(read.occupied_voxels(), theirs, "we read OctoMap's .bt");
    }
}
