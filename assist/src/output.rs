//! What the assist produces each control cycle: the reference command, the avoidance vectors
//! and the shells it used, so a display can draw them.

use nalgebra::{Matrix3, Vector3};
use smallvec::SmallVec;

use crate::{MemoryStats, SepfShape};

/// Which direction an SEPF was built on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShellRole {
    /// The operator's command direction.
    Command,
    /// The vehicle's motion direction.
    Motion,
    /// Toward a moving obstacle's nearest approaching point.
    Moving(ObjectKey),
}

/// How moving points are told apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectKey {
    /// The source's object id.
    Id(u32),
    /// No id: the velocity, quantised to millimetres per second.
    Velocity([i64; 3]),
}

/// One SEPF that was in use this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shell {
    /// What it was built on.
    pub role: ShellRole,
    /// Columns are the SEPF's local axes in world axes (x is its direction).
    pub world_from_local: Matrix3<f64>,
    /// Its four halves.
    pub shape: SepfShape,
}

/// The avoidance vector of one moving obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingAvoidance {
    /// Which obstacle.
    pub object: ObjectKey,
    /// `V_Dca_i` (command units).
    pub vector: Vector3<f64>,
    /// Closing speed of its nearest approaching point, m/s.
    pub closing_speed_mps: f64,
    /// Points of this obstacle inside its outer shell.
    pub active_points: usize,
}

/// The result of one [`crate::Assist::step`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AssistOutput {
    /// `V_ref = V_in - V_Sca - sum V_Dca` (3.3.3), or `A_ref` (3.3.4) in angle mode.
    pub reference: Vector3<f64>,
    /// `V_Sca`: the combined static avoidance vector.
    pub static_avoidance: Vector3<f64>,
    /// One entry per approaching moving obstacle (the first four held inline, as the two
    /// lists below: a cycle's output costs no allocation).
    pub moving: SmallVec<[MovingAvoidance; 4]>,
    /// The SEPFs used this cycle.
    pub shells: SmallVec<[Shell; 4]>,
    /// Points inside at least one outer shell.
    pub active_points: usize,
    /// Points inside at least one inner (forbidden) shell.
    pub inner_points: usize,
    /// Points skipped because a coordinate was NaN or infinite, or the point sat on the centre.
    pub skipped_points: usize,
    /// What the guards removed from the reference (zero when they did nothing).
    pub guard_removed: Vector3<f64>,
    /// Points the braking guard considered (0 unless the mode is `sepf+guard`).
    pub brake_constraints: usize,
    /// False when the braking guard found no velocity that satisfies every point (only with
    /// moving obstacles closing from opposite sides).
    pub brake_infeasible: bool,
    /// True when the braking guard held back the change across a point the vehicle closes on
    /// too fast, so its velocity loop brakes at the full rate (`brake::VelocityLoop`).
    pub braking_first: bool,
    /// True when some SEPF's inner front length had to be clamped below its outer front.
    pub inner_clamped: bool,
    /// Angle mode under `sepf+guard`: when braking binds, the velocity to track instead of the
    /// tilt (a tilt is an acceleration, so no tilt alone keeps the braking bound).
    pub velocity_override: Option<Vector3<f64>>,
    /// The horizontal speed cap for the thinnest post the sensor must see (`resolve_width_m`),
    /// when one is set.
    pub resolve_cap_mps: Option<f64>,
    /// The braking guard's path directions (m/s): the tubes it counted points in.
    pub guard_paths: SmallVec<[Vector3<f64>; 2 * crate::brake::MAX_PATHS]>,
    /// Steps [`crate::step_on_memory`] took for this cycle (1 when its first region sufficed;
    /// 0 for a step on a raw scan).
    pub region_passes: u32,
    /// The hazard memory after this cycle's scan, when the assist flies on it (filled in by the
    /// flight cycle, which owns the memory).
    pub memory: Option<MemoryStats>,
    /// Scan work done this cycle, microseconds: the memory's insertion of a scan that came
    /// (`None` when none came). Timed by the flight cycle.
    pub scan_us: Option<f64>,
    /// Cycle work, microseconds: the memory's points for this pose and the step. Timed by the
    /// flight cycle.
    pub cycle_us: f64,
}

impl AssistOutput {
    /// True when any point lay inside an inner shell.
    pub fn inner_intrusion(&self) -> bool {
        self.inner_points > 0
    }

    /// `sum V_Dca`.
    pub fn moving_avoidance(&self) -> Vector3<f64> {
        self.moving.iter().map(|m| m.vector).sum()
    }
}
