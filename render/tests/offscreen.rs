//! Off-screen rendering on whatever adapter the machine has (lavapipe in CI). A missing
//! adapter fails with the reason, it does not skip.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};
use render::scene::{
    Arrow, HalfShell, Point, PointColoring, PointSize, Segment, ShellGeometry, ShellKind, Solid, SolidShape, Vehicle,
    Voxel,
};
use render::{render_to_image, Camera, CameraMode, RenderContext, Renderer, SceneFrame};

fn setup() -> (RenderContext, Renderer) {
    let ctx = RenderContext::headless().unwrap_or_else(|e| panic!("{e}"));
    let renderer = Renderer::new(&ctx);
    (ctx, renderer)
}

fn camera() -> Camera {
    Camera::place(
        CameraMode::Orbit { target: Point3::new(2.0, 0.0, 1.0), yaw_rad: -2.4, pitch_rad: 0.45, distance_m: 9.0 },
        Point3::origin(),
        0.0,
    )
}

fn differs_from_background(img: &image::RgbaImage, scene: &SceneFrame) -> usize {
    let bg = scene.background.map(|c| {
        // sRGB encode, as the target stores it.
        let c = if c <= 0.0031308 { c * 12.92 } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
        (c * 255.0).round() as i32
    });
    img.pixels().filter(|p| (0..3).any(|k| (p.0[k] as i32 - bg[k]).abs() > 8)).count()
}

#[test]
fn an_empty_scene_is_the_background_and_a_grid_is_not() {
    let (ctx, renderer) = setup();
    let empty = SceneFrame { grid: None, ..Default::default() };
    let img = render_to_image(&ctx, &renderer, &empty, &camera(), 64, 48).unwrap();
    assert_eq!((img.width(), img.height()), (64, 48));
    assert_eq!(differs_from_background(&img, &empty), 0);
    let grid = SceneFrame::default();
    let img = render_to_image(&ctx, &renderer, &grid, &camera(), 64, 48).unwrap();
    assert!(differs_from_background(&img, &grid) > 50);
}

fn shell() -> ShellGeometry {
    let half = |a, b, c| HalfShell { a_m: a, b_m: b, c_m: c, n: 4.0 };
    ShellGeometry {
        kind: ShellKind::Command,
        center: Point3::new(0.0, 0.0, 1.5),
        world_from_local: Matrix3::identity(),
        inner_front: half(1.2, 0.65, 0.65),
        inner_back: half(0.65, 0.65, 0.65),
        outer_front: half(5.0, 1.5, 1.0),
        outer_back: half(1.5, 1.5, 1.0),
    }
}

fn busy_scene() -> SceneFrame {
    let points = (0..2000)
        .map(|i| {
            let t = i as f32 * 0.01;
            Point { position: [4.0, t.sin() * 3.0, 1.0 + t.cos()], value: 0.0 }
        })
        .collect();
    SceneFrame {
        points,
        voxels: vec![Voxel { center: [5.0, 2.0, 0.5], size_m: 0.5 }],
        shells: vec![shell()],
        shell_wireframe: true,
        arrows: vec![Arrow {
            origin: Point3::new(0.0, 0.0, 1.5),
            vector: Vector3::new(2.0, 0.0, 0.0),
            color: [1.0, 0.0, 0.0, 1.0],
            width: 1.0,
        }],
        path: vec![Point3::new(-2.0, 0.0, 1.5), Point3::new(0.0, 0.0, 1.5)],
        solids: vec![Solid {
            shape: SolidShape::Box { half_extents_m: Vector3::new(0.1, 3.0, 2.0) },
            pose: Isometry3::translation(6.0, 0.0, 2.0),
            color: [0.6, 0.6, 0.7, 0.5],
        }],
        vehicle: Some(Vehicle {
            position: Point3::new(0.0, 0.0, 1.5),
            attitude: UnitQuaternion::identity(),
            radius_m: 0.35,
        }),
        ..Default::default()
    }
}

