//! The shape rules of section 3.1 (`spec/sepf.md`, table "Shape parameters"): which semi-axes
//! each of the four halves gets, and the inner front length sized by the stopping distance
//! (3.1.1, 3.1.2), clamped below the outer front length.

use serde::Serialize;

use crate::{AssistConfig, SuperEllipsoid};

/// The four halves of one SEPF, in its local frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SepfShape {
    /// Inner (forbidden) half facing the SEPF direction.
    pub inner_front: SuperEllipsoid,
    /// Inner half facing away.
    pub inner_back: SuperEllipsoid,
    /// Outer half facing the SEPF direction.
    pub outer_front: SuperEllipsoid,
    /// Outer half facing away.
    pub outer_back: SuperEllipsoid,
    /// True when `a_fi` had to be clamped to `a_fo - inner_margin_m`.
    pub inner_clamped: bool,
}

/// `d_min = v^2 / (2 a_max)` (3.1.1, 3.2.2).
pub fn stopping_distance_m(speed_mps: f64, max_decel_mps2: f64) -> f64 {
    speed_mps * speed_mps / (2.0 * max_decel_mps2)
}

/// `a_fi = R_U + d_s + d_min` (3.1.2), unclamped.
pub fn inner_front_length_m(config: &AssistConfig, speed_mps: f64) -> f64 {
    config.stop_distance_m() + stopping_distance_m(speed_mps, config.max_decel_mps2)
}

impl SepfShape {
    /// The shape with outer front length `a_fo` and an inner front sized for `speed_mps`.
    pub fn new(config: &AssistConfig, outer_front_length_m: f64, speed_mps: f64) -> Self {
        let b_fo = config.outer_width_m;
        let c_fo = config.outer_height_m;
        let b_fi = config.inner_width();
        let c_fi = config.inner_height();
        let (n_f, n_b) = (config.front_exponent, config.back_exponent);
        let wanted = inner_front_length_m(config, speed_mps);
        let limit = outer_front_length_m - config.inner_margin_m;
        let inner_clamped = wanted > limit;
        let a_fi = wanted.min(limit);
        Self {
            inner_front: SuperEllipsoid::new(a_fi, b_fi, c_fi, n_f),
            inner_back: SuperEllipsoid::new(b_fi, b_fi, c_fi, n_b),
            outer_front: SuperEllipsoid::new(outer_front_length_m, b_fo, c_fo, n_f),
            outer_back: SuperEllipsoid::new(b_fo, b_fo, c_fo, n_b),
            inner_clamped,
        }
    }

    /// A static-case SEPF (section 3.1, 3.3.3): the outer front reaches the sensor range while
    /// the operator commands, and is as long as it is wide otherwise.
    pub fn static_case(config: &AssistConfig, vehicle_speed_mps: f64, commanded: bool) -> Self {
        let a_fo = if commanded { config.sensor_range_m } else { config.outer_width_m };
        Self::new(config, a_fo, vehicle_speed_mps)
    }

    /// A moving-obstacle SEPF for closing speed `v_ro` (3.2.2): the outer front reaches the
    /// sensor range.
    pub fn moving_case(config: &AssistConfig, closing_speed_mps: f64) -> Self {
        Self::new(config, config.sensor_range_m, closing_speed_mps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// The parameter set of Fig. 3.3 (v = 2 m/s, a_fo = 20, 5 m outer widths, 1.5 m inner).
    fn fig_3_3() -> AssistConfig {
        AssistConfig {
            vehicle_radius_m: 1.0,
            safety_distance_m: 0.5,
            max_decel_mps2: 1.0,
            sensor_range_m: 20.0,
            outer_width_m: 5.0,
            outer_height_m: 5.0,
            inner_width_m: Some(1.5),
            inner_height_m: Some(1.5),
            front_exponent: 4.0,
            back_exponent: 4.0,
            ..Default::default()
        }
    }

    #[test]
    fn fig_3_3_parameter_set() {
        let config = fig_3_3();
        config.validate().unwrap();
        let shape = SepfShape::static_case(&config, 2.0, true);
        assert!(!shape.inner_clamped);
        let x = Vector3::x();
        // a_fi = 1.5 + v^2 / (2 a_max) = 3.5.
        assert!((shape.inner_front.radius(&x) - 3.5).abs() < 1e-12);
        assert!((shape.outer_front.radius(&x) - 20.0).abs() < 1e-12);
        assert!((shape.outer_back.radius(&-x) - 5.0).abs() < 1e-12);
        assert!((shape.inner_back.radius(&-x) - 1.5).abs() < 1e-12);
        for s in [shape.outer_front, shape.outer_back] {
            assert!((s.radius(&Vector3::y()) - 5.0).abs() < 1e-12);
            assert!((s.radius(&Vector3::z()) - 5.0).abs() < 1e-12);
        }
        // Front and back halves meet where u_x = 0.
        let side = Vector3::new(0.0, 1.0, 1.0).normalize();
        assert!((shape.inner_front.radius(&side) - shape.inner_back.radius(&side)).abs() < 1e-12);
        assert!((shape.outer_front.radius(&side) - shape.outer_back.radius(&side)).abs() < 1e-12);
    }

    #[test]
    fn no_command_makes_the_front_as_long_as_wide() {
        let config = AssistConfig::default();
        let shape = SepfShape::static_case(&config, 0.0, false);
        assert_eq!(shape.outer_front.a_m, config.outer_width_m);
        assert_eq!(shape.outer_front, shape.outer_back);
    }

    #[test]
    fn inner_length_is_clamped_below_the_outer() {
        let config = AssistConfig::default();
        let shape = SepfShape::static_case(&config, 10.0, true);
        assert!(shape.inner_clamped);
        assert!((shape.inner_front.a_m - (config.sensor_range_m - config.inner_margin_m)).abs() < 1e-12);
    }
}
