//! Baseline `px4-cp`: PX4's Collision Prevention (`CollisionPrevention.cpp`, v1.13), re-built
//! from its documentation and source for comparison. Points within the vehicle's altitude band
//! are binned by horizontal bearing (`px4_bin_deg` wide), keeping the nearest distance per bin.
//! For every bin the horizontal setpoint points into, the speed along the setpoint is limited so
//! that the component toward the bin stays below both a P-controller on the stopping distance
//! (`MPC_XY_P`) and a jerk-limited braking profile (`computeMaxSpeedFromDistance`), after
//! subtracting what the current velocity covers during `CP_DELAY`. The setpoint keeps its
//! direction (no sliding: PX4's guidance, `CP_GUIDE_ANG`, is off); vertical motion is not limited,
//! as in PX4.

use nalgebra::{Vector2, Vector3};

use crate::{AssistConfig, AssistError, AssistInput, AssistOutput, Command};

/// PX4's `math::trajectory::computeMaxSpeedFromDistance` with a final speed of zero.
pub fn max_speed_from_distance(jerk_mps3: f64, accel_mps2: f64, distance_m: f64) -> f64 {
    let b = 4.0 * accel_mps2 * accel_mps2 / jerk_mps3;
    let c = -2.0 * accel_mps2 * distance_m.max(0.0);
    0.5 * (-b + (b * b - 4.0 * c).sqrt())
}

/// The PX4-style limiter.
#[derive(Debug, Clone)]
pub struct Px4Cp {
    config: AssistConfig,
    bins: Vec<f64>,
}

impl Px4Cp {
    /// A limiter with `config`'s radius, safety distance, braking and `px4_*` parameters.
    pub fn new(config: &AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        let count = (360.0 / config.px4_bin_deg).round().max(1.0) as usize;
        Ok(Self { config: config.clone(), bins: vec![f64::INFINITY; count] })
    }

    fn bin_width_rad(&self) -> f64 {
        std::f64::consts::TAU / self.bins.len() as f64
    }

    fn fill_bins(&mut self, input: &AssistInput<'_>) {
        let width = self.bin_width_rad();
        let band = self.config.outer_height_m;
        self.bins.fill(f64::INFINITY);
        for p in input.points {
            let o = p.offset_m;
            if !(o.x.is_finite() && o.y.is_finite() && o.z.is_finite()) || o.z.abs() > band {
                continue;
            }
            let angle = o.y.atan2(o.x).rem_euclid(std::f64::consts::TAU);
            let i = ((angle / width) as usize).min(self.bins.len() - 1);
            self.bins[i] = self.bins[i].min(o.xy().norm());
        }
    }

    /// One control cycle (velocity commands; an angle command passes through).
    pub fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        let command = input.command.vector();
        let mut out = AssistOutput { reference: command, ..Default::default() };
        let Command::Velocity(v) = input.command else { return out };
        let setpoint = v.xy();
        let length = setpoint.norm();
        if length.is_nan() || length <= 1e-3 {
            return out;
        }
        self.fill_bins(input);
        let c = &self.config;
        let direction = setpoint / length;
        let current = input.vehicle_velocity_mps.xy();
        let keep = c.vehicle_radius_m + c.safety_distance_m;
        let mut vel_max = length;
        for (i, &distance) in self.bins.iter().enumerate() {
            if !distance.is_finite() {
                continue;
            }
            let angle = (i as f64 + 0.5) * self.bin_width_rad();
            let bin = Vector2::new(angle.cos(), angle.sin());
            let projection = bin.dot(&direction);
            if projection <= 0.01 {
                continue;
            }
            let delay_distance = current.dot(&bin).max(0.0) * c.px4_delay_s;
            let stop = (distance - keep - delay_distance).max(0.0);
            let posctrl = c.px4_xy_gain_per_s * stop;
            let smooth = max_speed_from_distance(c.px4_jerk_mps3, c.max_decel_mps2, stop);
            vel_max = vel_max.min(posctrl.min(smooth) / projection);
        }
        let limited = direction * vel_max;
        out.reference = Vector3::new(limited.x, limited.y, v.z);
        out.guard_removed = v - out.reference;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ObstaclePoint;

    #[test]
    fn px4_speed_profile_matches_its_closed_form() {
        // v = sqrt(2 a d) for infinite jerk; finite jerk is slower.
        let v = max_speed_from_distance(1e9, 1.0, 2.0);
        assert!((v - 2.0).abs() < 1e-6);
        assert!(max_speed_from_distance(8.0, 1.0, 2.0) < 2.0);
        assert_eq!(max_speed_from_distance(8.0, 1.0, 0.0), 0.0);
    }

    #[test]
    fn stops_before_a_wall_keeps_direction_and_ignores_free_space() {
        let mut cp = Px4Cp::new(&AssistConfig::default()).unwrap();
        let command = Vector3::new(2.0, 0.5, 0.3);
        let free = cp.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &[],
        });
        assert_eq!(free.reference, command);
        let wall: Vec<ObstaclePoint> =
            (-10..=10).map(|k| ObstaclePoint::fixed(Vector3::new(0.65, k as f64 * 0.1, 0.0))).collect();
        let out = cp.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &wall,
        });
        assert!(out.reference.xy().norm() < 1e-9, "at the keep distance the setpoint stops: {}", out.reference);
        assert_eq!(out.reference.z, 0.3, "vertical motion is not limited, as in PX4");
        let behind: Vec<ObstaclePoint> = wall.iter().map(|p| ObstaclePoint::fixed(-p.offset_m)).collect();
        let away = cp.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &behind,
        });
        assert_eq!(away.reference, command, "obstacles behind the setpoint do not limit it");
    }
}