#[test]
fn every_primitive_draws_and_rendering_is_repeatable() {
    let (ctx, renderer) = setup();
    let scene = busy_scene();
    let a = render_to_image(&ctx, &renderer, &scene, &camera(), 160, 120).unwrap();
    let b = render_to_image(&ctx, &renderer, &scene, &camera(), 160, 120).unwrap();
    assert_eq!(a, b, "deterministic settings give identical pictures");
    let bare = SceneFrame::default();
    let plain = render_to_image(&ctx, &renderer, &bare, &camera(), 160, 120).unwrap();
    assert!(differs_from_background(&a, &scene) > differs_from_background(&plain, &bare) + 500);
}

#[test]
fn bad_input_renders_without_panics_or_validation_errors() {
    let (ctx, renderer) = setup();
    let nan = f64::NAN;
    let mut degenerate = shell();
    degenerate.inner_front.a_m = 0.0;
    degenerate.outer_back.n = nan;
    let mut broken_frame = shell();
    broken_frame.world_from_local[(0, 0)] = nan;
    let scene = SceneFrame {
        points: vec![
            Point { position: [f32::NAN, 0.0, 1.0], value: 0.0 },
            Point { position: [1.0, f32::INFINITY, 0.0], value: 0.0 },
        ],
        point_coloring: PointColoring::Age { color: [1.0; 4], decay_s: 0.0 },
        point_size: PointSize::Metres(-1.0),
        voxels: vec![Voxel { center: [f32::NAN, 0.0, 0.0], size_m: 0.2 }],
        shells: vec![degenerate, broken_frame],
        arrows: vec![
            Arrow { origin: Point3::origin(), vector: Vector3::zeros(), color: [1.0; 4], width: 1.0 },
            Arrow { origin: Point3::new(nan, 0.0, 0.0), vector: Vector3::x(), color: [1.0; 4], width: 1.0 },
        ],
        path: vec![Point3::new(nan, 0.0, 0.0), Point3::origin()],
        vehicle: Some(Vehicle {
            position: Point3::new(nan, 0.0, 0.0),
            attitude: UnitQuaternion::identity(),
            radius_m: 0.0,
        }),
        ..Default::default()
    };
    for (w, h) in [(0, 0), (0, 10), (10, 0), (1, 1), (33, 17)] {
        let img = render_to_image(&ctx, &renderer, &scene, &camera(), w, h).unwrap();
        assert_eq!((img.width(), img.height()), (w, h));
    }
    let empty = SceneFrame { points: Vec::new(), ..Default::default() };
    render_to_image(&ctx, &renderer, &empty, &camera(), 8, 8).unwrap();
}

#[test]
fn points_fade_with_age_and_size_follows_the_unit() {
    let (ctx, renderer) = setup();
    let cloud = |value: f32| {
        (0..200).map(|i| Point { position: [4.0, -1.0 + i as f32 * 0.01, 1.0], value }).collect::<Vec<_>>()
    };
    let scene = |value, size| SceneFrame {
        time_s: 10.0,
        grid: None,
        points: cloud(value),
        point_coloring: PointColoring::Age { color: [1.0, 1.0, 1.0, 1.0], decay_s: 2.0 },
        point_size: size,
        ..Default::default()
    };
    let lit =
        |s: &SceneFrame| differs_from_background(&render_to_image(&ctx, &renderer, s, &camera(), 96, 64).unwrap(), s);
    let fresh = lit(&scene(10.0, PointSize::Pixels(3.0)));
    let old = lit(&scene(7.0, PointSize::Pixels(3.0)));
    assert!(fresh > 20, "fresh points are drawn: {fresh}");
    assert_eq!(old, 0, "points older than the decay time are gone");
    let big = lit(&scene(10.0, PointSize::Metres(1.0)));
    assert!(big > 2 * fresh, "1 m points at 9 m (about 6 px here) are wider than 3 px ones: {big} vs {fresh}");
}

/// Pixels whose `channel` (0 red, 1 green, 2 blue) leads both others by more than 60.
fn dominated_by(img: &image::RgbaImage, channel: usize) -> usize {
    img.pixels()
        .filter(|p| {
            let c = p.0.map(i32::from);
            (0..3).filter(|k| *k != channel).all(|k| c[channel] > c[k] + 60)
        })
        .count()
}

