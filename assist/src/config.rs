//! The assist's parameters, with defaults for a small indoor quadrotor (about 0.7 m across,
//! 2 m/s top speed, 1 m/s² braking, a 5 m range sensor), and their validation.
//!
//! Field names are the keys a scene's `[assist]` table may override (`spec/scenes.md`). The
//! vehicle's radius, braking limit and the sensor range normally come from the scene's
//! `[vehicle]` and `[sensor]` tables; the loader copies them in.

use serde::{Deserialize, Serialize};

use crate::AssistError;

/// Which SEPFs the static case builds (section 3.3.3). `Both` is the thesis's method; the
/// others exist to run its ablations (Figs. 4.4a and 4.5a).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Directions {
    /// One SEPF on the command direction and one on the motion direction.
    #[default]
    Both,
    /// Only the SEPF on the operator's command direction.
    Command,
    /// Only the SEPF on the vehicle's motion direction.
    Motion,
}

/// What the assist does with the SEPF's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub enum AssistMode {
    /// Nothing: `V_ref = V_in` (shells and vectors are still computed, for display).
    #[serde(rename = "none")]
    None,
    /// The thesis's method exactly as `spec/sepf.md` reads it.
    #[serde(rename = "sepf")]
    Sepf,
    /// The SEPF followed by our two guards: no motion into a forbidden region (`guard.rs`) and
    /// no closing speed that could not brake before the safety distance (`brake.rs`).
    #[default]
    #[serde(rename = "sepf+guard")]
    SepfGuard,
    /// Ablation: our two guards alone, no SEPF (`V_ref = V_in` before them), to show what the
    /// SEPF adds to them.
    #[serde(rename = "guard")]
    Guard,
    /// Baseline: PX4's Collision Prevention, re-implemented from its documentation and source
    /// (horizontal distance bins, the setpoint's speed limited from the nearest bins).
    #[serde(rename = "px4-cp")]
    Px4Cp,
    /// Baseline: a control-barrier-function safety filter on the point cloud, the closest
    /// velocity to the stick with `dh/dt >= -gamma h` for every point.
    #[serde(rename = "cbf")]
    Cbf,
    /// Baseline: a braking-aware barrier (`h = gap - c^2 / (2 a_max)`, a higher-order CBF
    /// through the velocity loop's lag), the closest velocity to the stick that keeps every point
    /// brakeable.
    #[serde(rename = "hocbf")]
    Hocbf,
}

impl AssistMode {
    /// Every mode, ours first.
    pub const ALL: [Self; 7] =
        [Self::SepfGuard, Self::Sepf, Self::Guard, Self::None, Self::Px4Cp, Self::Cbf, Self::Hocbf];

    /// The name used in scenes and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Sepf => "sepf",
            Self::SepfGuard => "sepf+guard",
            Self::Guard => "guard",
            Self::Px4Cp => "px4-cp",
            Self::Cbf => "cbf",
            Self::Hocbf => "hocbf",
        }
    }
}

impl std::fmt::Display for AssistMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Directions {
    /// Every choice.
    pub const ALL: [Self; 3] = [Self::Both, Self::Command, Self::Motion];

    /// The name used in scenes and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Both => "both",
            Self::Command => "command",
            Self::Motion => "motion",
        }
    }
}

impl std::fmt::Display for Directions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the per-point vectors are combined into one (section 3.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Combine {
    /// Per axis: largest positive component plus most negative component. The thesis's choice.
    #[default]
    MaxMin,
    /// Sum of all vectors.
    Sum,
    /// Mean of all non-zero vectors.
    Mean,
}

impl Combine {
    /// Every rule.
    pub const ALL: [Self; 3] = [Self::MaxMin, Self::Sum, Self::Mean];

    /// The name used in scenes and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::MaxMin => "max-min",
            Self::Sum => "sum",
            Self::Mean => "mean",
        }
    }
}

