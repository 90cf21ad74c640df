//! The thesis's simulation scenarios (Figs. 4.2-4.10), flown end to end through the
//! simulator and the assist, each asserting the behaviour the thesis reports. The ablations
//! (Figs. 4.4a, 4.5a) assert what our simulator does; where that differs from the thesis the
//! test says so.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use app::Report;
use app::{Run, RunOptions};
use e2e::{fly, fly_with};

const SAFETY_M: f64 = 0.3;
const RADIUS_M: f64 = 0.35;

fn no_collision(r: &Report) {
    assert!(!r.collided, "{}: collided at {:?} ({})", r.scene, r.first_collision_s, r.closest);
    assert!(r.min_clearance_m > 0.0, "{}: clearance {}", r.scene, r.min_clearance_m);
}

fn stopped(r: &Report) {
    assert!(r.final_speed_mps < 0.05, "{}: still moving at {} m/s", r.scene, r.final_speed_mps);
}

/// Clearance from the vehicle's sphere to a plane `x = face` ahead of it at the end.
fn clearance_ahead(r: &Report, face_x: f64) -> f64 {
    face_x - r.final_position[0] - RADIUS_M
}

fn near_safety_distance(clearance_m: f64, what: &str) {
    assert!((clearance_m - SAFETY_M).abs() < 0.12, "{what}: clearance {clearance_m:.3} m, d_s = {SAFETY_M}");
}

#[test]
fn fig_4_2_stops_before_the_wall_at_the_safety_distance() {
    let r = fly("wall-ahead").report;
    no_collision(&r);
    stopped(&r);
    near_safety_distance(clearance_ahead(&r, 7.9), "wall-ahead");
    assert!(r.final_position[1].abs() < 0.05, "the symmetric wall does not push sideways: {:?}", r.final_position);
}

#[test]
fn fig_4_2_without_the_assist_the_same_stick_hits_the_wall() {
    let r = fly_with("wall-ahead", RunOptions { assist: Some(false), ..Default::default() }).report;
    assert!(r.collided, "the scene must be dangerous for the test above to mean anything");
}

#[test]
fn fig_4_3_slides_along_the_slope_and_enters_the_passage() {
    let r = fly("sloped-wall-passage").report;
    no_collision(&r);
    let [x, y, _] = r.final_position;
    assert!(x > 12.0, "got through the passage entrance at x = 8.5: x = {x}");
    assert!(y > 0.7 + RADIUS_M && y < 2.5 - RADIUS_M, "inside the passage (0.7 < y < 2.5): y = {y}");
}

fn in_the_corner(r: &Report) {
    no_collision(r);
    stopped(r);
    let ahead = clearance_ahead(r, 10.0);
    let right = r.final_position[1] - (-1.9) - RADIUS_M;
    assert!(ahead > 0.2 && ahead < 0.8, "{}: {ahead:.3} m from the wall ahead", r.scene);
    assert!(right > 0.2 && right < 0.8, "{}: {right:.3} m from the right wall", r.scene);
}

#[test]
fn fig_4_4b_slides_along_the_wall_and_stops_in_the_corner() {
    in_the_corner(&fly("corner").report);
}

#[test]
fn fig_4_4a_motion_direction_only_collides_as_the_thesis_reports() {
    let r = fly("corner-motion-only").report;
    assert!(r.collided, "observed and reported by the thesis: collision with the SEPF on the motion direction only");
}

#[test]
fn fig_4_4b_the_method_as_printed_collides_in_our_corner() {
    // Without our guards the max+min rule lets the side wall's points behind the vehicle cancel
    // the push of the wall ahead; the thesis reports a stop.
    let r = fly_with("corner", RunOptions { mode: Some(assist::AssistMode::Sepf), ..Default::default() }).report;
    assert!(r.collided, "observed: the literal method collides in the corner");
}

#[test]
fn fig_4_5b_passes_the_protrusion_without_touching_either_wall() {
    let r = fly("protrusion").report;
    no_collision(&r);
    assert!(r.final_position[0] > 12.0, "passed the protrusion (tip at x = 5.8): {:?}", r.final_position);
}

#[test]
fn fig_4_5a_command_direction_only_as_observed() {
    // The thesis reports a collision with the left wall; our simulator does not reproduce it:
    // the command SEPF's 1.5 m half-width covers the left wall from the side.
    let r = fly("protrusion-command-only").report;
    no_collision(&r);
    assert!(r.final_position[0] > 12.0);
}

