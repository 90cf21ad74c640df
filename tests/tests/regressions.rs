//! The safety benchmark's worst flights (`groundstation bench safety --seed 1 --export DIR`),
//! kept as scenes under `assets/scenes/regressions/`: in each the thesis's method as printed
//! collides and the default `sepf+guard` does not. Thin poles head-on (`--seed 2`) show what an
//! interleaved scan pattern buys, and two scenes document a known limit: a pole a fixed grid
//! resolves too late (its rays straddle the pole's bearing, so it is never hit until close),
//! where the hazard memory cannot help, having nothing to remember.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use app::{run_scene, RunOptions};
use assist::AssistMode;
use e2e::{fly_with, scene_path};
use link::Scene;

const GUARDED: [&str; 5] = [
    "sloped-wall-behind-wall",
    "boxes-behind-wall",
    "sloped-wall-diagonal",
    "closed-corner-diagonal",
    "closed-corner-behind-wall",
];

fn flown(name: &str, mode: AssistMode) -> app::Report {
    fly_with(&format!("regressions/{name}"), RunOptions { mode: Some(mode), ..Default::default() }).report
}

#[test]
fn the_default_survives_what_the_method_as_printed_does_not() {
    for name in GUARDED {
        let literal = flown(name, AssistMode::Sepf);
        assert!(literal.collided, "{name}: mode sepf collides (observed)");
        let guarded = flown(name, AssistMode::SepfGuard);
        assert!(!guarded.collided, "{name}: sepf+guard collided at {:?}", guarded.first_collision_s);
        assert!(guarded.min_clearance_m > 0.2, "{name}: clearance {}", guarded.min_clearance_m);
    }
}

#[test]
fn known_limit_a_thin_pole_seen_too_late_still_collides() {
    // 96 x 32 rays are 3.75 degrees apart: a 6-14 cm pole is resolved only within about 1-2 m,
    // less than the 2.3 m the vehicle needs to stop from 2 m/s. When this starts passing, the
    // guard or the sensor got better: move the scene to the list above.
    let r = flown("thin-pole-head-on", AssistMode::SepfGuard);
    assert!(r.collided, "observed: the default collides with the unresolved pole");
}

/// Flies a regression scene in the default mode with its sensor's `interleave` set as given.
fn pole_flight(name: &str, interleave: bool) -> app::Report {
    let path = scene_path(&format!("regressions/{name}"));
    let mut scene = Scene::load(&path).unwrap();
    scene.sensor.interleave = interleave;
    run_scene(&scene, &path, &RunOptions::default()).unwrap().report
}

/// Flies a regression scene in the default mode with the hazard memory as given.
fn remembering(name: &str, memory: bool) -> app::Report {
    let path = scene_path(&format!("regressions/{name}"));
    let mut scene = Scene::load(&path).unwrap();
    scene.assist.0.insert("hazard_memory".into(), memory.into());
    run_scene(&scene, &path, &RunOptions::default()).unwrap().report
}

#[test]
fn known_limit_a_pole_between_fixed_rays_is_not_seen_in_time_memory_or_not() {
    // Issue 16's pole: 10 cm, dead ahead, 2-degree fixed grid, full stick. The rays at +-1 degree
    // first touch it at 2.9 m, and the vehicle needs about 3 m to stop from 2 m/s: it stops
    // centimetres from the pole with or without the memory (observed 34 mm both ways since the
    // guard allows for the velocity loop's lag, 3.6 and 4.0 mm before), 27 cm inside d_s. When
    // this starts failing, the sensor or the guard got better. With `resolve_width_m` the speed
    // is capped for it instead (the next test).
    let safety_m = 0.3;
    for memory in [true, false] {
        let r = remembering("pole-ahead-fixed-grid", memory);
        assert!(!r.collided, "memory {memory}: collided at {:?}", r.first_collision_s);
        assert!(r.min_clearance_m < safety_m - 0.05, "memory {memory}: clearance {}", r.min_clearance_m);
    }
    // The same flight on an interleaved grid sees the pole from afar.
    let path = scene_path("regressions/pole-ahead-fixed-grid");
    let mut scene = Scene::load(&path).unwrap();
    scene.sensor.interleave = true;
    let interleaved = run_scene(&scene, &path, &RunOptions::default()).unwrap().report;
    assert!(interleaved.min_clearance_m > safety_m - 0.05, "interleaved: {}", interleaved.min_clearance_m);
}

