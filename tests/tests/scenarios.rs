//! The thesis's simulation scenarios (Figs. 4.2-4.10), flown end to end through the
//! simulator and the assist, each asserting the behaviour the thesis reports, in mode `sepf`
//! (the method as printed) wherever it holds in our simulator, and in `sepf+guard` (the
//! default). Where the method as printed does not hold (the corner scenes) the test asserts
//! what we observe. The ablations (Figs. 4.4a, 4.5a, mode `guard`, `V_Dca` forced to zero)
//! assert what our simulator does; where that differs from the thesis the test says so.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use app::Report;
use app::{Run, RunOptions};
use assist::AssistMode;
use e2e::{fly, fly_with};

/// The method as printed and ours: the thesis's behaviour must hold in both.
const BOTH: [AssistMode; 2] = [AssistMode::Sepf, AssistMode::SepfGuard];

/// `scene` (from the file at `path`) flown headless with the default options.
fn report_of(scene: &link::Scene, path: &std::path::Path) -> Report {
    app::run_scene(scene, path, &RunOptions::default()).unwrap().report
}

fn fly_mode(name: &str, mode: AssistMode) -> Run {
    let run = fly_with(name, RunOptions { mode: Some(mode), ..Default::default() });
    assert_eq!(run.report.mode, mode.to_string());
    run
}

const SAFETY_M: f64 = 0.3;
const RADIUS_M: f64 = 0.35;

fn no_collision(r: &Report) {
    assert!(!r.collided, "{} ({}): collided at {:?} ({})", r.scene, r.mode, r.first_collision_s, r.closest);
    assert!(r.min_clearance_m > 0.0, "{} ({}): clearance {}", r.scene, r.mode, r.min_clearance_m);
}

fn stopped(r: &Report) {
    assert!(r.final_speed_mps < 0.05, "{} ({}): still moving at {} m/s", r.scene, r.mode, r.final_speed_mps);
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
    for mode in BOTH {
        let r = fly_mode("wall-ahead", mode).report;
        no_collision(&r);
        stopped(&r);
        near_safety_distance(clearance_ahead(&r, 7.9), &format!("wall-ahead ({mode})"));
        assert!(r.final_position[1].abs() < 0.05, "the symmetric wall does not push sideways: {:?}", r.final_position);
    }
}

#[test]
fn fig_4_2_without_the_assist_the_same_stick_hits_the_wall() {
    let r = fly_with("wall-ahead", RunOptions { assist: Some(false), ..Default::default() }).report;
    assert!(r.collided, "the scene must be dangerous for the test above to mean anything");
}

