//! Baseline `px4-cp`: PX4's Collision Prevention (`CollisionPrevention.cpp`, velocity-setpoint
//! version, v1.13), re-built from its documentation and source for comparison, with PX4's
//! defaults.
//!
//! - **Bins.** Points within the vehicle's altitude band are binned by horizontal bearing
//!   (`px4_bin_deg` wide, world-aligned), keeping the nearest distance per bin. Bins inside the
//!   sensor's horizontal field of view (`sensor_fov_deg`, centred on the scan's heading) that
//!   hold no point read as free out to the sensor range, as PX4 reads a sensor's "nothing within
//!   max distance"; bins outside it have no data.
//! - **Guidance (`CP_GUIDE_ANG`, default 30°).** The setpoint may turn by up to that many bins
//!   toward the bin with the lowest cost `CP_DIST * 50 * |bins turned| - mean - distance` (PX4's
//!   units: centimetres, with `mean` the average distance of the bin and its two neighbours and
//!   bins without data counting as `CP_DIST` in it); only bins with data are candidates.
//! - **Speed limit.** For every bin with data the setpoint points into, the speed along the
//!   setpoint is limited so that the component toward the bin stays below both a P-controller on
//!   the stopping distance (`MPC_XY_P`) and a jerk-limited braking profile
//!   (`computeMaxSpeedFromDistance`), after subtracting what the current velocity covers during
//!   `CP_DELAY` and, for a bin with an obstacle in range, during the data's age.
//! - **Unseen directions (`CP_GO_NO_DATA`, default off).** A setpoint into a bin without data
//!   stops the vehicle.
//!
//! `CP_DIST` is `R_U + d_s` here (PX4 measures from the sensor, we from the vehicle's centre).
//! Vertical motion is not limited, as in PX4.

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
    /// Nearest distance per bin; infinite where the bin has no data.
    bins: Vec<f64>,
}

impl Px4Cp {
    /// A limiter with `config`'s radius, safety distance, braking, sensor and `px4_*` parameters.
    pub fn new(config: &AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        let count = (360.0 / config.px4_bin_deg).round().max(1.0) as usize;
        Ok(Self { config: config.clone(), bins: vec![f64::INFINITY; count] })
    }

    fn bin_width_rad(&self) -> f64 {
        std::f64::consts::TAU / self.bins.len() as f64
    }

    /// The bin a world bearing falls in.
    fn bin_of(&self, angle_rad: f64) -> usize {
        let i = (angle_rad.rem_euclid(std::f64::consts::TAU) / self.bin_width_rad()) as usize;
        i.min(self.bins.len() - 1)
    }

    /// Unit vector of a bin's centre bearing.
    fn bin_direction(&self, i: usize) -> Vector2<f64> {
        let angle = (i as f64 + 0.5) * self.bin_width_rad();
        Vector2::new(angle.cos(), angle.sin())
    }