#[test]
fn fig_4_6_slides_up_over_the_slope_then_stops_before_the_wall() {
    let r = fly("slope-yz").report;
    no_collision(&r);
    stopped(&r);
    assert!(r.final_position[2] > 2.5 + RADIUS_M, "climbed over the 2.5 m ramp: z = {}", r.final_position[2]);
    near_safety_distance(clearance_ahead(&r, 12.0), "slope-yz");
}

#[test]
fn fig_4_7_bypasses_the_crossing_obstacle() {
    let run = fly("moving-crossing");
    no_collision(&run.report);
    assert!(run.report.final_position[0] > 12.0, "got past the pillar's line at x = 6.5");
    assert_slowed_for_it(&run);
}

/// The vehicle really reacted: at some point it flew well below the commanded speed.
fn assert_slowed_for_it(run: &Run) {
    let slowest = run.trace.iter().skip(300).map(|s| s.velocity_mps.norm()).fold(f64::INFINITY, f64::min);
    assert!(slowest < 1.0, "{}: never slowed below {slowest} m/s", run.report.scene);
}

#[test]
fn fig_4_8_passes_the_diagonal_obstacle_then_stops_in_the_corner() {
    let run = fly("moving-diagonal");
    in_the_corner(&run.report);
}

#[test]
fn fig_4_9_avoids_two_moving_obstacles_then_stops_before_the_wall() {
    let run = fly("moving-two");
    no_collision(&run.report);
    stopped(&run.report);
    near_safety_distance(clearance_ahead(&run.report, 18.0), "moving-two");
    assert_slowed_for_it(&run);
}

#[test]
fn fig_4_10_gets_past_the_bobbing_slope() {
    let r = fly("moving-sloped").report;
    no_collision(&r);
    assert!(r.final_position[0] > 9.0, "beyond the slab at x = 7: {:?}", r.final_position);
}

#[test]
fn every_scene_is_dangerous_without_the_assist() {
    for name in [
        "wall-ahead",
        "sloped-wall-passage",
        "corner",
        "protrusion",
        "slope-yz",
        "moving-crossing",
        "moving-two",
        "moving-sloped",
    ] {
        let r = fly_with(name, RunOptions { assist: Some(false), ..Default::default() }).report;
        assert!(r.collided, "{name}: the stick alone must collide for the scene to test the assist");
    }
}

#[test]
fn runs_are_deterministic_and_faster_than_real_time() {
    let a = fly("wall-ahead").report;
    let b = fly("wall-ahead").report;
    assert_eq!(a.final_position, b.final_position);
    assert_eq!(a.min_clearance_m, b.min_clearance_m);
    assert!(a.realtime_factor > 1.0, "{} x real time", a.realtime_factor);
}

#[test]
fn stops_hold_with_a_noisy_late_coarse_sensor() {
    for name in ["wall-ahead", "corner", "moving-two"] {
        let path = e2e::scene_path(name);
        let mut scene = link::Scene::load(&path).unwrap();
        scene.sensor.noise_std_m = 0.03;
        scene.sensor.latency_s = 0.1;
        scene.sensor.horizontal_rays = 120;
        scene.sensor.vertical_rays = 60;
        let r = app::run_scene(&scene, &path, &RunOptions::default()).unwrap().report;
        no_collision(&r);
        stopped(&r);
        assert!(r.min_clearance_m > 0.2, "{name}: clearance {}", r.min_clearance_m);
    }
}

#[test]
fn beyond_the_thesis_the_map_protects_a_narrow_sensor_moving_sideways() {
    let path = e2e::scene_path("narrow-fov-side-wall");
    let scene = link::Scene::load(&path).unwrap();
    let with_map = app::run_scene(&scene, &path, &RunOptions::default()).unwrap().report;
    no_collision(&with_map);
    assert!(with_map.min_clearance_m > 0.2, "the mapped wall is kept off: {}", with_map.min_clearance_m);
    let mut latest_only = scene.clone();
    latest_only.assist.0.insert("use_map".into(), false.into());
    let without = app::run_scene(&latest_only, &path, &RunOptions::default()).unwrap().report;
    assert!(without.collided, "observed: the latest scan never shows the wall beside the vehicle");
}