impl std::fmt::Display for Combine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Every parameter of the assist. See `spec/sepf.md` for the symbols.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(default, deny_unknown_fields)]
pub struct AssistConfig {
    /// `R_U`: radius of the smallest sphere around the vehicle. Default 0.35 m.
    pub vehicle_radius_m: f64,
    /// `d_s`: the clearance the assist keeps to obstacles. Default 0.3 m.
    pub safety_distance_m: f64,
    /// `a_max`: braking the stopping distance (3.1.1) assumes. Default 1 m/s².
    pub max_decel_mps2: f64,
    /// The fastest the vehicle flies (the scene's `vehicle.max_speed_mps`): the braking guard
    /// never asks for more (or for more than the reference it guards, when that is faster),
    /// not even to flee an obstacle closing faster than the vehicle can. Default 2 m/s.
    pub max_speed_mps: f64,
    /// `R_s`: sensor range, the outer front length while the operator commands. Default 5 m.
    pub sensor_range_m: f64,
    /// The sensor's horizontal field of view, centred on the heading, degrees (the scene's
    /// `sensor.horizontal_fov_deg`). Baselines that track which directions were seen read it
    /// (`px4-cp`'s unseen bins). Default 360.
    pub sensor_fov_deg: f64,
    /// The sensor's horizontal spacing between rays (or bins), degrees: the scene's
    /// `sensor.horizontal_fov_deg / sensor.horizontal_rays` unless `[assist]` sets it (set it
    /// for a vehicle's own sensor: 5 for MAVLink's 72 bins). Read by `resolve_width_m`.
    /// Default 2.
    pub sensor_spacing_deg: f64,
    /// The thinnest upright obstacle (a post, a pole) the assist must be sure to see in time,
    /// metres; 0 (the default) leaves the speed free. Rays `sensor_spacing_deg` apart are sure
    /// to return a post of this width only within `(w/2) / sin(spacing/2)` of it, so in the
    /// modes that guard (`sepf+guard`, `guard`) the horizontal speed is capped at the braking
    /// guard's bound for that distance: a vehicle at the cap that first sees such a post can
    /// still stop short of the safety distance. A 10 cm post with 2-degree rays: seen within
    /// 2.86 m, the cap 1.59 m/s; 5-degree bins: 1.15 m, 0.54 m/s. It covers upright obstacles
    /// only (the vertical spacing, often coarser, decides for horizontal bars and cables).
    pub resolve_width_m: f64,
    /// The fastest the guards (`sepf+guard`, `guard`) let the vehicle move horizontally out of
    /// the sensor's field of view (`sensor_fov_deg`, centred on the scan's heading), across
    /// either edge of it, m/s: space the sensor does not look at may hold what it never saw.
    /// 0 is PX4's Collision Prevention with `CP_GO_NO_DATA` off. Fields of 180 degrees or more
    /// are not limited. Default 100 (no limit).
    pub unseen_speed_mps: f64,
    /// `b_fo = b_bo = a_bo`: outer semi-width, and the outer length with no command. Default 1.5 m.
    pub outer_width_m: f64,
    /// `c_fo = c_bo`: outer semi-height. Default 1.0 m.
    pub outer_height_m: f64,
    /// `b_fi = b_bi = a_bi`: inner semi-width; unset means `R_U + d_s`.
    pub inner_width_m: Option<f64>,
    /// `c_fi = c_bi`: inner semi-height; unset means `R_U + d_s`.
    pub inner_height_m: Option<f64>,
    /// `n_f`: exponent of the front halves (thesis: above 2). Default 4.
    pub front_exponent: f64,
    /// `n_b`: exponent of the back halves. Default 4, which keeps the halves continuous.
    pub back_exponent: f64,
    /// Smallest gap kept between the inner and outer front lengths; `a_fi` is clamped to
    /// `a_fo - margin` and the clamp is reported. Default 0.25 m.
    pub inner_margin_m: f64,
    /// `mu` of the moving-obstacle potential (3.2.3), in m²/s. Default 2.
    pub moving_mu: f64,
    /// Which SEPFs the static case builds.
    pub directions: Directions,
    /// How per-point vectors are combined.
    pub combine: Combine,
    /// Command magnitudes at or below this count as "no command" (command units). Default 0.02.
    pub command_threshold: f64,
    /// Vehicle speeds at or below this build no motion SEPF. Default 0.05 m/s.
    pub motion_threshold_mps: f64,
    /// Points whose velocity is at or below this are static. Default 0.05 m/s.
    pub moving_threshold_mps: f64,
    /// What the assist does with the SEPF (default `sepf+guard`; `sepf` flies the thesis's method
    /// as printed, `none` passes the command through).
    pub mode: AssistMode,
    /// Reaction time the braking guard allows for: sensor latency, control period and the
    /// vehicle's response. Default 0.2 s, chosen by `bench tune` (seed 2, 500 flights per value,
    /// from 0.2 to 0.6 s; 0.2 and 0.3 s tied at no collision and none 5 cm inside `d_s`, 0.2 s
    /// made the most progress).
    pub guard_delay_s: f64,
    /// `cbf`: the barrier's rate `gamma`, 1/s. Default 0.5, chosen by `bench tune` (0.25 to 4).
    pub cbf_gamma_per_s: f64,
    /// `hocbf`: the braking-aware barrier's rate `gamma`, 1/s. Default 0.5, chosen by
    /// `bench tune` (0.25 to 4).
    pub hocbf_gamma_per_s: f64,
    /// Time constant of the vehicle's velocity loop: how slowly it follows a change of the
    /// reference. Default 0.4 s, the simulator's (velocity gain 2.5/s). The braking guard lowers
    /// its cap for it while closing (`brake.rs`, `BrakeLimits::lag_s`), and `hocbf`'s barrier
    /// acts through it. Was `cbf_lag_s` (still read).
    #[serde(alias = "cbf_lag_s")]
    pub velocity_lag_s: f64,
    /// `px4-cp`: `CP_DELAY`, the delay PX4 adds to the stopping distance. Default 0.3 s, chosen
    /// by `bench tune` (0.2 to 0.6 s, with `CP_GUIDE_ANG` 0 and 30°; PX4's default is 0.4 s).
    pub px4_delay_s: f64,
    /// `px4-cp`: `CP_GUIDE_ANG`, how far PX4 may turn the setpoint toward freer bins with data.
    /// Default 30° (PX4's, and `bench tune`'s choice over 0); 0 turns guidance off.
    pub px4_guide_deg: f64,
    /// `px4-cp`: `CP_GO_NO_DATA`, whether the setpoint may point into a bin the sensor has not
    /// seen. Default false (PX4's): a setpoint into an unseen bin stops.
    pub px4_go_no_data: bool,
    /// `px4-cp`: `MPC_JERK_MAX`. Default 8 m/s³.
    pub px4_jerk_mps3: f64,
    /// `px4-cp`: `MPC_XY_P`, the position controller's gain. Default 0.95 1/s.
    pub px4_xy_gain_per_s: f64,
    /// `px4-cp`: width of a distance bin. Default 5°.
    pub px4_bin_deg: f64,
    /// Angle mode: command fraction per m/s of vehicle or closing speed, which turns the
    /// motion and moving-obstacle vectors into angle units. Default 0.5 (full tilt at 2 m/s).
    pub angle_per_mps: f64,
    /// Fly on the hazard memory (`memory.rs`): every mode, ours and the baselines, is handed one
    /// point per remembered voxel near the vehicle plus the moving points, instead of the latest
    /// scan's returns. Default on; off is the thesis's latest-scan-only ablation.
    pub hazard_memory: bool,
    /// The memory's voxel edge. Default 0.05 m.
    pub memory_voxel_m: f64,
    /// A remembered voxel not hit for this long is forgotten. Default 20 s.
    pub memory_horizon_s: f64,
    /// Scans in a row whose rays see through a voxel before it is cleared; at least 2, so no
    /// single miss erases a thin obstacle. Default 3.
    pub memory_clear_scans: u32,
    /// A ray sees through a voxel only when its return lies at least this far beyond the voxel
    /// (range noise and grazing rays must not clear a wall). Default 0.1 m.
    pub memory_hit_margin_m: f64,
    /// Most voxels remembered; the farthest go first, and the overflow is counted. Default
    /// 200,000 (about 10 MB).
    pub memory_max_voxels: usize,
    /// Moving points are carried forward by their velocity and forgotten this long after their
    /// capture. Default 0.5 s.
    pub memory_moving_s: f64,
    /// Keep the stop distance from the surface a downward rangefinder reads
    /// ([`crate::VerticalRanges::ground_m`]), as from a floor, in the modes that guard
    /// (`sepf+guard`, `guard`, `cbf`, `hocbf`). Default on; the take-off and landing go around
    /// the assist, so a vehicle still lands. Off leaves the ground to what the obstacle sensor
    /// sees of it.
    pub ground_floor: bool,
    /// Keep the stop distance from the surface an upward rangefinder reads
    /// ([`crate::VerticalRanges::ceiling_m`]), as from a ceiling, in the same modes. Default
    /// on; it acts only where the vehicle has one (the simulator's `upward_rangefinder_m`, a
    /// MAVLink `DISTANCE_SENSOR` facing up).
    pub overhead_ceiling: bool,
}