#[test]
fn arrows_read_at_a_glance_over_the_shells_from_far_away() {
    use render::scene::colors;
    let (ctx, renderer) = setup();
    let origin = Point3::new(0.0, 0.0, 1.5);
    let arrows = vec![
        Arrow { origin, vector: Vector3::new(0.1, 1.0, 0.3), color: colors::COMMAND, width: 1.0 },
        Arrow { origin, vector: Vector3::new(0.9, -0.6, 0.0), color: colors::VELOCITY, width: 1.0 },
        Arrow { origin, vector: Vector3::new(1.0, 0.0, 0.4), color: colors::REFERENCE, width: 1.0 },
    ];
    let vehicle = Vehicle { position: origin, attitude: UnitQuaternion::identity(), radius_m: 0.35 };
    // The console's and pictures' orbit distance, 11 m, at 960 x 540: a 2.5 cm shaft would be
    // one pixel wide, 1 m/s is 42 pixels long.
    let far = Camera::place(
        CameraMode::Orbit { target: origin, yaw_rad: -2.0, pitch_rad: 0.5, distance_m: 11.0 },
        origin,
        0.0,
    );
    let with =
        SceneFrame { shells: vec![shell()], arrows: arrows.clone(), vehicle: Some(vehicle), ..Default::default() };
    let without = SceneFrame { arrows: Vec::new(), ..with.clone() };
    let a = render_to_image(&ctx, &renderer, &with, &far, 960, 540).unwrap();
    let b = render_to_image(&ctx, &renderer, &without, &far, 960, 540).unwrap();
    if let Some(dir) = std::env::var_os("SAVE_PICTURES") {
        a.save(std::path::Path::new(&dir).join("arrows.png")).unwrap();
        let crop = image::imageops::crop_imm(&a, 400, 190, 200, 150).to_image();
        let big = image::imageops::resize(&crop, 800, 600, image::imageops::FilterType::Nearest);
        big.save(std::path::Path::new(&dir).join("arrows-crop.png")).unwrap();
    }
    // Each arrow on its own: the pixels it changes, over the shells and around the vehicle.
    for (arrow, name) in arrows.iter().zip(["V_in", "v_r", "V_ref"]) {
        let one = SceneFrame { arrows: vec![*arrow], ..with.clone() };
        let img = render_to_image(&ctx, &renderer, &one, &far, 960, 540).unwrap();
        let changed =
            img.pixels().zip(b.pixels()).filter(|(p, q)| (0..3).any(|k| p.0[k].abs_diff(q.0[k]) > 30)).count();
        assert!(changed > 150, "{name}: the arrow changes {changed} pixels");
    }
    for (channel, name) in [(1, "V_ref green"), (2, "v_r blue")] {
        let (n_with, n_without) = (dominated_by(&a, channel), dominated_by(&b, channel));
        assert!(n_with > n_without + 80, "{name}: {n_with} pixels with the arrows, {n_without} without");
    }
    // Drawn over the translucent shells, untinted: the green arrow's brightest pixel is the
    // pure lit colour, not a mix with the red shell.
    let greenest =
        a.pixels().map(|p| p.0.map(i32::from)).filter(|c| c[1] > c[0] + 60 && c[1] > c[2] + 60).map(|c| c[0]).min();
    assert!(greenest.is_some_and(|r| r < 90), "green untinted by the red shell: red channel {greenest:?}");
    // The vehicle keeps its size on screen far away: at 25 m it would cover a fifth of its
    // pixels at 11 m; with the floor it covers about as many.
    let vehicle_px = |distance_m: f64| {
        let camera =
            Camera::place(CameraMode::Orbit { target: origin, yaw_rad: -2.0, pitch_rad: 0.5, distance_m }, origin, 0.0);
        let bare = SceneFrame { shells: Vec::new(), arrows: Vec::new(), ..with.clone() };
        let empty = SceneFrame { vehicle: None, ..bare.clone() };
        let v = render_to_image(&ctx, &renderer, &bare, &camera, 960, 540).unwrap();
        let e = render_to_image(&ctx, &renderer, &empty, &camera, 960, 540).unwrap();
        v.pixels().zip(e.pixels()).filter(|(p, q)| p != q).count()
    };
    let (near, far_px) = (vehicle_px(11.0), vehicle_px(25.0));
    assert!(far_px * 10 > near * 7, "the vehicle covers {near} pixels at 11 m, {far_px} at 25 m");
}

