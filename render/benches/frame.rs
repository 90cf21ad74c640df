//! Off-screen frame time at 1280x720 on whatever adapter the machine has (lavapipe here):
//! an empty frame (grid only), 100k and 1M points, and 100k voxels, each reported as a ratio to
//! the empty frame measured in the same run; and the upload cost per frame of a changing cloud
//! (what `PointRenderer::prepare` spends on a fresh buffer each frame).
//!
//! A frame is `Renderer::draw` into a persistent target plus a wait for the GPU to finish; no
//! readback, so the figures are the renderer's, not the copy's.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Point3;
use render::points::PointRenderer;
use render::scene::{Point, PointColoring, PointSize, Voxel};
use render::{Camera, CameraMode, RenderContext, Renderer, SceneFrame, Target};

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;

fn cloud(n: usize) -> Vec<Point> {
    // A deterministic shell of points around the camera target, like a scan of a room.
    (0..n)
        .map(|i| {
            let t = i as f32 * 0.618_034;
            let z = 1.0 - 2.0 * ((i as f32 + 0.5) / n as f32);
            let r = (1.0 - z * z).sqrt();
            let d = 6.0 + (t * 7.0).sin();
            Point {
                position: [
                    d * r * (t * std::f32::consts::TAU).cos(),
                    d * r * (t * std::f32::consts::TAU).sin(),
                    1.5 + 2.0 * z,
                ],
                value: 0.0,
            }
        })
        .collect()
}

fn voxels(n: usize) -> Vec<Voxel> {
    let side = (n as f64).cbrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
            Voxel { center: [x as f32 * 0.1 - 2.0, y as f32 * 0.1 - 2.0, z as f32 * 0.1], size_m: 0.1 }
        })
        .collect()
}

struct Bench {
    ctx: RenderContext,
    renderer: Renderer,
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
    camera: Camera,
}

impl Bench {
    fn new() -> Self {
        let ctx = RenderContext::headless().unwrap_or_else(|e| panic!("{e}"));
        let renderer = Renderer::new(&ctx);
        let texture = |format, usage| {
            ctx.target_texture("bench target", format, WIDTH, HEIGHT, usage).create_view(&Default::default())
        };
        let color = texture(ctx.color_format, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let depth = texture(ctx.depth_format, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let camera = Camera::place(
            CameraMode::Orbit { target: Point3::new(0.0, 0.0, 1.0), yaw_rad: 2.3, pitch_rad: 0.5, distance_m: 14.0 },
            Point3::origin(),
            0.0,
        );
        Self { ctx, renderer, color, depth, camera }
    }

    fn frame(&self, scene: &SceneFrame) {
        let target = Target { color: &self.color, depth: &self.depth, width: WIDTH, height: HEIGHT };
        self.renderer.draw(&self.ctx, scene, &self.camera, &target);
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("the GPU finishes");
    }
}

/// Median seconds of `runs` calls.
fn median_s(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[runs / 2]
}

fn main() {
    let bench = Bench::new();
    println!("adapter: {} ({:?})", bench.ctx.adapter_info.name, bench.ctx.adapter_info.backend);
    let empty = SceneFrame::default();
    let with_points = |n| SceneFrame { points: cloud(n), point_size: PointSize::Pixels(2.0), ..Default::default() };
    let with_voxels = |n| SceneFrame { voxels: voxels(n), ..Default::default() };
    let cases: Vec<(&str, SceneFrame, usize)> = vec![
        ("empty (grid)", empty, 21),
        ("100k points", with_points(100_000), 11),
        ("1M points", with_points(1_000_000), 5),
        ("100k voxels", with_voxels(100_000), 7),
    ];
    println!("\nframe at {WIDTH}x{HEIGHT}, median");
    println!("{:>14} {:>10} {:>12} {:>8}", "scene", "ms", "x empty", "fps");
    let mut empty_s = 0.0;
    for (name, scene, runs) in &cases {
        let s = median_s(*runs, || bench.frame(black_box(scene)));
        if empty_s == 0.0 {
            empty_s = s;
        }
        println!("{:>14} {:>10.2} {:>11.1}x {:>8.1}", name, s * 1e3, s / empty_s, 1.0 / s);
    }
    let points = PointRenderer::new(&bench.ctx);
    println!("\nupload of a changing cloud (new storage buffer + copy), median");
    for n in [100_000usize, 1_000_000] {
        let mut cloud = cloud(n);
        let s = median_s(11, || {
            cloud[0].value += 1.0;
            black_box(points.prepare(
                &bench.ctx,
                &cloud,
                PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
                PointSize::Pixels(2.0),
                [0.0; 4],
            ));
        });
        println!(
            "{:>10} points {:>8.2} ms {:>8.1} ns/point {:>8.2} GB/s",
            n,
            s * 1e3,
            s * 1e9 / n as f64,
            (n * 16) as f64 / s / 1e9
        );
    }
}
