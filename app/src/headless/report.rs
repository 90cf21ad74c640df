//! The headless run report of `spec/scenes.md`.

use serde::Serialize;

/// One run's report; the spec's keys first, extras after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The scene's name.
    pub scene: String,
    /// Simulated time.
    pub duration_s: f64,
    /// Whether the vehicle's sphere ever overlapped a surface.
    pub collided: bool,
    /// Time of the first overlap.
    pub first_collision_s: Option<f64>,
    /// Smallest distance from the sphere to any surface (ground included).
    pub min_clearance_m: f64,
    /// Control cycles with a point inside an inner shell.
    pub inner_intrusions: u64,
    /// Position at the end.
    pub final_position: [f64; 3],
    /// Distance flown.
    pub path_length_m: f64,
    /// Mean of |V_in|.
    pub mean_command_speed_mps: f64,
    /// Mean of |v_r - V_in|.
    pub mean_tracking_error_mps: f64,
    /// Largest |v_r|.
    pub max_speed_mps: f64,
    /// Mean wall time of the assist's work per control cycle: the cycle work plus the scan
    /// work (the hazard memory's insertion) amortised over the cycles.
    pub assist_mean_us: f64,
    /// 99th percentile wall time of one cycle's assist work (a cycle that took a scan includes
    /// its scan work).
    pub assist_p99_us: f64,
    /// Mean number of sensor points fed to the assist.
    pub points_per_step: f64,
    /// Extra: whether the assist ran.
    pub assist: bool,
    /// Extra: the assist mode (`none`, `sepf`, `sepf+guard`).
    pub mode: String,
    /// Extra: which SEPFs the static case used.
    pub directions: String,
    /// Extra: the combination rule.
    pub combine: String,
    /// Extra: what the smallest clearance was to (`ground` or `obstacle[i]`).
    pub closest: String,
    /// Extra: |v_r| at the end.
    pub final_speed_mps: f64,
    /// Extra: mean of |v_r - V_ref|, how well the vehicle followed the assist.
    pub mean_reference_error_mps: f64,
    /// Extra: control cycles in which the inner front length was clamped.
    pub inner_clamped_cycles: u64,
    /// Extra: points skipped as non-finite.
    pub skipped_points: u64,
    /// Extra: simulated seconds per wall-clock second.
    pub realtime_factor: f64,
    /// Extra: mean scan work per scan (the hazard memory's insertion, its clearing and
    /// forgetting), microseconds; 0 without the memory.
    pub assist_scan_mean_us: f64,
    /// Extra: mean cycle work per cycle (the memory's points for the pose and the step),
    /// microseconds.
    pub assist_cycle_mean_us: f64,
    /// Extra: mean returns per scan received.
    pub raw_points_per_scan: f64,
    /// Extra: mean voxels the hazard memory kept (0 without it).
    pub memory_voxels: f64,
    /// Extra: mean steps per cycle on the memory (1 when the first region sufficed; 0 without
    /// the memory).
    pub region_passes: f64,
    /// Extra, when the run kept to a pace (`--speed`, `--foxglove`): the wall clock (Unix
    /// seconds) at which vehicle time 0 was due; cycle `t` was due at this plus `t / speed`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paced_from_unix_s: Option<f64>,
}
