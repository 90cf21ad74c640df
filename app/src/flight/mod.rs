//! The bottom layer of the application: one control cycle and everything it owns, used by every
//! driver above (the headless runner, the console's control loop, the replay player, what-if,
//! log pictures). Nothing here imports another of app's modules.
//!
//! - `cycle`: [`FlightCycle`], the per-cycle sequence (scan, assist, reference, command, record).
//! - `phase`: take-off, flying, landing and the emergency stop, and what each demands.
//! - `angle`: the thesis's angle mode.
//! - `held`: the newest scan, held in the world frame between deliveries, and a new scan made
//!   ready for the cycle (`PreparedScan`).
//! - `prepare`: scans made ready on a thread of their own, for the console's live loop.
//! - `map`: occupancy maps at the one resolution, on the map thread (the view's and the log's).
//! - `record`: what a cycle and a scan put in the log, and the one builder of a cycle's record.
//! - `settings`: the assist's settings by key, and the one check new settings pass.
//! - `stats`: the one percentile rule and the loop's period histogram.

pub mod angle;
pub mod cycle;
pub mod held;
pub mod map;
pub mod phase;
pub mod prepare;
pub mod record;
pub mod settings;
pub mod stats;

pub use angle::AngleMode;
pub use cycle::{CycleOutcome, FlightCycle, Flown, Nearest, PilotDemand};
pub use phase::{Demand, Phase, Phases, Request};
pub use record::{CommandMode, CommandSource, CycleRecord, CycleSink, ScanRecord};

/// The control period of every driver that flies: 100 Hz.
pub const CONTROL_PERIOD_S: f64 = 0.01;

/// Makes the calling thread a background thread ([`link::background`]) so the control loop wins
/// the CPU; `what` names the thread in the warning when the system refuses (it then runs at the
/// loop's priority, which is no reason to stop).
pub fn run_in_background(what: &str) {
    if let Err(e) = link::background::run_in_background() {
        tracing::warn!("{what} runs at the control loop's priority: {e}");
    }
}