#[test]
fn thin_poles_head_on_need_an_interleaved_scan() {
    for name in ["thin-pole-at-nearest", "thin-poles-at-nearest"] {
        let fixed = pole_flight(name, false);
        assert!(fixed.collided, "{name}: a fixed 2-degree grid misses the pole until too late (observed)");
        let interleaved = pole_flight(name, true);
        assert!(!interleaved.collided, "{name}: interleaved collided at {:?}", interleaved.first_collision_s);
        assert!(interleaved.min_clearance_m > 0.25, "{name}: clearance {}", interleaved.min_clearance_m);
    }
}

#[test]
fn a_fixed_grid_keeps_the_safety_distance_from_posts_as_thin_as_its_speed_is_capped_for() {
    // The known limits above, with `resolve_width_m` set to each scene's thinnest pole: the
    // horizontal speed is capped so that a vehicle first seeing such a pole, where the rays are
    // sure to return it, can still stop short of d_s. Every pole is then kept off, on the fixed
    // grids that collide or come within millimetres without the cap.
    let safety_m = 0.3;
    for (name, width_m) in [
        ("pole-ahead-fixed-grid", 0.1),
        ("thin-pole-at-nearest", 0.06),
        ("thin-poles-at-nearest", 0.06),
        ("thin-pole-head-on", 0.12),
    ] {
        let path = scene_path(&format!("regressions/{name}"));
        let mut scene = Scene::load(&path).unwrap();
        scene.sensor.interleave = false;
        let poles = scene.obstacle.iter().filter(|o| o.shape == link::scene::ShapeKind::Cylinder);
        let thinnest_m = poles.map(|o| 2.0 * o.size[0]).fold(f64::INFINITY, f64::min);
        assert!(thinnest_m >= width_m, "{name}: the cap is for {width_m} m, the thinnest pole is {thinnest_m} m");
        scene.assist.0.insert("resolve_width_m".into(), width_m.into());
        let r = run_scene(&scene, &path, &RunOptions::default()).unwrap().report;
        assert!(!r.collided, "{name}: collided at {:?}", r.first_collision_s);
        assert!(r.min_clearance_m > safety_m - 0.05, "{name}: clearance {}", r.min_clearance_m);
    }
}

#[test]
fn a_forward_camera_keeps_off_what_it_never_saw_when_motion_out_of_its_view_is_limited() {
    // A 90 x 60-degree camera in a corridor: the SEPF pushes the vehicle away from the walls
    // ahead, backward and sideways, into a stretch of wall behind the start that the camera
    // never looked at. Limited to no horizontal motion out of the field of view (PX4's
    // `CP_GO_NO_DATA` off), the guard keeps it in what was seen.
    let path = scene_path("regressions/corridor-behind-camera");
    let scene = Scene::load(&path).unwrap();
    let default = run_scene(&scene, &path, &RunOptions::default()).unwrap().report;
    assert!(default.collided, "observed: by default the wall it never saw is hit");
    let mut limited = scene.clone();
    limited.assist.0.insert("unseen_speed_mps".into(), 0.0.into());
    let r = run_scene(&limited, &path, &RunOptions::default()).unwrap().report;
    assert!(!r.collided, "collided at {:?}", r.first_collision_s);
    assert!(r.min_clearance_m > 0.28, "clearance {}", r.min_clearance_m);
    assert!(r.final_position[0] > 1.0, "it still follows the stick forward: x = {}", r.final_position[0]);
}
