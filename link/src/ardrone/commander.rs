//! Our vehicle commands as the AT commands one send carries: always a REF (take off held while
//! flying, land otherwise, the emergency bit while an emergency stop stands) and a PCMD.
//!
//! - `Attitude` (the thesis's angle mode: `A_ref` as tilt) goes out as PCMD roll/pitch
//!   fractions of `control:euler_angle_max`, the climb rate of `control:control_vz_max` and the
//!   yaw rate of `control:control_yaw`.
//! - `Velocity` (velocity mode) is tracked by a velocity loop on the navdata velocities:
//!   `a = K (V_ref - v)` in the heading frame, tilt `atan(a / g)`; the climb rate passes
//!   straight to gaz, which the drone itself treats as a vertical-speed command. A command of
//!   zero goes out as PCMD hover (flag 0), where the drone holds its position on its own.
//! - `MotorsOff` lands (the drone touches down by itself); `Emergency` holds REF bit 8 until
//!   the drone reports its emergency state (bit 31), for at most [`EMERGENCY_HOLD_S`]. The drone
//!   toggles on the bit's rising edge, so holding it survives lost datagrams without
//!   toggling twice.
//! - To fly again after an emergency the drone must be toggled back: while it still reports the
//!   emergency state and a flying command comes, one REF with bit 8 goes out every
//!   [`RECOVER_EVERY_S`], the others without.
//! - The failsafes win over the command: `Hover` sends hover with take-off held, `Land` lands.

use nalgebra::Vector3;

use super::at::{AtCommand, REF_BASE, REF_EMERGENCY};
use super::frame::{pcmd_from_ours, PcmdLimits};
use super::session::{Failsafe, Reckoned};
use crate::frame::VehicleCommand;
use crate::sim::quadrotor::GRAVITY_MPS2;

/// Longest an emergency stop holds REF bit 8 waiting for the drone to confirm.
pub const EMERGENCY_HOLD_S: f64 = 1.0;
/// How often a recovery pulse (REF bit 8) goes out while the drone still reports an emergency
/// and the pilot wants to fly.
pub const RECOVER_EVERY_S: f64 = 0.5;
/// Below this a velocity command counts as zero (hover).
const ZERO_MPS: f64 = 1e-3;

/// Gains and limits of the translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommanderConfig {
    /// The configured PCMD maxima.
    pub limits: PcmdLimits,
    /// Velocity loop gain, 1/s.
    pub velocity_gain_per_s: f64,
}

impl Default for CommanderConfig {
    fn default() -> Self {
        Self { limits: PcmdLimits::default(), velocity_gain_per_s: 1.5 }
    }
}

/// The translation, with the little it remembers (the emergency hold and the recovery pulses).
#[derive(Debug, Clone)]
pub struct Commander {
    config: CommanderConfig,
    emergency_since_s: Option<f64>,
    last_recover_s: Option<f64>,
}

impl Commander {
    /// A commander with these gains and limits.
    pub fn new(config: CommanderConfig) -> Self {
        Self { config, emergency_since_s: None, last_recover_s: None }
    }

    /// The REF and PCMD for `command` at `now_s`, with the drone at `pose`, reporting its
    /// emergency state or not, under `failsafe`.
    pub fn commands(
        &mut self,
        now_s: f64,
        command: &VehicleCommand,
        pose: &Reckoned,
        drone_emergency: bool,
        failsafe: Failsafe,
    ) -> [AtCommand; 2] {
        if !matches!(command, VehicleCommand::Emergency) {
            self.emergency_since_s = None;
        }
        match (command, failsafe) {
            (VehicleCommand::Emergency, _) => [self.emergency(now_s, drone_emergency), AtCommand::hover()],
            (VehicleCommand::MotorsOff, _) | (_, Failsafe::Land) => [AtCommand::land(), AtCommand::hover()],
            (_, _) if drone_emergency => [self.recover(now_s), AtCommand::hover()],
            (_, Failsafe::Hover) => [AtCommand::takeoff(), AtCommand::hover()],
            (VehicleCommand::Velocity { velocity_mps, yaw_rate_rps }, Failsafe::None) => {
                [AtCommand::takeoff(), self.track(velocity_mps, *yaw_rate_rps, pose)]
            }
            (VehicleCommand::Attitude { roll_rad, pitch_rad, yaw_rate_rps, climb_rate_mps }, Failsafe::None) => {
                let p = pcmd_from_ours(*roll_rad, *pitch_rad, *climb_rate_mps, *yaw_rate_rps, &self.config.limits);
                [AtCommand::takeoff(), progressive(p)]
            }
        }
    }

