//! The thesis's angle mode (sections 3.3.2 and 3.3.4): the stick as an attitude command, the
//! assist's answer as tilt, and the two cases that hand the vehicle back to its velocity loop.

use link::{VehicleCommand, VehicleState};
use nalgebra::Vector3;

/// The thesis's angle mode (3.3.2, 3.3.4): the stick is an attitude command `A_in` in
/// world-aligned axes, horizontally a fraction of the maximum tilt, on the assist's scale of
/// `angle_per_mps` units per m/s (`A_in = V_in * angle_per_mps`); the assist returns `A_ref` in
/// the same units, sent as tilt, its vertical part as a climb rate.
///
/// A tilt is an acceleration, so two things hand the vehicle to its velocity loop instead: the
/// braking guard's override (`AssistOutput::velocity_override`) and a speed envelope, the
/// stick's full speed, beyond which the vehicle tracks `A_ref`'s velocity held to that speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct AngleMode {
    /// `angle_per_mps`: angle units per m/s (the assist's setting).
    pub per_mps: f64,
    /// Tilt of one unit of `A_ref`.
    pub max_tilt_rad: f64,
    /// The speed envelope: the stick's full speed.
    pub max_speed_mps: f64,
}

impl AngleMode {
    /// `V_in` (world frame) as `A_in`.
    pub fn angle_in(&self, v_in: &Vector3<f64>) -> Vector3<f64> {
        v_in * self.per_mps
    }

    /// `A_ref` back in m/s, for plots, arrows and the velocity loop.
    pub fn equivalent_mps(&self, a: &Vector3<f64>) -> Vector3<f64> {
        a / self.per_mps
    }

    /// `A_ref` as the attitude command at heading `yaw_rad`: forward tilt is nose-down pitch,
    /// leftward tilt is negative roll.
    pub fn attitude(&self, a_ref: &Vector3<f64>, yaw_rad: f64, yaw_rate_rps: f64) -> VehicleCommand {
        let (s, c) = yaw_rad.sin_cos();
        let forward = (c * a_ref.x + s * a_ref.y).clamp(-1.0, 1.0);
        let left = (-s * a_ref.x + c * a_ref.y).clamp(-1.0, 1.0);
        VehicleCommand::Attitude {
            roll_rad: -left * self.max_tilt_rad,
            pitch_rad: forward * self.max_tilt_rad,
            yaw_rate_rps,
            climb_rate_mps: a_ref.z / self.per_mps,
        }
    }

    /// The command for `A_ref`, or the velocity to track when the braking guard overrides or
    /// the vehicle is beyond the envelope; with the reference in m/s.
    pub fn command(
        &self,
        a_ref: &Vector3<f64>,
        velocity_override: Option<Vector3<f64>>,
        state: &VehicleState,
        yaw_rate_rps: f64,
    ) -> (VehicleCommand, Vector3<f64>) {
        let velocity = |v: Vector3<f64>| (VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps }, v);
        if let Some(v) = velocity_override {
            return velocity(v);
        }
        let asked = self.equivalent_mps(a_ref);
        if state.velocity_mps.xy().norm() > self.max_speed_mps {
            let h = asked.xy();
            let held = if h.norm() > self.max_speed_mps { h * (self.max_speed_mps / h.norm()) } else { h };
            return velocity(Vector3::new(held.x, held.y, asked.z));
        }
        (self.attitude(a_ref, state.yaw_rad(), yaw_rate_rps), asked)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, UnitQuaternion};

    fn state_moving(velocity_mps: Vector3<f64>) -> VehicleState {
        VehicleState { time_s: 0.0, position_m: Point3::origin(), attitude: UnitQuaternion::identity(), velocity_mps }
    }

    #[test]
    fn angle_mode_maps_the_stick_to_tilt_and_back() {
        let a = AngleMode { per_mps: 0.5, max_tilt_rad: 0.2, max_speed_mps: 1.0 };
        let a_in = a.angle_in(&Vector3::new(1.0, 0.0, -0.5));
        assert_eq!(a_in, Vector3::new(0.5, 0.0, -0.25));
        assert_eq!(a.equivalent_mps(&a_in), Vector3::new(1.0, 0.0, -0.5));
        // Facing world +y, a world +x tilt is to the vehicle's right: positive roll, no pitch.
        let VehicleCommand::Attitude { roll_rad, pitch_rad, climb_rate_mps, .. } =
            a.attitude(&Vector3::new(1.0, 0.0, 0.25), std::f64::consts::FRAC_PI_2, 0.0)
        else {
            panic!("an attitude command")
        };
        assert!((roll_rad - 0.2).abs() < 1e-12 && pitch_rad.abs() < 1e-12, "{roll_rad} {pitch_rad}");
        assert!((climb_rate_mps - 0.5).abs() < 1e-12);
        let VehicleCommand::Attitude { pitch_rad, .. } = a.attitude(&Vector3::new(3.0, 0.0, 0.0), 0.0, 0.0) else {
            panic!("an attitude command")
        };
        assert_eq!(pitch_rad, 0.2, "forward is nose down, clamped to full tilt");
    }

    #[test]
    fn angle_mode_hands_over_to_the_velocity_loop_when_braking_or_too_fast() {
        let a = AngleMode { per_mps: 0.5, max_tilt_rad: 0.2, max_speed_mps: 1.0 };
        let a_ref = Vector3::new(1.0, 0.0, 0.0);
        let (c, _) = a.command(&a_ref, None, &state_moving(Vector3::new(0.5, 0.0, 0.0)), 0.0);
        assert!(matches!(c, VehicleCommand::Attitude { .. }), "{c:?}");
        let brake = Vector3::new(0.2, 0.0, 0.0);
        let (c, r) = a.command(&a_ref, Some(brake), &state_moving(Vector3::new(0.5, 0.0, 0.0)), 0.0);
        assert_eq!(c, VehicleCommand::Velocity { velocity_mps: brake, yaw_rate_rps: 0.0 });
        assert_eq!(r, brake);
        let (c, r) = a.command(&a_ref, None, &state_moving(Vector3::new(1.3, 0.0, 0.0)), 0.0);
        assert_eq!(c, VehicleCommand::Velocity { velocity_mps: Vector3::new(1.0, 0.0, 0.0), yaw_rate_rps: 0.0 });
        assert_eq!(r, Vector3::new(1.0, 0.0, 0.0), "held to the envelope");
    }
}