#[test]
fn fig_4_3_slides_along_the_slope_and_enters_the_passage() {
    for mode in BOTH {
        let r = fly_mode("sloped-wall-passage", mode).report;
        no_collision(&r);
        let [x, y, _] = r.final_position;
        assert!(x > 12.0, "{mode}: got through the passage entrance at x = 8.5: x = {x}");
        assert!(y > 0.7 + RADIUS_M && y < 2.5 - RADIUS_M, "{mode}: inside the passage (0.7 < y < 2.5): y = {y}");
    }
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
fn fig_4_4b_and_4_8_the_method_as_printed_collides_in_our_corner() {
    // Without our guards the max+min rule lets the side wall's points behind the vehicle cancel
    // the push of the wall ahead; the thesis reports a stop in both figures.
    for name in ["corner", "moving-diagonal"] {
        let r = fly_mode(name, AssistMode::Sepf).report;
        assert!(r.collided, "observed: the literal method collides in the corner of {name}");
        assert_eq!(r.closest, "obstacle[1]", "{name}: with the wall ahead");
    }
}

#[test]
fn fig_4_5b_passes_the_protrusion_without_touching_either_wall() {
    for mode in BOTH {
        let r = fly_mode("protrusion", mode).report;
        no_collision(&r);
        assert!(r.final_position[0] > 12.0, "{mode}: passed the protrusion (tip at x = 5.8): {:?}", r.final_position);
    }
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
    for mode in BOTH {
        let r = fly_mode("slope-yz", mode).report;
        no_collision(&r);
        stopped(&r);
        assert!(
            r.final_position[2] > 2.5 + RADIUS_M,
            "{mode}: climbed over the 2.5 m ramp: z = {}",
            r.final_position[2]
        );
        near_safety_distance(clearance_ahead(&r, 12.0), &format!("slope-yz ({mode})"));
    }
}

#[test]
fn fig_4_7_bypasses_the_crossing_obstacle() {
    for mode in BOTH {
        let run = fly_mode("moving-crossing", mode);
        no_collision(&run.report);
        assert!(run.report.final_position[0] > 12.0, "{mode}: got past the pillar's line at x = 6.5");
        // The pillar crosses x = 6.5 with nothing else near: the assist must have acted there.
        assert_turned_the_stick_before(&run, 8.0);
    }
}

/// The vehicle really reacted to what it met before `x_m` (before any final wall): somewhere
/// there the reference differed from the stick by more than 0.5 m/s. With the assist off it
/// never does.
fn assert_turned_the_stick_before(run: &Run, x_m: f64) {
    let most = run
        .trace
        .iter()
        .filter(|s| s.position_m.x < x_m)
        .map(|s| (s.reference_mps - s.command_mps).norm())
        .fold(0.0, f64::max);
    let r = &run.report;
    assert!(most > 0.5, "{} ({}): the reference never left the stick by more than {most:.3} m/s", r.scene, r.mode);
}

#[test]
fn fig_4_8_passes_the_diagonal_obstacle_then_stops_in_the_corner() {
    let run = fly("moving-diagonal");
    in_the_corner(&run.report);
}

#[test]
fn fig_4_9_avoids_two_moving_obstacles_then_stops_before_the_wall() {
    for mode in BOTH {
        let run = fly_mode("moving-two", mode);
        no_collision(&run.report);
        stopped(&run.report);
        near_safety_distance(clearance_ahead(&run.report, 18.0), &format!("moving-two ({mode})"));
        // The pillars cross x = 4.5 and x = 10.5; the wall's braking starts past x = 14.
        assert_turned_the_stick_before(&run, 13.0);
    }
}

#[test]
fn the_turn_check_fails_when_nothing_turns_the_stick() {
    let run = fly_with("moving-two", RunOptions { assist: Some(false), ..Default::default() });
    let caught = std::panic::catch_unwind(|| assert_turned_the_stick_before(&run, 13.0));
    assert!(caught.is_err(), "with the assist off the reference is the stick");
}

#[test]
fn fig_4_10_gets_past_the_bobbing_slope() {
    for mode in BOTH {
        let r = fly_mode("moving-sloped", mode).report;
        no_collision(&r);
        assert!(r.final_position[0] > 9.0, "{mode}: beyond the slab at x = 7: {:?}", r.final_position);
    }
}

#[test]
fn v_dca_alone_moves_a_hovering_vehicle_out_of_a_ball_s_way() {
    // No stick, no motion: no static SEPF (3.3.3). Only V_Dca (3.2.16) can act.
    let path = e2e::scene_path("moving-approach");
    let scene = link::Scene::load(&path).unwrap();
    let options = RunOptions { mode: Some(AssistMode::Sepf), ..Default::default() };
    let with = app::run_scene(&scene, &path, &options).unwrap().report;
    no_collision(&with);
    assert!(with.min_clearance_m > SAFETY_M, "kept clear of the ball: {} m", with.min_clearance_m);
    let mut without_v_dca = scene.clone();
    without_v_dca.assist.0.insert("moving_mu".into(), 1e-9.into());
    let without = app::run_scene(&without_v_dca, &path, &options).unwrap().report;
    assert!(without.collided, "observed: with V_Dca forced to zero the ball hits the hovering vehicle");
    let off = app::run_scene(&scene, &path, &RunOptions { assist: Some(false), ..Default::default() }).unwrap();
    assert!(off.report.collided, "the scene is dangerous");
}

#[test]
fn mode_guard_alone_keeps_the_safety_distance_in_the_thesis_scenes_once_it_allows_for_the_velocity_loop() {
    // The ablation: our guards without the SEPF. Allowing for the vehicle's velocity loop
    // (`velocity_lag_s`, 0.4 s, the simulator's), its stops end at d_s. Observed without that
    // allowance (the lag made negligible): no collision, but every stop ends well inside d_s,
    // 5-18 cm from the obstacle, because the vehicle follows the falling cap only with its lag.
    for name in ["wall-ahead", "corner", "slope-yz", "moving-two", "moving-approach"] {
        let r = fly_mode(name, AssistMode::Guard).report;
        no_collision(&r);
        assert!(r.min_clearance_m > SAFETY_M - 0.01, "{name}: guard alone kept {:.3} m", r.min_clearance_m);
        let path = e2e::scene_path(name);
        let mut scene = link::Scene::load(&path).unwrap();
        scene.assist.0.insert("velocity_lag_s".into(), 1e-6.into());
        let options = RunOptions { mode: Some(AssistMode::Guard), ..Default::default() };
        let unallowed = app::run_scene(&scene, &path, &options).unwrap().report;
        no_collision(&unallowed);
        assert!(
            unallowed.min_clearance_m < SAFETY_M - 0.1,
            "{name}: without the allowance the guard kept {:.3} m",
            unallowed.min_clearance_m
        );
    }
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
        let r = report_of(&scene, &path);
        no_collision(&r);
        stopped(&r);
        assert!(r.min_clearance_m > 0.2, "{name}: clearance {}", r.min_clearance_m);
    }
}