    fn emergency(&mut self, now_s: f64, drone_emergency: bool) -> AtCommand {
        let since = *self.emergency_since_s.get_or_insert(now_s);
        if !drone_emergency && now_s - since < EMERGENCY_HOLD_S {
            AtCommand::Ref(REF_BASE | REF_EMERGENCY)
        } else {
            AtCommand::land()
        }
    }

    fn recover(&mut self, now_s: f64) -> AtCommand {
        if self.last_recover_s.is_none_or(|t| now_s - t >= RECOVER_EVERY_S) {
            self.last_recover_s = Some(now_s);
            AtCommand::Ref(REF_BASE | REF_EMERGENCY)
        } else {
            AtCommand::land()
        }
    }

    /// The velocity loop: world-frame `V_ref` to a tilt in the heading frame.
    fn track(&self, v_ref: &Vector3<f64>, yaw_rate_rps: f64, pose: &Reckoned) -> AtCommand {
        if v_ref.norm() < ZERO_MPS && yaw_rate_rps.abs() < ZERO_MPS {
            return AtCommand::hover();
        }
        let a = (v_ref - pose.velocity_mps) * self.config.velocity_gain_per_s;
        let (s, c) = pose.yaw_rad.sin_cos();
        let forward = c * a.x + s * a.y;
        let left = -s * a.x + c * a.y;
        let pitch = forward.atan2(GRAVITY_MPS2);
        let roll = (-left).atan2(GRAVITY_MPS2);
        progressive(pcmd_from_ours(roll, pitch, v_ref.z, yaw_rate_rps, &self.config.limits))
    }
}

