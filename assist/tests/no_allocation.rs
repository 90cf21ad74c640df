//! The assist's control cycle on the hazard memory allocates nothing once its buffers have
//! grown: a console flies it a hundred times a second for hours, and an allocation there is
//! time the cycle does not control and memory that may not come back.
//!
//! A vehicle hovers 1.5 m from a wall with the stick toward it (the SEPF and the braking guard
//! both bind), a floor below, and two returns of a moving object crossing ahead, so the moving
//! SEPF, the forbidden directions and the guard's solves all run. After warm-up scans, every
//! heap block made during further cycles (`step_on_memory`: the walk, the step, the guards) is
//! counted with `dhat`'s allocator, for every mode, with velocity and with angle commands. The
//! scan work is not counted: a chunk the memory makes or drops allocates or frees its tables.

use assist::{
    build_avoidance, step_on_memory, AssistConfig, AssistInput, AssistMode, Command, HazardMemory, MemorySettings,
    PointMotion, Region, ScanDigest, ScanView, VerticalRanges,
};
use nalgebra::{Point3, Vector3};

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

/// One scan from `origin`: a wall at x = 1.5 (y, z within 3 m) and the floor at z = 0, on an
/// `h x v` grid turned by `turn` of its spacing; then the moving object's two returns.
fn scan(origin: &Point3<f64>, turn: f64) -> (Vec<Point3<f64>>, Vec<PointMotion>) {
    let (h, v) = (90, 45);
    let mut points = Vec::new();
    for i in 0..h {
        let az = (i as f64 + turn) / h as f64 * std::f64::consts::TAU;
        for j in 0..v {
            let el = ((j as f64 + turn) / v as f64 - 0.5) * std::f64::consts::PI;
            let d = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let mut best = 5.0f64;
            if d.x > 1e-9 {
                let t = (1.5 - origin.x) / d.x;
                let p = origin + d * t;
                if p.y.abs() < 3.0 && p.z < 3.0 {
                    best = best.min(t);
                }
            }
            if d.z < -1e-9 {
                best = best.min(-origin.z / d.z);
            }
            if best < 5.0 {
                points.push(origin + d * best);
            }
        }
    }
    let mut motions = vec![PointMotion::default(); points.len()];
    for k in 0..2 {
        points.push(Point3::new(0.9, 0.4 + 0.1 * k as f64, 1.5));
        motions.push(PointMotion { velocity_mps: Vector3::new(0.0, -1.0, 0.0), object_id: Some(7) });
    }
    (points, motions)
}

/// What the warm cycles of one method made: heap blocks, cycles counted, the guard's
/// constraints summed over them, and whether every counted cycle avoided the moving object.
struct Warm {
    blocks: u64,
    cycles: usize,
    constraints: usize,
    moving_seen: bool,
}

/// Flies `mode` with velocity or angle commands (`angle`) for 60 scans of five cycles each, and
/// counts what the cycles from the twentieth scan on made (a buffer may still grow while the
/// turning grid finds the most points and constraints at once; by then it has).
fn warm_cycles(mode: AssistMode, angle: bool) -> Warm {
    let config = AssistConfig { mode, ..AssistConfig::default() };
    let settings = MemorySettings::of(&config);
    let mut memory = HazardMemory::new(settings);
    let mut avoidance = build_avoidance(config).expect("default settings are valid");
    let origin = Point3::new(0.0, 0.0, 1.5);
    let golden = (5f64.sqrt() - 1.0) / 2.0;
    let (mut points, mut last_read, mut spare) = (Vec::new(), None::<Region>, None::<ScanDigest>);
    let velocity = Vector3::new(0.4, 0.0, 0.0);
    let stick = Vector3::new(2.0, 0.3, 0.0);
    let command = if angle { Command::Angle(stick / 2.0) } else { Command::Velocity(stick) };
    let mut warm = Warm { blocks: 0, cycles: 0, constraints: 0, moving_seen: true };
    for s in 0..60 {
        let time_s = s as f64 * 0.05;
        let (positions, motions) = scan(&origin, (s as f64 * golden).fract());
        let mut digest = spare.take().unwrap_or_default();
        digest.remake(&settings, time_s, &origin, &positions, &motions);
        memory.begin_digest(digest);
        memory.advance(usize::MAX);
        spare = memory.take_finished().last();
        for c in 0..5 {
            let input = AssistInput {
                command,
                vehicle_velocity_mps: velocity,
                points: &[],
                spread_m: 0.0,
                scan: ScanView::default(),
                ranges: VerticalRanges::default(),
            };
            let before = dhat::HeapStats::get().total_blocks;
            let (out, nearest) = step_on_memory(
                avoidance.as_mut(),
                &mut memory,
                &input,
                &origin,
                time_s + c as f64 * 0.01,
                &mut points,
                &mut last_read,
            );
            let made = dhat::HeapStats::get().total_blocks - before;
            assert!(nearest.is_some(), "the wall is remembered");
            // The first scans grow the buffers; from the twentieth on nothing may be made.
            if s >= 20 {
                warm.blocks += made;
                warm.cycles += 1;
                warm.constraints += out.brake_constraints;
                warm.moving_seen &= !out.moving.is_empty();
            }
        }
    }
    warm
}

#[test]
fn a_cycle_on_the_memory_allocates_nothing_once_warm() {
    let profiler = dhat::Profiler::builder().testing().build();
    let modes = [
        AssistMode::SepfGuard,
        AssistMode::Sepf,
        AssistMode::Guard,
        AssistMode::None,
        AssistMode::Px4Cp,
        AssistMode::Cbf,
        AssistMode::Hocbf,
    ];
    let (mut report, mut allocated) = (Vec::new(), false);
    for mode in modes {
        for angle in [false, true] {
            let warm = warm_cycles(mode, angle);
            if mode == AssistMode::SepfGuard {
                assert!(warm.constraints > 0, "the guard bound in these cycles ({mode}, angle {angle})");
                assert!(warm.moving_seen, "the moving object is avoided ({mode}, angle {angle})");
            }
            assert!(warm.cycles > 0);
            allocated |= warm.blocks > 0;
            let command = if angle { "angle" } else { "velocity" };
            report.push(format!("{mode}, {command} commands: {} blocks in {} cycles", warm.blocks, warm.cycles));
        }
    }
    drop(profiler);
    assert!(!allocated, "heap blocks made after warm-up:\n{}", report.join("\n"));
}