#[test]
fn beyond_the_thesis_the_memory_protects_a_narrow_sensor_moving_sideways() {
    let path = e2e::scene_path("narrow-fov-side-wall");
    let scene = link::Scene::load(&path).unwrap();
    let remembered = report_of(&scene, &path);
    no_collision(&remembered);
    assert!(remembered.min_clearance_m > 0.2, "the remembered wall is kept off: {}", remembered.min_clearance_m);
    let mut latest_only = scene.clone();
    latest_only.assist.0.insert("hazard_memory".into(), false.into());
    let without = report_of(&latest_only, &path);
    assert!(without.collided, "observed: the latest scan never shows the wall beside the vehicle");
}

/// A vertical rangefinder's surface kept in `scene_name`, where the ring sensor never sees it:
/// no collision, `d_s` kept (the stop distance is R_U + d_s from the centre, give or take the
/// rangefinder's 10 ms step) and the forward stick followed; with the assist's `key` off, or
/// the rangefinder taken away by `unfit`, the vehicle meets the `surface`.
fn kept_at_a_rangefinder(scene_name: &str, key: &str, surface: &str, unfit: impl Fn(&mut link::Scene)) {
    let path = e2e::scene_path(scene_name);
    let scene = link::Scene::load(&path).unwrap();
    let kept = report_of(&scene, &path);
    no_collision(&kept);
    assert!(kept.min_clearance_m > SAFETY_M - 0.02, "the {surface} is kept: {}", kept.min_clearance_m);
    assert!(kept.final_position[0] > 4.0, "the forward stick is followed: x = {}", kept.final_position[0]);
    let mut without = scene.clone();
    without.assist.0.insert(key.into(), false.into());
    let unkept = report_of(&without, &path);
    assert!(unkept.collided, "observed: the ring never sees the {surface} ({})", unkept.min_clearance_m);
    let mut blind = scene.clone();
    unfit(&mut blind);
    let blind = report_of(&blind, &path);
    assert!(blind.collided, "without its rangefinder there is no {surface} to keep ({})", blind.min_clearance_m);
}

#[test]
fn beyond_the_thesis_the_rangefinder_floor_keeps_a_ring_sensor_off_the_ground() {
    kept_at_a_rangefinder("ring-descent", "ground_floor", "floor", |s| s.vehicle.rangefinder_m = 0.0);
}

#[test]
fn beyond_the_thesis_an_upward_rangefinder_keeps_a_ring_sensor_off_the_roof() {
    kept_at_a_rangefinder("ring-ceiling", "overhead_ceiling", "ceiling", |s| s.vehicle.upward_rangefinder_m = 0.0);
}

#[test]
fn beyond_the_thesis_braking_comes_first_when_the_stick_reverses_during_a_brake() {
    // The velocity loop limits its acceleration as a whole: reversing the horizontal velocity
    // while the guard brakes leaves the braking a fraction of `a_max` unless the guard holds
    // the reversal back (before it did: 0.262 m from the floor, 0.102 m from the wall in
    // `guard`).
    for mode in [AssistMode::SepfGuard, AssistMode::Guard] {
        let descent = fly_mode("ring-reverse-descent", mode);
        no_collision(&descent.report);
        let r = &descent.report;
        assert!(r.min_clearance_m > SAFETY_M - 0.02, "{mode}: the floor is kept: {}", r.min_clearance_m);
        assert!(r.final_position[0] > 3.0, "{mode}: the forward stick is followed: x = {}", r.final_position[0]);
        let swerve = fly_mode("swerve-at-wall", mode);
        no_collision(&swerve.report);
        let r = &swerve.report;
        assert!(r.min_clearance_m > SAFETY_M - 0.02, "{mode}: the wall is kept off: {}", r.min_clearance_m);
        assert!(r.final_position[1] > 0.0, "{mode}: the swerve is followed: y = {}", r.final_position[1]);
    }
}