fn progressive(p: [f32; 4]) -> AtCommand {
    AtCommand::Pcmd { flag: 1, roll: p[0], pitch: p[1], gaz: p[2], yaw: p[3] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn pose(yaw_rad: f64, velocity_mps: Vector3<f64>) -> Reckoned {
        Reckoned {
            position_m: Point3::origin(),
            velocity_mps,
            yaw_rad,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            altitude_m: 1.0,
            battery_percent: 80,
        }
    }

    fn velocity(x: f64, y: f64, z: f64) -> VehicleCommand {
        VehicleCommand::Velocity { velocity_mps: Vector3::new(x, y, z), yaw_rate_rps: 0.0 }
    }

    #[test]
    fn forward_velocity_pitches_the_nose_down_and_left_rolls_left() {
        let mut c = Commander::new(CommanderConfig::default());
        let [r, p] = c.commands(0.0, &velocity(1.0, 0.0, 0.3), &pose(0.0, Vector3::zeros()), false, Failsafe::None);
        assert_eq!(r, AtCommand::takeoff());
        let AtCommand::Pcmd { flag, roll, pitch, gaz, .. } = p else { panic!("{p:?}") };
        assert_eq!(flag, 1);
        assert!(pitch < 0.0 && roll.abs() < 1e-6, "nose down: {pitch}");
        assert!((gaz - 0.3 / 0.7).abs() < 1e-6, "climb passes to gaz: {gaz}");
        // Facing +y (yaw 90 degrees), a world +y velocity is forward; world +x is to the right.
        let [_, p] = c.commands(
            0.0,
            &velocity(1.0, 0.0, 0.0),
            &pose(std::f64::consts::FRAC_PI_2, Vector3::zeros()),
            false,
            Failsafe::None,
        );
        let AtCommand::Pcmd { roll, pitch, .. } = p else { panic!("{p:?}") };
        assert!(roll > 0.0 && pitch.abs() < 1e-3, "world +x is the drone's right: roll {roll}");
    }

    #[test]
    fn the_velocity_loop_brakes_against_the_measured_velocity_and_zero_hovers() {
        let mut c = Commander::new(CommanderConfig::default());
        let moving = pose(0.0, Vector3::new(1.0, 0.0, 0.0));
        let [_, p] = c.commands(0.0, &velocity(0.5, 0.0, 0.0), &moving, false, Failsafe::None);
        let AtCommand::Pcmd { pitch, .. } = p else { panic!("{p:?}") };
        assert!(pitch > 0.0, "faster than asked: nose up to brake: {pitch}");
        let [_, p] = c.commands(0.0, &velocity(0.0, 0.0, 0.0), &moving, false, Failsafe::None);
        assert_eq!(p, AtCommand::hover(), "zero: the drone's own hover");
    }

    #[test]
    fn attitude_passes_as_fractions_of_the_limits() {
        let mut c = Commander::new(CommanderConfig::default());
        let max = PcmdLimits::default().euler_max_rad;
        let a =
            VehicleCommand::Attitude { roll_rad: max / 2.0, pitch_rad: max, yaw_rate_rps: 0.0, climb_rate_mps: 0.0 };
        let [_, p] = c.commands(0.0, &a, &pose(0.0, Vector3::zeros()), false, Failsafe::None);
        assert_eq!(p, AtCommand::Pcmd { flag: 1, roll: 0.5, pitch: -1.0, gaz: 0.0, yaw: 0.0 });
    }

    #[test]
    fn failsafes_override_and_motors_off_lands() {
        let mut c = Commander::new(CommanderConfig::default());
        let fly = velocity(1.0, 0.0, 0.0);
        let here = pose(0.0, Vector3::zeros());
        assert_eq!(c.commands(0.0, &fly, &here, false, Failsafe::Hover), [AtCommand::takeoff(), AtCommand::hover()]);
        assert_eq!(c.commands(0.0, &fly, &here, false, Failsafe::Land), [AtCommand::land(), AtCommand::hover()]);
        let off = VehicleCommand::MotorsOff;
        assert_eq!(c.commands(0.0, &off, &here, false, Failsafe::None), [AtCommand::land(), AtCommand::hover()]);
    }

    #[test]
    fn emergency_holds_bit_8_until_confirmed_and_recovery_pulses() {
        let mut c = Commander::new(CommanderConfig::default());
        let here = pose(0.0, Vector3::zeros());
        let e = VehicleCommand::Emergency;
        assert_eq!(c.commands(0.0, &e, &here, false, Failsafe::None)[0], AtCommand::emergency());
        assert_eq!(c.commands(0.5, &e, &here, false, Failsafe::Land)[0], AtCommand::emergency(), "even in failsafe");
        assert_eq!(c.commands(0.6, &e, &here, true, Failsafe::None)[0], AtCommand::land(), "confirmed: bit low");
        let mut unconfirmed = Commander::new(CommanderConfig::default());
        unconfirmed.commands(0.0, &e, &here, false, Failsafe::None);
        assert_eq!(unconfirmed.commands(1.1, &e, &here, false, Failsafe::None)[0], AtCommand::land(), "gives up");
        // Flying again while the drone still reports its emergency: one pulse per half second.
        let fly = velocity(0.0, 0.0, 0.5);
        let refs: Vec<AtCommand> =
            (0..20).map(|k| c.commands(1.0 + k as f64 * 0.03, &fly, &here, true, Failsafe::None)[0].clone()).collect();
        let pulses = refs.iter().filter(|r| **r == AtCommand::emergency()).count();
        assert_eq!(pulses, 2, "{refs:?}");
        assert_eq!(refs[0], AtCommand::emergency(), "the first at once");
        assert_eq!(c.commands(2.0, &fly, &here, false, Failsafe::None)[0], AtCommand::takeoff(), "recovered: take off");
    }
}
