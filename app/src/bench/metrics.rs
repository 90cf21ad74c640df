//! What one benchmark flight did, measured from its trace against the world's exact geometry.

use serde::Serialize;

use crate::runner::Flight;

/// Clearance above which a cycle counts as free space for the tracking error.
const FREE_SPACE_M: f64 = 2.0;
/// Stick above and speed below these for a cycle to count as stuck.
const STUCK_STICK_MPS: f64 = 0.5;
const STUCK_SPEED_MPS: f64 = 0.1;

/// One flight's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightMetrics {
    /// The sphere overlapped a surface.
    pub collided: bool,
    /// Smallest clearance, metres (negative when overlapping).
    pub min_clearance_m: f64,
    /// Cycles with the clearance below the safety distance.
    pub cycles_inside_safety: u64,
    /// How far inside the safety distance the flight got at worst (0 if never).
    pub deepest_inside_safety_m: f64,
    /// Distance flown along the stick over the distance the stick asked for.
    pub progress: f64,
    /// Mean |v - V_in| over cycles in free space (NaN when there were none).
    pub free_tracking_error_mps: f64,
    /// Time with the stick pushed and the vehicle standing.
    pub stuck_s: f64,
    /// Largest jerk, m/s³.
    pub peak_jerk_mps3: f64,
    /// Mean assist step, microseconds.
    pub assist_mean_us: f64,
}

/// Measures a finished flight; `safety_m` is `d_s`, `radius_m` is `R_U`.
pub fn measure(flight: &Flight, radius_m: f64, safety_m: f64) -> FlightMetrics {
    let trace = &flight.run.trace;
    let world = flight.sim.world();
    let dt = crate::runner::CONTROL_PERIOD_S;
    let mut cycles_inside = 0;
    let mut min_clearance = f64::INFINITY;
    let (mut along, mut asked) = (0.0, 0.0);
    let (mut free_error, mut free_cycles) = (0.0, 0usize);
    let mut stuck = 0usize;
    for s in trace {
        let clearance =
            world.at(s.time_s).clearance(&s.position_m, radius_m, true).map_or(f64::INFINITY, |c| c.distance_m);
        min_clearance = min_clearance.min(clearance);
        cycles_inside += u64::from(clearance < safety_m);
        let stick = s.command_mps.norm();
        if stick > 1e-6 {
            along += s.velocity_mps.dot(&(s.command_mps / stick)) * dt;
            asked += stick * dt;
        }
        if clearance > FREE_SPACE_M {
            free_error += (s.velocity_mps - s.command_mps).norm();
            free_cycles += 1;
        }
        stuck += usize::from(stick > STUCK_STICK_MPS && s.velocity_mps.norm() < STUCK_SPEED_MPS);
    }
    let accel: Vec<_> = trace.windows(2).map(|w| (w[1].velocity_mps - w[0].velocity_mps) / dt).collect();
    let peak_jerk = accel.windows(2).map(|w| ((w[1] - w[0]) / dt).norm()).fold(0.0, f64::max);
    let report = &flight.run.report;
    FlightMetrics {
        collided: report.collided,
        min_clearance_m: min_clearance.min(report.min_clearance_m),
        cycles_inside_safety: cycles_inside,
        deepest_inside_safety_m: (safety_m - min_clearance).max(0.0),
        progress: if asked > 0.0 { along / asked } else { 1.0 },
        free_tracking_error_mps: if free_cycles > 0 { free_error / free_cycles as f64 } else { f64::NAN },
        stuck_s: stuck as f64 * dt,
        peak_jerk_mps3: peak_jerk,
        assist_mean_us: report.assist_mean_us,
    }
}