    fn fill_bins(&mut self, input: &AssistInput<'_>) {
        let width = self.bin_width_rad();
        let half_fov = self.config.sensor_fov_deg.to_radians() / 2.0;
        let range = self.config.sensor_range_m;
        let heading = input.scan.heading_rad;
        for (i, bin) in self.bins.iter_mut().enumerate() {
            let centre = (i as f64 + 0.5) * width;
            let off_heading =
                (centre - heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            let seen = half_fov >= std::f64::consts::PI || off_heading.abs() <= half_fov + width / 2.0;
            *bin = if seen { range } else { f64::INFINITY };
        }
        let band = self.config.outer_height_m;
        for p in input.points {
            let o = p.offset_m;
            if !(o.x.is_finite() && o.y.is_finite() && o.z.is_finite()) || o.z.abs() > band {
                continue;
            }
            let i = self.bin_of(o.y.atan2(o.x));
            self.bins[i] = self.bins[i].min(o.xy().norm());
        }
    }

    /// `_adaptSetpointDirection`: the bin the setpoint turns to, within `px4_guide_deg`.
    fn guided_bin(&self, setpoint_bin: usize) -> usize {
        let n = self.bins.len() as i64;
        let keep = self.config.stop_distance_m();
        let reach = (self.config.px4_guide_deg / self.config.px4_bin_deg).floor() as i64;
        let wrap = |i: i64| i.rem_euclid(n) as usize;
        let known = |i: i64| {
            let d = self.bins[wrap(i)];
            if d.is_finite() {
                d
            } else {
                keep
            }
        };
        let (mut best, mut best_cost) = (setpoint_bin, f64::INFINITY);
        let origin = setpoint_bin as i64;
        for i in origin - reach..=origin + reach {
            let distance = self.bins[wrap(i)];
            if !distance.is_finite() {
                continue;
            }
            let mean = (known(i - 1) + known(i) + known(i + 1)) / 3.0;
            // PX4 adds CP_DIST (m) x 50 per bin to distances in cm: 0.5 CP_DIST per bin in metres.
            let cost = keep * 0.5 * (i - origin).abs() as f64 - mean - distance;
            if cost < best_cost {
                best_cost = cost;
                best = wrap(i);
            }
        }
        best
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
        let mut direction = setpoint / length;
        let mut setpoint_bin = self.bin_of(direction.y.atan2(direction.x));
        if c.px4_guide_deg > 0.0 {
            let guided = self.guided_bin(setpoint_bin);
            if guided != setpoint_bin {
                setpoint_bin = guided;
                direction = self.bin_direction(guided);
            }
        }
        let current = input.vehicle_velocity_mps.xy();
        let keep = c.stop_distance_m();
        let age_s = input.scan.age_s.max(0.0);
        let mut vel_max = length;
        for (i, &distance) in self.bins.iter().enumerate() {
            if !distance.is_finite() {
                if i == setpoint_bin && !c.px4_go_no_data {
                    vel_max = 0.0;
                }
                continue;
            }
            let bin = self.bin_direction(i);
            let projection = bin.dot(&direction);
            if projection <= 0.01 {
                continue;
            }
            let parallel = current.dot(&bin).max(0.0);
            let mut delay_distance = parallel * c.px4_delay_s;
            if distance < c.sensor_range_m {
                delay_distance += parallel * age_s;
            }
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
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert_eq!(free.reference, command);
        let wall: Vec<ObstaclePoint> =
            (-10..=10).map(|k| ObstaclePoint::fixed(Vector3::new(0.65, k as f64 * 0.1, 0.0))).collect();
        let out = cp.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &wall,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert!(out.reference.xy().norm() < 1e-9, "at the keep distance the setpoint stops: {}", out.reference);
        assert_eq!(out.reference.z, 0.3, "vertical motion is not limited, as in PX4");
        let behind: Vec<ObstaclePoint> = wall.iter().map(|p| ObstaclePoint::fixed(-p.offset_m)).collect();
        let away = cp.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &behind,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert_eq!(away.reference, command, "obstacles behind the setpoint do not limit it");
    }

    fn input<'a>(
        command: Vector3<f64>,
        velocity: Vector3<f64>,
        points: &'a [ObstaclePoint],
        scan: ScanView,
    ) -> AssistInput<'a> {
        AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: velocity,
            points,
            scan,
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        }
    }

    use crate::ScanView;

    #[test]
    fn guidance_turns_the_setpoint_toward_the_freer_side_within_its_angle() {
        // A wall 2 m ahead ending 0.3 m to the left of the line of flight: open to the left.
        let wall: Vec<ObstaclePoint> =
            (-30..=3).map(|k| ObstaclePoint::fixed(Vector3::new(2.0, k as f64 * 0.1, 0.0))).collect();
        let command = Vector3::new(1.0, 0.0, 0.0);
        let guided = Px4Cp::new(&AssistConfig::default()).unwrap().step(&input(
            command,
            Vector3::zeros(),
            &wall,
            ScanView::default(),
        ));
        assert!(guided.reference.y > 0.1, "turned left, toward the free side: {}", guided.reference);
        let bearing = guided.reference.y.atan2(guided.reference.x).to_degrees();
        assert!(bearing <= 30.0 + 5.0, "within CP_GUIDE_ANG (and one bin): {bearing}");
        let config = AssistConfig { px4_guide_deg: 0.0, ..Default::default() };
        let straight = Px4Cp::new(&config).unwrap().step(&input(command, Vector3::zeros(), &wall, ScanView::default()));
        assert_eq!(straight.reference.y, 0.0, "no guidance keeps the direction");
    }

    #[test]
    fn a_setpoint_into_an_unseen_direction_stops_unless_go_no_data() {
        // A forward camera, 90 degrees wide, heading along x; the pilot asks to fly backward.
        let config = AssistConfig { sensor_fov_deg: 90.0, ..Default::default() };
        let back = Vector3::new(-1.0, 0.0, 0.0);
        let scan = ScanView { heading_rad: 0.0, age_s: 0.0 };
        let stopped = Px4Cp::new(&config).unwrap().step(&input(back, Vector3::zeros(), &[], scan));
        assert_eq!(stopped.reference.xy().norm(), 0.0, "{}", stopped.reference);
        let forward = Px4Cp::new(&config).unwrap().step(&input(-back, Vector3::zeros(), &[], scan));
        assert_eq!(forward.reference, -back, "seen and free: passes");
        let config = AssistConfig { px4_go_no_data: true, ..config };
        let allowed = Px4Cp::new(&config).unwrap().step(&input(back, Vector3::zeros(), &[], scan));
        assert_eq!(allowed.reference, back);
        // Turned around, the same camera sees behind.
        let config = AssistConfig { px4_go_no_data: false, ..config };
        let turned = ScanView { heading_rad: std::f64::consts::PI, age_s: 0.0 };
        let seen = Px4Cp::new(&config).unwrap().step(&input(back, Vector3::zeros(), &[], turned));
        assert_eq!(seen.reference, back);
    }

    #[test]
    fn old_data_slows_the_approach_more() {
        let wall: Vec<ObstaclePoint> =
            (-10..=10).map(|k| ObstaclePoint::fixed(Vector3::new(2.0, k as f64 * 0.1, 0.0))).collect();
        let command = Vector3::new(2.0, 0.0, 0.0);
        let config = AssistConfig { px4_guide_deg: 0.0, ..Default::default() };
        let mut cp = Px4Cp::new(&config).unwrap();
        let fresh = cp.step(&input(command, command, &wall, ScanView { heading_rad: 0.0, age_s: 0.0 }));
        let old = cp.step(&input(command, command, &wall, ScanView { heading_rad: 0.0, age_s: 0.3 }));
        assert!(fresh.reference.x > 0.1, "{}", fresh.reference);
        // The nearest bin's centre is 2.5 degrees off the setpoint: stop distance
        // 2 - 0.65 - 2 cos(2.5°) x CP_DELAY fresh, less 2 cos(2.5°) x 0.3 more when old.
        let projection = 2.5f64.to_radians().cos();
        let expected = 0.95 * (2.0 - 0.65 - 2.0 * projection * config.px4_delay_s) / projection;
        assert!((fresh.reference.x - expected).abs() < 1e-9, "{} vs {expected}", fresh.reference);
        let old_expected = 0.95 * (2.0 - 0.65 - 2.0 * projection * (config.px4_delay_s + 0.3)) / projection;
        assert!((old.reference.x - old_expected.max(0.0)).abs() < 1e-9, "{} vs {old_expected}", old.reference);
        assert!(old.reference.x < fresh.reference.x);
    }
}
