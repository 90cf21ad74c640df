//! The one place the AR.Drone's frame meets ours. The drone: x forward, y right, z down; theta
//! positive nose up, phi positive right side down, psi positive clockwise seen from above.
//! Ours: x forward, y left, z up; our attitude command's pitch is positive nose down
//! (accelerating forward), roll positive right side down (accelerating right), yaw positive
//! counter-clockwise. So theta, psi, vy and vz change sign; phi keeps it.

use nalgebra::Vector3;

/// A drone-frame velocity (mm/s) in ours (m/s).
pub fn velocity_from_drone(mmps: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(mmps[0]), -f64::from(mmps[1]), -f64::from(mmps[2])) / 1000.0
}

/// Drone roll, pitch, yaw (millidegrees) as our roll (+ right down), pitch (+ nose down) and
/// yaw (+ counter-clockwise), radians.
pub fn attitude_from_drone(phi_mdeg: f32, theta_mdeg: f32, psi_mdeg: f32) -> (f64, f64, f64) {
    let rad = |mdeg: f32| (f64::from(mdeg) / 1000.0).to_radians();
    (rad(phi_mdeg), -rad(theta_mdeg), -rad(psi_mdeg))
}

/// Our velocity (m/s) in the drone's frame (mm/s): the inverse of [`velocity_from_drone`].
pub fn velocity_to_drone(v: &Vector3<f64>) -> [f32; 3] {
    [(v.x * 1000.0) as f32, (-v.y * 1000.0) as f32, (-v.z * 1000.0) as f32]
}

/// Our roll, pitch, yaw (radians) as the drone's phi, theta, psi (millidegrees): the inverse of
/// [`attitude_from_drone`].
pub fn attitude_to_drone(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> (f32, f32, f32) {
    let mdeg = |rad: f64| (rad.to_degrees() * 1000.0) as f32;
    (mdeg(roll_rad), mdeg(-pitch_rad), mdeg(-yaw_rad))
}

/// The configured maxima the PCMD fractions scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcmdLimits {
    /// `control:euler_angle_max`, radians.
    pub euler_max_rad: f64,
    /// `control:control_vz_max`, m/s.
    pub vz_max_mps: f64,
    /// `control:control_yaw`, rad/s.
    pub yaw_max_rps: f64,
}

impl Default for PcmdLimits {
    fn default() -> Self {
        Self { euler_max_rad: 12f64.to_radians(), vz_max_mps: 0.7, yaw_max_rps: 100f64.to_radians() }
    }
}

/// Our attitude command as PCMD fractions (roll, pitch, gaz, yaw) in the drone's signs,
/// clamped to [-1, 1].
pub fn pcmd_from_ours(roll_rad: f64, pitch_rad: f64, climb_mps: f64, yaw_rate_rps: f64, l: &PcmdLimits) -> [f32; 4] {
    let frac = |v: f64, max: f64| (v / max).clamp(-1.0, 1.0) as f32;
    [
        frac(roll_rad, l.euler_max_rad),
        frac(-pitch_rad, l.euler_max_rad),
        frac(climb_mps, l.vz_max_mps),
        frac(-yaw_rate_rps, l.yaw_max_rps),
    ]
}

/// PCMD fractions (the emulator's side) back to our roll, pitch, climb rate and yaw rate.
pub fn ours_from_pcmd(pcmd: [f32; 4], l: &PcmdLimits) -> (f64, f64, f64, f64) {
    let v = pcmd.map(|f| f64::from(f).clamp(-1.0, 1.0));
    (v[0] * l.euler_max_rad, -v[1] * l.euler_max_rad, v[2] * l.vz_max_mps, -v[3] * l.yaw_max_rps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drone_right_and_down_are_our_minus_y_and_minus_z() {
        assert_eq!(velocity_from_drone([1000.0, 500.0, -250.0]), Vector3::new(1.0, -0.5, 0.25));
        let (roll, pitch, yaw) = attitude_from_drone(1000.0, 2000.0, 90_000.0);
        assert!((roll - 1f64.to_radians()).abs() < 1e-12, "right side down is our + roll");
        assert!((pitch + 2f64.to_radians()).abs() < 1e-12, "nose up is our - pitch");
        assert!((yaw + std::f64::consts::FRAC_PI_2).abs() < 1e-12, "clockwise is our - yaw");
    }

    #[test]
    fn the_inverses_round_trip() {
        let v = Vector3::new(0.4, -1.2, 0.3);
        assert!((velocity_from_drone(velocity_to_drone(&v)) - v).norm() < 1e-6);
        let (phi, theta, psi) = attitude_to_drone(0.1, -0.2, 1.3);
        let (r, p, y) = attitude_from_drone(phi, theta, psi);
        assert!((r - 0.1).abs() < 1e-6 && (p + 0.2).abs() < 1e-6 && (y - 1.3).abs() < 1e-6);
    }

    #[test]
    fn forward_is_nose_down_is_negative_pcmd_pitch_and_round_trips() {
        let l = PcmdLimits::default();
        let p = pcmd_from_ours(0.0, l.euler_max_rad / 2.0, 0.35, 0.5, &l);
        assert_eq!(p[1], -0.5, "forward: pitch - (nose down)");
        assert!((p[2] - 0.5).abs() < 1e-6);
        assert!(p[3] < 0.0, "counter-clockwise is PCMD yaw -");
        let (roll, pitch, climb, yaw) = ours_from_pcmd(p, &l);
        assert!(roll.abs() < 1e-9 && (pitch - l.euler_max_rad / 2.0).abs() < 1e-6 && (climb - 0.35).abs() < 1e-6);
        assert!((yaw - 0.5).abs() < 1e-6);
        assert_eq!(pcmd_from_ours(1.0, 0.0, 9.0, 0.0, &l)[0], 1.0, "clamped");
    }
}
