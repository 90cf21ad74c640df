//! The renderer's memory stays flat however many frames it draws: a frame of every primitive
//! (points coloured each way, voxels, lines, meshes, shells) drawn 400 times off-screen, and the
//! process's resident memory after a 100-frame warm-up may not grow by more than 16 MB.
//!
//! On lavapipe, vertex shaders that branched on a uniform grew the process by 150-330 kB every
//! frame (about 100 MB over this test); this is the test that fails if one comes back.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use nalgebra::{Isometry3, Point3, Vector3};
use render::scene::{Arrow, Grid, Point, PointColoring, PointSize, Solid, SolidShape, Vehicle, Voxel};
use render::{render_to_image, Camera, CameraMode, RenderContext, Renderer, SceneFrame};

fn resident_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

fn frame(k: usize) -> SceneFrame {
    let points = (0..20_000 + k % 13)
        .map(|i| {
            let a = i as f32 * 0.01 + k as f32 * 0.001;
            Point { position: [a.cos() * 5.0, a.sin() * 5.0, (i % 30) as f32 * 0.1], value: k as f32 * 0.01 }
        })
        .collect();
    let coloring = match k % 3 {
        0 => PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
        1 => PointColoring::Age { color: [1.0, 0.8, 0.2, 1.0], decay_s: 1.0 },
        _ => PointColoring::Flat([1.0, 1.0, 1.0, 1.0]),
    };
    SceneFrame {
        time_s: k as f32 * 0.01,
        points,
        point_coloring: coloring,
        point_size: if k.is_multiple_of(2) { PointSize::Pixels(3.0) } else { PointSize::Metres(0.05) },
        voxels: (0..5000)
            .map(|i| Voxel { center: [(i % 50) as f32 * 0.1, (i / 50) as f32 * 0.1, 0.05], size_m: 0.1 })
            .collect(),
        grid: Some(Grid { half_extent_m: 10.0, spacing_m: 1.0 }),
        vehicle: Some(Vehicle {
            position: Point3::new(0.0, 0.0, 1.5),
            attitude: nalgebra::UnitQuaternion::identity(),
            radius_m: 0.35,
        }),
        arrows: vec![Arrow {
            origin: Point3::new(0.0, 0.0, 1.5),
            vector: Vector3::new(1.0, 0.0, 0.0),
            color: [1.0, 0.0, 0.0, 1.0],
            width: 1.0,
        }],
        solids: vec![Solid {
            shape: SolidShape::Box { half_extents_m: Vector3::new(0.5, 1.0, 1.0) },
            pose: Isometry3::translation(3.0, 0.0, 1.0),
            color: [0.5, 0.5, 0.6, 0.4],
        }],
        path: (0..100).map(|i| Point3::new(f64::from(i) * 0.05, 0.0, 1.5)).collect(),
        ..Default::default()
    }
}

#[test]
fn drawing_frame_after_frame_keeps_memory_flat() {
    let ctx = RenderContext::headless().unwrap_or_else(|e| panic!("{e}"));
    let renderer = Renderer::new(&ctx);
    let camera = Camera::place(
        CameraMode::Orbit { target: Point3::new(2.0, 0.0, 1.0), yaw_rad: -2.4, pitch_rad: 0.45, distance_m: 9.0 },
        Point3::origin(),
        0.0,
    );
    let mut warm = 0;
    for k in 0..400 {
        render_to_image(&ctx, &renderer, &frame(k), &camera, 320, 240).unwrap();
        if k == 99 {
            warm = resident_kb();
        }
    }
    let end = resident_kb();
    let grown_mb = (end.saturating_sub(warm)) as f64 / 1024.0;
    eprintln!("resident after warm-up {warm} kB, after 400 frames {end} kB: +{grown_mb:.1} MB");
    assert!(grown_mb < 16.0, "the renderer grew by {grown_mb:.1} MB over 300 frames");
}
