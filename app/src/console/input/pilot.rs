//! What a pilot's device reads and what the console makes of it: raw sticks and buttons, the
//! default Xbox mapping (mode 2), the speed scale and the limits that turn shaped sticks into a
//! body-frame velocity and yaw-rate command.
//!
//! Mode 2: the right stick flies (up = forward, right = right), the left stick climbs (up) and
//! yaws (right = clockwise seen from above, a negative yaw rate in our z-up frame).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::shaping::StickShape;

/// Raw stick positions in `[-1, 1]`, up and right positive, as the device reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawSticks {
    /// Left stick, right positive.
    pub left_x: f32,
    /// Left stick, up positive.
    pub left_y: f32,
    /// Right stick, right positive.
    pub right_x: f32,
    /// Right stick, up positive.
    pub right_y: f32,
}

/// Buttons, as held now (edges and holds are worked out by the console).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Buttons {
    /// A on a pad: take off (hold).
    pub takeoff: bool,
    /// B: land (hold).
    pub land: bool,
    /// Y: assist on/off (press).
    pub assist_toggle: bool,
    /// Start: emergency stop (hold).
    pub emergency: bool,
    /// LB: speed scale down (press).
    pub slower: bool,
    /// RB: speed scale up (press).
    pub faster: bool,
}

/// One reading of a device.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InputSample {
    /// Sticks.
    pub sticks: RawSticks,
    /// Buttons.
    pub buttons: Buttons,
    /// Whether the device is there at all.
    pub connected: bool,
    /// The device's name, for the status bar.
    pub device: String,
    /// When the device last reported (console clock, seconds).
    pub stamp_s: f64,
}

/// A source of pilot input polled by the console.
pub trait PilotInput {
    /// What the status bar calls it.
    fn name(&self) -> &str;
    /// The device's state now (`now_s` on the console clock).
    fn poll(&mut self, now_s: f64) -> InputSample;
    /// Haptic feedback, 0 (off) to 1, where the device has it.
    fn rumble(&mut self, _strength: f32) {}
}

/// Shaping of both sticks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Shaping {
    /// The flying stick (right in mode 2).
    pub fly: StickShape,
    /// The climb and yaw stick (left in mode 2).
    pub climb_yaw: StickShape,
}

/// Full-deflection rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotLimits {
    /// Horizontal speed at full stick and full scale.
    pub max_speed_mps: f64,
    /// Climb rate at full stick.
    pub max_climb_mps: f64,
    /// Yaw rate at full stick.
    pub max_yaw_rate_rps: f64,
}

/// The speed-scale steps LB and RB move between.
pub const SPEED_SCALES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// What the pilot asks for, in the body frame (forward, left, up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PilotCommand {
    /// `V_in` in the body frame, m/s.
    pub velocity_body_mps: Vector3<f64>,
    /// Yaw rate, counter-clockwise positive.
    pub yaw_rate_rps: f64,
}

/// Shaped stick values, each in `[-1, 1]`, before the limits: what the settings panel shows
/// beside the raw ones.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShapedSticks {
    /// Forward.
    pub forward: f32,
    /// Left.
    pub left: f32,
    /// Up.
    pub climb: f32,
    /// Counter-clockwise.
    pub yaw: f32,
}

impl Shaping {
    /// Mode 2 with deadzone and expo.
    pub fn shape(&self, s: &RawSticks) -> ShapedSticks {
        let (right_x, right_y) = self.fly.apply(s.right_x, s.right_y);
        let (left_x, left_y) = self.climb_yaw.apply(s.left_x, s.left_y);
        ShapedSticks { forward: right_y, left: -right_x, climb: left_y, yaw: -left_x }
    }

    /// Whether both sticks rest inside their deadzones.
    pub fn centred(&self, s: &RawSticks) -> bool {
        self.fly.is_centred(s.right_x, s.right_y) && self.climb_yaw.is_centred(s.left_x, s.left_y)
    }
}

impl ShapedSticks {
    /// The command at a speed scale.
    pub fn command(&self, limits: &PilotLimits, scale: f64) -> PilotCommand {
        let horizontal = limits.max_speed_mps * scale;
        PilotCommand {
            velocity_body_mps: Vector3::new(
                f64::from(self.forward) * horizontal,
                f64::from(self.left) * horizontal,
                f64::from(self.climb) * limits.max_climb_mps,
            ),
            yaw_rate_rps: f64::from(self.yaw) * limits.max_yaw_rate_rps,
        }
    }
}

/// The speed-scale step after a press of `slower` or `faster` from `index`.
pub fn step_scale(index: usize, slower: bool, faster: bool) -> usize {
    let last = SPEED_SCALES.len() - 1;
    match (slower, faster) {
        (true, false) => index.saturating_sub(1),
        (false, true) => (index + 1).min(last),
        _ => index.min(last),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: PilotLimits = PilotLimits { max_speed_mps: 2.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.5 };

    #[test]
    fn mode_2_right_stick_flies_left_stick_climbs_and_yaws() {
        let shaping = Shaping {
            fly: StickShape { deadzone: 0.0, expo: 0.0 },
            climb_yaw: StickShape { deadzone: 0.0, expo: 0.0 },
        };
        let up_right = RawSticks { right_x: 0.0, right_y: 1.0, ..Default::default() };
        let c = shaping.shape(&up_right).command(&LIMITS, 1.0);
        assert_eq!(c.velocity_body_mps, Vector3::new(2.0, 0.0, 0.0));
        let right = RawSticks { right_x: 1.0, ..Default::default() };
        assert_eq!(shaping.shape(&right).command(&LIMITS, 1.0).velocity_body_mps, Vector3::new(0.0, -2.0, 0.0));
        let climb_yaw_right = RawSticks { left_x: 1.0, left_y: 0.0, ..Default::default() };
        let c = shaping.shape(&climb_yaw_right).command(&LIMITS, 1.0);
        assert_eq!(c.yaw_rate_rps, -1.5, "stick right turns clockwise");
        let climb = RawSticks { left_y: -1.0, ..Default::default() };
        assert_eq!(shaping.shape(&climb).command(&LIMITS, 0.25).velocity_body_mps.z, -1.0, "scale is horizontal");
    }

    #[test]
    fn speed_scale_steps_and_saturates() {
        assert_eq!(step_scale(3, true, false), 2);
        assert_eq!(step_scale(0, true, false), 0);
        assert_eq!(step_scale(3, false, true), 3);
        assert_eq!(step_scale(1, true, true), 1, "both at once: no change");
        let shaping = Shaping::default();
        let full = RawSticks { right_y: 1.0, ..Default::default() };
        let half = shaping.shape(&full).command(&LIMITS, SPEED_SCALES[step_scale(3, true, false) - 1]);
        assert!((half.velocity_body_mps.x - 1.0).abs() < 1e-6, "{}", half.velocity_body_mps);
    }

    #[test]
    fn centred_means_both_sticks_inside_their_deadzones() {
        let shaping = Shaping::default();
        assert!(shaping.centred(&RawSticks { left_x: 0.05, right_y: -0.05, ..Default::default() }));
        assert!(!shaping.centred(&RawSticks { left_y: 0.5, ..Default::default() }));
    }
}