#[test]
fn overlay_text_and_panels_land_where_they_are_placed_over_everything() {
    use render::scene::Overlay;
    let (ctx, renderer) = setup();
    let red = [1.0, 0.1, 0.1, 1.0];
    let width = render::text::text_width_px("V_in", 20.0);
    // Over a busy 3-D scene: the overlay is drawn last, not depth-tested against it.
    let mut scene = busy_scene();
    scene.overlay = vec![
        Overlay::Panel { min_px: [4.0, 4.0], size_px: [width + 12.0, 28.0], color: [0.0, 0.0, 0.0, 1.0] },
        Overlay::Text { at_px: [10.0, 8.0], text: "V_in".into(), height_px: 20.0, color: red },
    ];
    let img = render_to_image(&ctx, &renderer, &scene, &camera(), 160, 120).unwrap();
    // Pixel centres inside the panel.
    let inside = |x: u32, y: u32| x >= 4 && (x as f32 + 0.5) < 16.0 + width && (4..32).contains(&y);
    let mut text = 0;
    for (x, y, p) in img.enumerate_pixels() {
        let reddish = p.0[0] > 150 && p.0[1] < 90 && p.0[2] < 90;
        if inside(x, y) {
            // The panel is opaque black; only the glyphs (and their antialiased edges) are red on
            // it: red over black keeps green and blue equal and below red.
            assert!(p.0[1].abs_diff(p.0[2]) <= 2 && p.0[0] >= p.0[1], "({x}, {y}): {:?}", p.0);
            text += usize::from(reddish);
        }
    }
    assert!(text > 40, "the text's pixels: {text}");
    // The same scene without the overlay differs only inside the panel.
    scene.overlay.clear();
    let plain = render_to_image(&ctx, &renderer, &scene, &camera(), 160, 120).unwrap();
    let outside_changed =
        img.enumerate_pixels().filter(|(x, y, p)| !inside(*x, *y) && plain.get_pixel(*x, *y) != *p).count();
    assert_eq!(outside_changed, 0);
    let inside_changed =
        img.enumerate_pixels().filter(|(x, y, p)| inside(*x, *y) && plain.get_pixel(*x, *y) != *p).count();
    assert!(inside_changed > 500, "{inside_changed}");
}

#[test]
fn a_segment_is_drawn_where_it_lies() {
    let (ctx, renderer) = setup();
    let empty = SceneFrame { grid: None, ..Default::default() };
    // A vertical line from 2.5 m to the ground in front of the camera's target.
    let color = render::scene::colors::RANGEFINDER;
    let segment = Segment { a: Point3::new(2.0, 0.0, 2.5), b: Point3::new(2.0, 0.0, 0.0), color };
    let drawn = SceneFrame { segments: vec![segment], ..empty.clone() };
    let (w, h) = (320, 240);
    let line = render_to_image(&ctx, &renderer, &drawn, &camera(), w, h).unwrap();
    let changed = differs_from_background(&line, &drawn);
    // About a pixel wide, as tall as 2.5 m is on screen at 9 m (a few dozen pixels).
    assert!((30..600).contains(&changed), "the line changes {changed} pixels");
    // In its colour (amber: sRGB about 249, 218, 108).
    let amber = line.pixels().filter(|p| p.0[0] > 200 && p.0[1] > 170 && p.0[2] < 150).count();
    assert!(amber * 2 >= changed, "{amber} of {changed} pixels amber");
    // Beside the target, where nothing else is drawn: the columns it covers are few.
    let columns = (0..w).filter(|&x| (0..h).any(|y| line.get_pixel(x, y).0[0] > 120)).count();
    assert!(columns <= 4, "a vertical line covers {columns} columns");
    // A segment that is not finite is dropped.
    let nan = Segment { a: Point3::new(f64::NAN, 0.0, 1.0), ..segment };
    let dropped = SceneFrame { segments: vec![nan], ..empty.clone() };
    let img = render_to_image(&ctx, &renderer, &dropped, &camera(), w, h).unwrap();
    assert_eq!(differs_from_background(&img, &dropped), 0);
}
