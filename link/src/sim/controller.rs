//! The on-board controllers that turn a command into an attitude setpoint.
//!
//! - Velocity mode: `a = K (v_ref - v)`, limited to the vehicle's acceleration limit, plus the
//!   drag it must overcome and gravity, gives the thrust vector; its direction in the heading
//!   frame gives roll and pitch (tilt-limited), its length the thrust.
//! - Attitude mode (what the AR.Drone takes): roll and pitch pass through (tilt-limited), and
//!   a climb-rate loop sets the thrust, corrected for the tilt.

use nalgebra::Vector3;

use crate::frame::VehicleCommand;
use crate::sim::quadrotor::{AttitudeSetpoint, Quadrotor, GRAVITY_MPS2};

/// Gains and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    /// Velocity loop gain, 1/s.
    pub velocity_gain_per_s: f64,
    /// Climb-rate loop gain in attitude mode, 1/s.
    pub climb_gain_per_s: f64,
    /// Largest commanded acceleration.
    pub max_accel_mps2: f64,
    /// Largest commanded tilt.
    pub max_tilt_rad: f64,
}

impl Controller {
    /// The setpoint for a command given the current state.
    pub fn setpoint(&self, q: &Quadrotor, command: &VehicleCommand) -> AttitudeSetpoint {
        match *command {
            VehicleCommand::Velocity { velocity_mps, yaw_rate_rps } => self.velocity(q, &velocity_mps, yaw_rate_rps),
            VehicleCommand::MotorsOff | VehicleCommand::Emergency => {
                AttitudeSetpoint { roll_rad: 0.0, pitch_rad: 0.0, yaw_rate_rps: 0.0, thrust_mps2: 0.0 }
            }
            VehicleCommand::Attitude { roll_rad, pitch_rad, yaw_rate_rps, climb_rate_mps } => {
                let roll = roll_rad.clamp(-self.max_tilt_rad, self.max_tilt_rad);
                let pitch = pitch_rad.clamp(-self.max_tilt_rad, self.max_tilt_rad);
                let vertical = GRAVITY_MPS2
                    + self.climb_gain_per_s * (climb_rate_mps - q.velocity_mps.z)
                    + q.params.drag_per_s * q.velocity_mps.z;
                AttitudeSetpoint {
                    roll_rad: roll,
                    pitch_rad: pitch,
                    yaw_rate_rps,
                    thrust_mps2: vertical / (roll.cos() * pitch.cos()),
                }
            }
        }
    }

    fn velocity(&self, q: &Quadrotor, v_ref: &Vector3<f64>, yaw_rate_rps: f64) -> AttitudeSetpoint {
        let mut accel = (v_ref - q.velocity_mps) * self.velocity_gain_per_s;
        let norm = accel.norm();
        if norm > self.max_accel_mps2 {
            accel *= self.max_accel_mps2 / norm;
        }
        let f = accel + q.velocity_mps * q.params.drag_per_s + Vector3::new(0.0, 0.0, GRAVITY_MPS2);
        let (s, c) = q.yaw_rad.sin_cos();
        let forward = c * f.x + s * f.y;
        let left = -s * f.x + c * f.y;
        let pitch = forward.atan2(f.z).clamp(-self.max_tilt_rad, self.max_tilt_rad);
        let roll = (-left).atan2((forward * forward + f.z * f.z).sqrt()).clamp(-self.max_tilt_rad, self.max_tilt_rad);
        // Keep the vertical part of the thrust when the tilt limit bites: altitude first.
        let thrust = f.z.max(0.0) / (roll.cos() * pitch.cos());
        AttitudeSetpoint { roll_rad: roll, pitch_rad: pitch, yaw_rate_rps, thrust_mps2: thrust }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::quadrotor::QuadrotorParams;
    use nalgebra::Point3;

    fn setup() -> (Controller, Quadrotor) {
        let c = Controller { velocity_gain_per_s: 2.5, climb_gain_per_s: 2.0, max_accel_mps2: 1.0, max_tilt_rad: 0.4 };
        let p = QuadrotorParams { attitude_tau_s: 0.12, yaw_tau_s: 0.1, thrust_tau_s: 0.05, drag_per_s: 0.35 };
        (c, Quadrotor::hovering(p, Point3::new(0.0, 0.0, 2.0), 0.7))
    }

    fn fly(c: &Controller, q: &mut Quadrotor, command: &VehicleCommand, seconds: f64) -> f64 {
        let mut max_accel: f64 = 0.0;
        for _ in 0..(seconds / 0.002) as usize {
            let sp = c.setpoint(q, command);
            q.step(&sp, 0.002);
            let a = q.acceleration();
            max_accel = max_accel.max(a.norm());
        }
        max_accel
    }

    #[test]
    fn tracks_a_velocity_within_the_acceleration_limit() {
        let (c, mut q) = setup();
        let target = Vector3::new(1.5, -1.0, 0.3);
        let max_accel = fly(&c, &mut q, &VehicleCommand::Velocity { velocity_mps: target, yaw_rate_rps: 0.0 }, 8.0);
        assert!((q.velocity_mps - target).norm() < 0.02, "{}", q.velocity_mps);
        assert!(max_accel < 1.1, "acceleration {max_accel} exceeds the limit");
    }

    #[test]
    fn attitude_mode_holds_climb_rate_and_accelerates_with_pitch() {
        let (c, mut q) = setup();
        q.yaw_rad = 0.0;
        let cmd = VehicleCommand::Attitude { roll_rad: 0.0, pitch_rad: 0.1, yaw_rate_rps: 0.0, climb_rate_mps: 0.0 };
        fly(&c, &mut q, &cmd, 1.0);
        assert!(q.velocity_mps.x > 0.5 && q.velocity_mps.z.abs() < 0.05, "{}", q.velocity_mps);
    }
}