impl Default for AssistConfig {
    fn default() -> Self {
        Self {
            vehicle_radius_m: 0.35,
            safety_distance_m: 0.3,
            max_decel_mps2: 1.0,
            max_speed_mps: 2.0,
            sensor_range_m: 5.0,
            sensor_fov_deg: 360.0,
            sensor_spacing_deg: 2.0,
            resolve_width_m: 0.0,
            unseen_speed_mps: 100.0,
            outer_width_m: 1.5,
            outer_height_m: 1.0,
            inner_width_m: None,
            inner_height_m: None,
            front_exponent: 4.0,
            back_exponent: 4.0,
            inner_margin_m: 0.25,
            moving_mu: 2.0,
            directions: Directions::Both,
            combine: Combine::MaxMin,
            command_threshold: 0.02,
            motion_threshold_mps: 0.05,
            moving_threshold_mps: 0.05,
            mode: AssistMode::SepfGuard,
            guard_delay_s: 0.2,
            cbf_gamma_per_s: 0.5,
            hocbf_gamma_per_s: 0.5,
            velocity_lag_s: 0.4,
            px4_delay_s: 0.3,
            px4_guide_deg: 30.0,
            px4_go_no_data: false,
            px4_jerk_mps3: 8.0,
            px4_xy_gain_per_s: 0.95,
            px4_bin_deg: 5.0,
            angle_per_mps: 0.5,
            hazard_memory: true,
            memory_voxel_m: 0.05,
            memory_horizon_s: 20.0,
            memory_clear_scans: 3,
            memory_hit_margin_m: 0.1,
            memory_max_voxels: 200_000,
            memory_moving_s: 0.5,
            ground_floor: true,
            overhead_ceiling: true,
        }
    }
}

