//! Off-screen pictures of thesis scenarios, held against goldens in `tests/snapshots/`. They run
//! on whatever adapter the machine has (Mesa's lavapipe in CI); a missing adapter fails.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use app::picture;
use app::CameraChoice;
use app::{fly, RunOptions};
use e2e::snapshot::assert_snapshot;
use link::Scene;
use render::{CameraMode, RenderContext, Renderer};

const WIDTH: u32 = 320;
const HEIGHT: u32 = 180;

/// A shipped scene flown headless to `at_s`.
fn flown(scene_name: &str, at_s: f64, options: &RunOptions) -> (Scene, app::Flight) {
    let path = e2e::scene_path(scene_name);
    let scene = Scene::load(&path).unwrap();
    let flight = fly(&scene, &path, options, at_s).unwrap();
    (scene, flight)
}

fn shot(name: &str, scene_name: &str, at_s: f64, camera: CameraChoice, options: RunOptions) {
    let (scene, flight) = flown(scene_name, at_s, &options);
    let image = picture(&scene, &flight, camera, WIDTH, HEIGHT).unwrap_or_else(|e| panic!("{e:#}"));
    assert_snapshot(name, &image);
}

#[test]
fn wall_ahead_mid_flight_with_shells_and_arrows() {
    shot("wall-ahead-4s-orbit", "wall-ahead", 4.0, CameraChoice::Orbit, RunOptions::default());
}

#[test]
fn corner_from_above() {
    shot("corner-12s-top", "corner", 12.0, CameraChoice::Top, RunOptions::default());
}

#[test]
fn moving_obstacle_from_behind() {
    shot("moving-crossing-4s-follow", "moving-crossing", 4.0, CameraChoice::Follow, RunOptions::default());
}

#[test]
fn map_of_the_passage() {
    let options = RunOptions { map_voxel_m: Some(0.2), ..Default::default() };
    shot("passage-map-12s-orbit", "sloped-wall-passage", 12.0, CameraChoice::Orbit, options);
}

#[test]
fn close_up_of_the_shells() {
    let (scene, flight) = flown("wall-ahead", 3.0, &RunOptions::default());
    let ctx = RenderContext::headless().unwrap_or_else(|e| panic!("{e}"));
    let renderer = Renderer::new(&ctx);
    let state = flight.sim.state();
    let mut frame = app::scene_frame(&flight.picture(&scene));
    frame.shell_wireframe = true;
    let camera = render::Camera::place(
        CameraMode::Orbit { target: state.position_m, yaw_rad: 1.9, pitch_rad: 0.35, distance_m: 4.0 },
        state.position_m,
        0.0,
    );
    let image = render::render_to_image(&ctx, &renderer, &frame, &camera, WIDTH, HEIGHT).unwrap();
    assert!(frame.shells.len() >= 2, "command and motion shells are in use");
    assert_snapshot("wall-ahead-3s-shells-closeup", &image);
}

#[test]
fn a_picture_missing_any_one_element_fails_its_golden() {
    // corner-12s-top: mid-slide into the corner, seen from above, every element on screen.
    let (scene, flight) = flown("corner", 12.0, &RunOptions::default());
    let ctx = RenderContext::headless().unwrap_or_else(|e| panic!("{e}"));
    let renderer = Renderer::new(&ctx);
    let state = flight.sim.state();
    let camera = app::view::camera(CameraChoice::Top, state.position_m, state.yaw_rad());
    let full = app::scene_frame(&flight.picture(&scene));
    let golden = image::open(e2e::snapshot::snapshot_dir().join("corner-12s-top.png")).unwrap().to_rgba8();
    let render =
        |frame: &render::SceneFrame| render::render_to_image(&ctx, &renderer, frame, &camera, WIDTH, HEIGHT).unwrap();
    assert!(e2e::snapshot::matches(&render(&full), &golden), "the whole picture is the golden");
    let without = |name: &str, f: &dyn Fn(&mut render::SceneFrame)| {
        let mut frame = full.clone();
        f(&mut frame);
        assert_ne!(frame, full, "{name}: the picture has it to lose");
        let image = render(&frame);
        let failing = e2e::snapshot::failing_pixels(&image, &golden).unwrap().len();
        eprintln!("without the {name}: {failing} pixels differ");
        assert!(
            !e2e::snapshot::matches(&image, &golden),
            "without the {name} it still matches the golden ({failing} pixels differ)"
        );
    };
    without("arrows", &|f| f.arrows.clear());
    without("vehicle", &|f| f.vehicle = None);
    without("path", &|f| f.path.clear());
    without("shells", &|f| f.shells.clear());
    without("obstacles", &|f| f.solids.clear());
    without("points", &|f| f.points.clear());
    without("legend", &|f| f.overlay.clear());
}
