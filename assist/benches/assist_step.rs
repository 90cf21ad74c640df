//! `assist_step` at 1k-300k points with both static SEPFs active, next to two baselines on the
//! same points in the same run: `assist::scalar`, the plain scalar implementation (shape and
//! frame once per step, unit vectors, `n = 4` by multiplication; the main baseline), and
//! `assist::naive`, the literal transcription (spherical angles by `atan2`/`acos`, radii by
//! `powf`, the shape rebuilt per point).
//!
//! Two clouds, both seeded: `ball`, points uniform in the sensor's 5 m ball (most of a real
//! scan lies outside the narrow shells), and `near`, every point within 1.5 m (inside the outer
//! shells: the fast path's worst case). Every point carries a velocity, as the simulator's scans
//! do: zero for the static world, and one point in 16 belongs to an object closing at 1 m/s, so
//! the moving-obstacle pass (3.2) runs too (in all three, by the same per-object code). After
//! criterion's own report the bench prints a table of ns/point and both speed-ups, timed again
//! on the same data, for the SEPF alone (mode `sepf`, what the baselines compute) and with our
//! guards (mode `sepf+guard`, the default).

use std::hint::black_box;
use std::time::Instant;

use assist::{Assist, AssistConfig, AssistInput, AssistMode, Command, ObstaclePoint};
use criterion::{BenchmarkId, Criterion, Throughput};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 300_000];

fn cloud(n: usize, radius_m: f64, seed: u64) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    while points.len() < n {
        let p = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let r2 = p.norm_squared();
        if r2 <= 1.0 && r2 > 1e-6 {
            points.push(p * radius_m);
        }
    }
    points
}

fn command() -> Vector3<f64> {
    Vector3::new(2.0, 0.0, 0.0)
}

fn velocity() -> Vector3<f64> {
    Vector3::new(1.2, 0.6, 0.1)
}

/// The cloud as a scan gives it: every point with a velocity, one in 16 moving.
fn scan(positions: &[Vector3<f64>]) -> Vec<ObstaclePoint> {
    positions
        .iter()
        .enumerate()
        .map(|(i, &offset_m)| {
            if i % 16 == 0 {
                ObstaclePoint { offset_m, velocity_mps: Some(Vector3::new(-1.0, 0.0, 0.0)), object_id: Some(1) }
            } else {
                ObstaclePoint { offset_m, velocity_mps: Some(Vector3::zeros()), object_id: Some(0) }
            }
        })
        .collect()
}

fn fast(assist: &mut Assist, points: &[ObstaclePoint]) -> Vector3<f64> {
    let out = assist.step(&AssistInput {
        command: Command::Velocity(command()),
        vehicle_velocity_mps: velocity(),
        points,
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    debug_assert_eq!(out.shells.len(), 2);
    out.reference
}

fn scalar(config: &AssistConfig, points: &[ObstaclePoint]) -> Vector3<f64> {
    assist::scalar::reference(config, &command(), &velocity(), points).0
}

fn naive(config: &AssistConfig, points: &[ObstaclePoint]) -> Vector3<f64> {
    assist::naive::reference(config, &command(), &velocity(), points)
}

struct Case {
    name: &'static str,
    radius_m: f64,
}

const CASES: [Case; 2] = [Case { name: "ball", radius_m: 5.0 }, Case { name: "near", radius_m: 1.5 }];

fn bench(c: &mut Criterion) {
    let config = AssistConfig { mode: AssistMode::Sepf, ..Default::default() };
    for case in &CASES {
        let mut group = c.benchmark_group(format!("assist_step/{}", case.name));
        group.sample_size(10);
        for &n in &SIZES {
            let points = scan(&cloud(n, case.radius_m, n as u64));
            let mut assist = Assist::new(config.clone()).expect("default config is valid");
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new("fast", n), &points, |b, p| {
                b.iter(|| fast(&mut assist, black_box(p)))
            });
            group.bench_with_input(BenchmarkId::new("scalar", n), &points, |b, p| {
                b.iter(|| scalar(&config, black_box(p)))
            });
            group.bench_with_input(BenchmarkId::new("naive", n), &points, |b, p| {
                b.iter(|| naive(&config, black_box(p)))
            });
        }
        group.finish();
    }
}

/// Median seconds of `runs` calls of `f`.
fn median_s(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[runs / 2]
}

fn summary() {
    println!("\nassist_step summary (median of repeated runs, one core, both SEPFs, 1 point in 16 moving)");
    println!(
        "{:>11} {:>6} {:>8} {:>9} {:>11} {:>13} {:>12} {:>10} {:>10} {:>7}",
        "mode",
        "cloud",
        "points",
        "fast ms",
        "fast ns/pt",
        "scalar ns/pt",
        "naive ns/pt",
        "vs scalar",
        "vs naive",
        "active"
    );
    for mode in [AssistMode::Sepf, AssistMode::SepfGuard] {
        let config = AssistConfig { mode, ..Default::default() };
        for case in &CASES {
            for &n in &SIZES {
                let points = scan(&cloud(n, case.radius_m, n as u64));
                let mut assist = Assist::new(config.clone()).expect("a valid config");
                let out = assist.step(&AssistInput {
                    command: Command::Velocity(command()),
                    vehicle_velocity_mps: velocity(),
                    points: &points,
                    scan: Default::default(),
                    spread_m: 0.0,
                    ranges: assist::VerticalRanges::default(),
                });
                for baseline in [scalar(&config, &points), naive(&config, &points)] {
                    assert!(
                        (out.reference - baseline).norm() < 1e-6 || out.guard_removed.norm() > 0.0,
                        "fast and a baseline disagree: {} vs {baseline}",
                        out.reference
                    );
                }
                let runs = if n >= 100_000 { 15 } else { 101 };
                let fast_s = median_s(runs, || {
                    black_box(fast(&mut assist, black_box(&points)));
                });
                let scalar_s = median_s(runs, || {
                    black_box(scalar(&config, black_box(&points)));
                });
                let naive_s = median_s(runs.min(15), || {
                    black_box(naive(&config, black_box(&points)));
                });
                println!(
                    "{:>11} {:>6} {:>8} {:>9.3} {:>11.2} {:>13.2} {:>12.2} {:>9.1}x {:>9.1}x {:>7}",
                    mode.name(),
                    case.name,
                    n,
                    fast_s * 1e3,
                    fast_s * 1e9 / n as f64,
                    scalar_s * 1e9 / n as f64,
                    naive_s * 1e9 / n as f64,
                    scalar_s / fast_s,
                    naive_s / fast_s,
                    out.active_points
                );
            }
        }
    }
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    bench(&mut criterion);
    criterion.final_summary();
    summary();
}
