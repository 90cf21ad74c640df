//! Flight logs (`spec/map-and-logs.md`): every flight, simulated or real, recorded to MCAP with
//! Foxglove's well-known schemas, and read back for `log info`, replay, what-if and pictures.
//!
//! - `record`: what a cycle and a scan log, and the JSON payloads.
//! - `convert`: our types as Foxglove messages and back.
//! - `writer`: the MCAP writer; `recorder`: its thread, which never blocks the control loop.
//! - `reader`: the indexed reader (and the linear one for a log cut short by a crash).
//! - `info`: `groundstation log info`; `whatif`: the assist re-run over a log.

pub mod convert;
pub mod record;
pub mod recorder;
pub mod writer;

/// The topics.
pub mod topics {
    /// `world -> base_link` each cycle.
    pub const TF: &str = "/tf";
    /// The vehicle's pose in `world`.
    pub const POSE: &str = "/vehicle/pose";
    /// The range sensor's points.
    pub const POINTS: &str = "/sensor/points";
    /// Occupied voxels.
    pub const MAP: &str = "/map/occupied";
    /// The SEPF shells.
    pub const SHELLS: &str = "/assist/shells";
    /// `V_in`, `v_r`, `V_ref` arrows.
    pub const ARROWS: &str = "/assist/arrows";
    /// The stick and `V_in` / `A_in`.
    pub const INPUT: &str = "/cmd/input";
    /// `V_ref` / `A_ref` and the assist's state.
    pub const REFERENCE: &str = "/cmd/reference";
    /// The link's state.
    pub const STATUS: &str = "/link/status";
    /// The assist's settings (not in the spec's table: what-if starts from them).
    pub const CONFIG: &str = "/assist/config";
    /// Every topic, in the order above.
    pub const ALL: [&str; 10] = [TF, POSE, POINTS, MAP, SHELLS, ARROWS, INPUT, REFERENCE, STATUS, CONFIG];
}
