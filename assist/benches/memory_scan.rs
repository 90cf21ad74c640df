//! The hazard memory's phases on a synthetic flight, each timed on its own: a vehicle flying
//! down a corridor (walls 1.2 m to either side, the floor, a ceiling at 3 m, an end wall and
//! two thin poles) at 2 m/s, scanned at 20 Hz by a full-sphere grid turned a golden-ratio
//! fraction of its spacing each scan, with five 100 Hz control cycles per scan. Two sensors:
//! `thesis` (180 x 90 rays, about the thesis scenes' 8-11k returns) and `dense` (720 x 360, the
//! dense corridor's 160k).
//!
//! Phases: the digest ([`ScanDigest::new`]), taking it (the updates and the sweep,
//! [`HazardMemory::begin_digest`] and [`HazardMemory::advance`]), and per cycle the memory's
//! points and the assist's step on them ([`assist::step_on_memory`]). Prints microseconds per
//! scan or cycle, ns per return, and the mean cost per cycle with the scan work amortised over
//! its five cycles.
//!
//! `cargo bench -p assist --bench memory_scan [-- thesis|dense]`

use std::hint::black_box;
use std::time::Instant;

use assist::{
    step_on_memory, Assist, AssistConfig, AssistInput, Command, HazardMemory, MemorySettings, PointMotion, Region,
    ScanDigest, ScanView,
};
use nalgebra::{Point3, Vector3};

/// The corridor's surfaces: the first hit of a ray from `o` along unit `d` within `max_m`.
fn cast(o: &Point3<f64>, d: &Vector3<f64>, max_m: f64) -> Option<f64> {
    let mut best = max_m;
    let mut plane = |c: f64, oc: f64, dc: f64| {
        if dc.abs() > 1e-12 {
            let t = (c - oc) / dc;
            if t > 0.0 && t < best {
                best = t;
            }
        }
    };
    plane(1.2, o.y, d.y);
    plane(-1.2, o.y, d.y);
    plane(0.0, o.z, d.z);
    plane(3.0, o.z, d.z);
    plane(12.0, o.x, d.x);
    // Two poles 5 cm in radius, upright.
    for (px, py) in [(6.0, 0.3), (9.0, -0.4)] {
        let (fx, fy) = (o.x - px, o.y - py);
        let a = d.x * d.x + d.y * d.y;
        let b = fx * d.x + fy * d.y;
        let c = fx * fx + fy * fy - 0.05 * 0.05;
        let disc = b * b - a * c;
        if a > 1e-12 && disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            if t > 0.0 && t < best {
                best = t;
            }
        }
    }
    (best < max_m).then_some(best)
}

/// One scan from `origin`: `h x v` rays over the sphere, turned by `turn` of the spacing.
fn scan(origin: &Point3<f64>, h: usize, v: usize, turn: f64, range_m: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(h * v / 2);
    for i in 0..h {
        let az = (i as f64 + turn) / h as f64 * std::f64::consts::TAU;
        for j in 0..v {
            let el = ((j as f64 + turn) / v as f64 - 0.5) * std::f64::consts::PI;
            let d = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            if let Some(t) = cast(origin, &d, range_m) {
                out.push(origin + d * t);
            }
        }
    }
    out
}

const SCANS: usize = 40;
const CYCLES_PER_SCAN: usize = 5;

fn run(name: &str, h: usize, v: usize) {
    let config = AssistConfig::default();
    let settings = MemorySettings::of(&config);
    let mut memory = HazardMemory::new(settings);
    let mut assist = Assist::new(config.clone()).expect("default settings are valid");
    let velocity = Vector3::new(2.0, 0.0, 0.0);
    let golden = (5f64.sqrt() - 1.0) / 2.0;
    let scans: Vec<(Point3<f64>, Vec<Point3<f64>>)> = (0..SCANS)
        .map(|s| {
            let origin = Point3::new(s as f64 * 0.1, 0.0, 1.5);
            let turn = (s as f64 * golden).fract();
            let points = scan(&origin, h, v, turn, config.sensor_range_m);
            (origin, points)
        })
        .collect();
    let (mut digest_s, mut take_s, mut cycle_s, mut returns, mut handed) = (0.0, 0.0, 0.0, 0usize, 0usize);
    let mut points = Vec::new();
    let mut last_read: Option<Region> = None;
    let empty: Vec<PointMotion> = Vec::new();
    let mut spare: Option<ScanDigest> = None;
    for (s, (origin, positions)) in scans.iter().enumerate() {
        let time_s = s as f64 * 0.05;
        let t0 = Instant::now();
        // Remade from the last digest the memory finished with, as the flight cycle does.
        let mut digest = spare.take().unwrap_or_default();
        digest.remake(&settings, time_s, origin, positions, &empty);
        let t1 = Instant::now();
        memory.begin_digest(digest);
        memory.advance(usize::MAX);
        let t2 = Instant::now();
        spare = memory.take_finished().last();
        // The first quarter warms the memory up; only the rest is counted.
        let counted = s >= SCANS / 4;
        if counted {
            digest_s += (t1 - t0).as_secs_f64();
            take_s += (t2 - t1).as_secs_f64();
            returns += positions.len();
        }
        for c in 0..CYCLES_PER_SCAN {
            let cycle_time_s = time_s + c as f64 * 0.01;
            let position = origin + velocity * (c as f64 * 0.01);
            let input = AssistInput {
                command: Command::Velocity(velocity),
                vehicle_velocity_mps: velocity,
                points: &[],
                spread_m: 0.0,
                scan: ScanView::default(),
                ranges: assist::VerticalRanges::default(),
            };
            let t3 = Instant::now();
            let out =
                step_on_memory(&mut assist, &mut memory, &input, &position, cycle_time_s, &mut points, &mut last_read);
            black_box(out);
            if counted {
                cycle_s += t3.elapsed().as_secs_f64();
                handed += points.len();
            }
        }
    }
    let counted = (SCANS - SCANS / 4) as f64;
    let cycles = counted * CYCLES_PER_SCAN as f64;
    let per_scan = returns as f64 / counted;
    let (digest_us, take_us, cycle_us) = (digest_s / counted * 1e6, take_s / counted * 1e6, cycle_s / cycles * 1e6);
    let per_cycle_us = (digest_us + take_us) / CYCLES_PER_SCAN as f64 + cycle_us;
    println!(
        "| {name} | {per_scan:.0} | {:.0} | {digest_us:.0} us | {take_us:.0} us | {:.1} | {cycle_us:.0} us | {:.0} | {per_cycle_us:.0} us | {:.1} |",
        memory.stats().voxels,
        (digest_us + take_us) * 1e3 / per_scan,
        handed as f64 / cycles,
        per_cycle_us * 1e3 / per_scan,
    );
}

fn main() {
    let named: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let wanted = |n: &str| named.is_empty() || named.iter().any(|a| a == n);
    println!(
        "| sensor | returns per scan | voxels | digest per scan | taking it | scan ns per return | cycle work | points per cycle | per cycle | ns per return |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    if wanted("thesis") {
        run("thesis", 180, 90);
    }
    if wanted("dense") {
        run("dense", 720, 360);
    }
}
