//! Quadrotor rigid-body dynamics, per unit mass.
//!
//! State: position, velocity, attitude as roll/pitch/yaw (ZYX, body x forward, y left, z up),
//! yaw rate and collective thrust. The attitude follows its command through a first-order lag
//! (time constant `tau`), as a tuned inner attitude loop does; yaw rate and thrust lag too.
//! Translation: `a = R(roll, pitch, yaw) [0, 0, T] - g z - k v`. Integrated with semi-implicit
//! Euler at a fixed step.

use nalgebra::{Point3, UnitQuaternion, Vector3};

/// Standard gravity.
pub const GRAVITY_MPS2: f64 = 9.81;

/// The inner-loop setpoint the body responds to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSetpoint {
    /// Roll (radians).
    pub roll_rad: f64,
    /// Pitch (radians).
    pub pitch_rad: f64,
    /// Yaw rate.
    pub yaw_rate_rps: f64,
    /// Collective thrust per unit mass.
    pub thrust_mps2: f64,
}

/// Physical parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorParams {
    /// Attitude response time constant.
    pub attitude_tau_s: f64,
    /// Yaw-rate response time constant.
    pub yaw_tau_s: f64,
    /// Thrust response time constant.
    pub thrust_tau_s: f64,
    /// Linear drag per unit mass.
    pub drag_per_s: f64,
}

/// The body's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadrotor {
    /// Parameters.
    pub params: QuadrotorParams,
    /// World position.
    pub position_m: Point3<f64>,
    /// World velocity.
    pub velocity_mps: Vector3<f64>,
    /// Roll.
    pub roll_rad: f64,
    /// Pitch.
    pub pitch_rad: f64,
    /// Yaw.
    pub yaw_rad: f64,
    /// Yaw rate.
    pub yaw_rate_rps: f64,
    /// Collective thrust per unit mass.
    pub thrust_mps2: f64,
}

impl Quadrotor {
    /// A vehicle hovering at `position` with heading `yaw`.
    pub fn hovering(params: QuadrotorParams, position_m: Point3<f64>, yaw_rad: f64) -> Self {
        Self {
            params,
            position_m,
            velocity_mps: Vector3::zeros(),
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad,
            yaw_rate_rps: 0.0,
            thrust_mps2: GRAVITY_MPS2,
        }
    }

    /// `world_from_body`.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(self.roll_rad, self.pitch_rad, self.yaw_rad)
    }

    /// Acceleration in the world frame for the current state.
    pub fn acceleration(&self) -> Vector3<f64> {
        self.attitude() * Vector3::new(0.0, 0.0, self.thrust_mps2)
            - Vector3::new(0.0, 0.0, GRAVITY_MPS2)
            - self.velocity_mps * self.params.drag_per_s
    }

    /// Advances by `dt` under a setpoint.
    pub fn step(&mut self, setpoint: &AttitudeSetpoint, dt_s: f64) {
        let p = self.params;
        let lag = |value: f64, target: f64, tau: f64| value + (target - value) * (dt_s / tau).min(1.0);
        self.roll_rad = lag(self.roll_rad, setpoint.roll_rad, p.attitude_tau_s);
        self.pitch_rad = lag(self.pitch_rad, setpoint.pitch_rad, p.attitude_tau_s);
        self.yaw_rate_rps = lag(self.yaw_rate_rps, setpoint.yaw_rate_rps, p.yaw_tau_s);
        self.thrust_mps2 = lag(self.thrust_mps2, setpoint.thrust_mps2.max(0.0), p.thrust_tau_s);
        self.yaw_rad = wrap_angle(self.yaw_rad + self.yaw_rate_rps * dt_s);
        let a = self.acceleration();
        self.velocity_mps += a * dt_s;
        self.position_m += self.velocity_mps * dt_s;
    }
}

/// An angle wrapped into `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = a.rem_euclid(tau);
    if w > std::f64::consts::PI {
        w - tau
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> QuadrotorParams {
        QuadrotorParams { attitude_tau_s: 0.1, yaw_tau_s: 0.1, thrust_tau_s: 0.05, drag_per_s: 0.3 }
    }

    #[test]
    fn hover_thrust_holds_altitude() {
        let mut q = Quadrotor::hovering(params(), Point3::new(0.0, 0.0, 1.0), 0.0);
        let sp = AttitudeSetpoint { roll_rad: 0.0, pitch_rad: 0.0, yaw_rate_rps: 0.0, thrust_mps2: GRAVITY_MPS2 };
        for _ in 0..1000 {
            q.step(&sp, 0.002);
        }
        assert!((q.position_m.z - 1.0).abs() < 1e-9);
    }

    #[test]
    fn positive_pitch_accelerates_forward_and_positive_roll_to_the_right() {
        let mut q = Quadrotor::hovering(params(), Point3::origin(), 0.0);
        q.pitch_rad = 0.1;
        assert!(q.acceleration().x > 0.9);
        q.pitch_rad = 0.0;
        q.roll_rad = 0.1;
        assert!(q.acceleration().y < -0.9);
    }

    #[test]
    fn attitude_follows_with_its_time_constant() {
        let mut q = Quadrotor::hovering(params(), Point3::origin(), 0.0);
        let sp = AttitudeSetpoint { roll_rad: 0.2, pitch_rad: 0.0, yaw_rate_rps: 0.0, thrust_mps2: GRAVITY_MPS2 };
        for _ in 0..50 {
            q.step(&sp, 0.002);
        }
        // After one time constant a first-order lag has covered 1 - 1/e of the way.
        assert!((q.roll_rad / 0.2 - (1.0 - (-1.0f64).exp())).abs() < 0.01, "{}", q.roll_rad);
    }
}