fn invalid(key: &'static str, reason: String) -> AssistError {
    AssistError::InvalidConfig { key, reason }
}

fn positive(key: &'static str, value: f64) -> Result<(), AssistError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, format!("must be a finite number above 0, got {value}")))
    }
}

fn non_negative(key: &'static str, value: f64) -> Result<(), AssistError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, format!("must be a finite number at or above 0, got {value}")))
    }
}

impl AssistConfig {
    /// `R_U + d_s`: the centre distance from a surface at which the vehicle must have stopped.
    pub fn stop_distance_m(&self) -> f64 {
        self.vehicle_radius_m + self.safety_distance_m
    }

    /// `b_fi`, resolved.
    pub fn inner_width(&self) -> f64 {
        self.inner_width_m.unwrap_or(self.stop_distance_m())
    }

    /// `c_fi`, resolved.
    pub fn inner_height(&self) -> f64 {
        self.inner_height_m.unwrap_or(self.stop_distance_m())
    }

    /// Checks every rule of section 3.1 and `spec/sepf.md`; the error names the field.
    pub fn validate(&self) -> Result<(), AssistError> {
        positive("vehicle_radius_m", self.vehicle_radius_m)?;
        non_negative("safety_distance_m", self.safety_distance_m)?;
        positive("max_decel_mps2", self.max_decel_mps2)?;
        positive("sensor_range_m", self.sensor_range_m)?;
        positive("outer_width_m", self.outer_width_m)?;
        positive("outer_height_m", self.outer_height_m)?;
        positive("inner_width_m", self.inner_width())?;
        positive("inner_height_m", self.inner_height())?;
        positive("inner_margin_m", self.inner_margin_m)?;
        positive("moving_mu", self.moving_mu)?;
        positive("max_speed_mps", self.max_speed_mps)?;
        non_negative("command_threshold", self.command_threshold)?;
        non_negative("motion_threshold_mps", self.motion_threshold_mps)?;
        non_negative("moving_threshold_mps", self.moving_threshold_mps)?;
        positive("angle_per_mps", self.angle_per_mps)?;
        non_negative("guard_delay_s", self.guard_delay_s)?;
        positive("cbf_gamma_per_s", self.cbf_gamma_per_s)?;
        positive("hocbf_gamma_per_s", self.hocbf_gamma_per_s)?;
        positive("velocity_lag_s", self.velocity_lag_s)?;
        non_negative("resolve_width_m", self.resolve_width_m)?;
        non_negative("unseen_speed_mps", self.unseen_speed_mps)?;
        if !(self.sensor_spacing_deg.is_finite() && self.sensor_spacing_deg > 0.0 && self.sensor_spacing_deg < 180.0) {
            return Err(invalid(
                "sensor_spacing_deg",
                format!("must lie in (0, 180), got {}", self.sensor_spacing_deg),
            ));
        }
        if !(self.memory_voxel_m.is_finite() && (0.01..=1.0).contains(&self.memory_voxel_m)) {
            return Err(invalid("memory_voxel_m", format!("must lie in [0.01, 1], got {}", self.memory_voxel_m)));
        }
        positive("memory_horizon_s", self.memory_horizon_s)?;
        if !(2..=255).contains(&self.memory_clear_scans) {
            return Err(invalid(
                "memory_clear_scans",
                format!("must lie in 2..=255 (one miss never clears), got {}", self.memory_clear_scans),
            ));
        }
        non_negative("memory_hit_margin_m", self.memory_hit_margin_m)?;
        if self.memory_max_voxels == 0 {
            return Err(invalid("memory_max_voxels", "must be at least 1, got 0".into()));
        }
        positive("memory_moving_s", self.memory_moving_s)?;
        if !(self.sensor_fov_deg.is_finite() && self.sensor_fov_deg > 0.0 && self.sensor_fov_deg <= 360.0) {
            return Err(invalid("sensor_fov_deg", format!("must lie in (0, 360], got {}", self.sensor_fov_deg)));
        }
        if !(self.px4_guide_deg.is_finite() && (0.0..=180.0).contains(&self.px4_guide_deg)) {
            return Err(invalid("px4_guide_deg", format!("must lie in [0, 180], got {}", self.px4_guide_deg)));
        }
        non_negative("px4_delay_s", self.px4_delay_s)?;
        positive("px4_jerk_mps3", self.px4_jerk_mps3)?;
        positive("px4_xy_gain_per_s", self.px4_xy_gain_per_s)?;
        if !(self.px4_bin_deg.is_finite() && self.px4_bin_deg >= 1.0 && self.px4_bin_deg <= 90.0) {
            return Err(invalid("px4_bin_deg", format!("must lie in [1, 90], got {}", self.px4_bin_deg)));
        }
        let r_u = self.vehicle_radius_m;
        if self.outer_width_m < 2.0 * r_u {
            return Err(invalid("outer_width_m", format!("{} is below 2 R_U = {}", self.outer_width_m, 2.0 * r_u)));
        }
        if self.outer_height_m < 2.0 * r_u {
            return Err(invalid("outer_height_m", format!("{} is below 2 R_U = {}", self.outer_height_m, 2.0 * r_u)));
        }
        let (b_fi, c_fi) = (self.inner_width(), self.inner_height());
        if b_fi <= r_u || b_fi >= self.outer_width_m {
            return Err(invalid(
                "inner_width_m",
                format!("{b_fi} must lie between R_U = {r_u} and outer_width_m = {}", self.outer_width_m),
            ));
        }
        if c_fi <= r_u || c_fi >= self.outer_height_m {
            return Err(invalid(
                "inner_height_m",
                format!("{c_fi} must lie between R_U = {r_u} and outer_height_m = {}", self.outer_height_m),
            ));
        }
        if !(self.front_exponent.is_finite() && self.front_exponent > 2.0) {
            return Err(invalid(
                "front_exponent",
                format!("must be above 2 (section 3.1), got {}", self.front_exponent),
            ));
        }
        if !(self.back_exponent.is_finite() && self.back_exponent >= 2.0) {
            return Err(invalid("back_exponent", format!("must be at least 2, got {}", self.back_exponent)));
        }
        if self.outer_width_m + self.inner_margin_m > self.sensor_range_m {
            return Err(invalid(
                "sensor_range_m",
                format!("{} leaves no room for outer_width_m + inner_margin_m", self.sensor_range_m),
            ));
        }
        let a_fi_rest = r_u + self.safety_distance_m;
        if a_fi_rest + self.inner_margin_m > self.outer_width_m {
            return Err(invalid(
                "safety_distance_m",
                format!(
                    "R_U + d_s = {a_fi_rest} plus inner_margin_m must stay within outer_width_m = {}",
                    self.outer_width_m
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_the_scene_file_word() {
        #[derive(Deserialize)]
        struct Words {
            mode: AssistMode,
            directions: Directions,
            combine: Combine,
        }
        for m in AssistMode::ALL {
            for d in Directions::ALL {
                for c in Combine::ALL {
                    let text = format!("mode = \"{m}\"\ndirections = \"{d}\"\ncombine = \"{c}\"\n");
                    let w: Words = toml::from_str(&text).unwrap();
                    assert_eq!((w.mode, w.directions, w.combine), (m, d, c), "{text}");
                }
            }
        }
    }

    #[test]
    fn defaults_are_valid() {
        AssistConfig::default().validate().unwrap();
    }

    #[test]
    fn invalid_values_name_their_key() {
        let cases: Vec<(AssistConfig, &str)> = vec![
            (AssistConfig { vehicle_radius_m: -1.0, ..Default::default() }, "vehicle_radius_m"),
            (AssistConfig { max_decel_mps2: f64::NAN, ..Default::default() }, "max_decel_mps2"),
            (AssistConfig { outer_width_m: 0.5, ..Default::default() }, "outer_width_m"),
            (AssistConfig { inner_width_m: Some(1.6), ..Default::default() }, "inner_width_m"),
            (AssistConfig { inner_height_m: Some(0.2), ..Default::default() }, "inner_height_m"),
            (AssistConfig { front_exponent: 2.0, ..Default::default() }, "front_exponent"),
            (AssistConfig { sensor_range_m: 1.6, ..Default::default() }, "sensor_range_m"),
            (AssistConfig { memory_clear_scans: 1, ..Default::default() }, "memory_clear_scans"),
            (AssistConfig { memory_voxel_m: 0.0, ..Default::default() }, "memory_voxel_m"),
            (AssistConfig { memory_max_voxels: 0, ..Default::default() }, "memory_max_voxels"),
            (
                AssistConfig {
                    safety_distance_m: 1.0,
                    inner_width_m: Some(0.65),
                    inner_height_m: Some(0.65),
                    ..Default::default()
                },
                "safety_distance_m",
            ),
        ];
        for (config, key) in cases {
            match config.validate() {
                Err(AssistError::InvalidConfig { key: got, .. }) => assert_eq!(got, key),
                other => panic!("{key}: expected an error, got {other:?}"),
            }
        }
    }
}
