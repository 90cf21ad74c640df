//! Pilot input: devices behind [`pilot::PilotInput`] (a gamepad through gilrs, the keyboard),
//! stick shaping, the input gate's stale/disconnect rules, and [`Pilot`], which turns the
//! device in use into a stick report and confirmed requests each UI frame.

pub mod gamepad;
pub mod gate;
pub mod keyboard;
pub mod pilot;
pub mod shaping;

use gate::{Edge, HoldToConfirm};
use pilot::{InputSample, PilotInput, PilotLimits, ShapedSticks, Shaping, SPEED_SCALES};

use super::protocol::StickReport;
use crate::flight::Request;

/// Hold time that confirms a take-off or a landing.
pub const CONFIRM_HOLD_S: f64 = 1.0;
/// Hold time of the emergency stop: long enough not to be a brush, short enough to be quick.
pub const EMERGENCY_HOLD_S: f64 = 0.3;

/// One frame's worth of pilot input.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotFrame {
    /// The raw reading.
    pub sample: InputSample,
    /// After deadzone and expo.
    pub shaped: ShapedSticks,
    /// For the control loop.
    pub report: StickReport,
    /// Requests confirmed this frame.
    pub requests: Vec<Request>,
    /// The assist toggle was pressed.
    pub toggle_assist: bool,
}

/// The devices and the console's reading of them.
pub struct Pilot {
    /// The gamepad backend.
    pub gamepad: gamepad::GamepadInput,
    /// The keyboard backend.
    pub keyboard: keyboard::KeyboardInput,
    /// Deadzones and expo (the settings panel edits them).
    pub shaping: Shaping,
    /// Full-stick rates.
    pub limits: PilotLimits,
    /// Index into [`SPEED_SCALES`].
    pub scale_index: usize,
    takeoff: HoldToConfirm,
    land: HoldToConfirm,
    emergency: HoldToConfirm,
    assist_edge: Edge,
    slower_edge: Edge,
    faster_edge: Edge,
}

impl Pilot {
    /// Both backends, full speed scale.
    pub fn new(limits: PilotLimits) -> Self {
        Self {
            gamepad: gamepad::GamepadInput::new(),
            keyboard: keyboard::KeyboardInput::default(),
            shaping: Shaping::default(),
            limits,
            scale_index: SPEED_SCALES.len() - 1,
            takeoff: HoldToConfirm::new(CONFIRM_HOLD_S),
            land: HoldToConfirm::new(CONFIRM_HOLD_S),
            emergency: HoldToConfirm::new(EMERGENCY_HOLD_S),
            assist_edge: Edge::default(),
            slower_edge: Edge::default(),
            faster_edge: Edge::default(),
        }
    }

    /// The speed scale in use.
    pub fn scale(&self) -> f64 {
        SPEED_SCALES[self.scale_index.min(SPEED_SCALES.len() - 1)]
    }

    /// Hold progress of take-off, landing and emergency, for the on-screen indicators.
    pub fn hold_progress(&self, now_s: f64) -> [f32; 3] {
        [self.takeoff.progress(now_s), self.land.progress(now_s), self.emergency.progress(now_s)]
    }

    /// Reads the device in use (the gamepad when one is connected, else the keyboard). The
    /// on-screen hold buttons (`screen_holds`: take-off, land) count as the pad's buttons.
    pub fn frame(&mut self, now_s: f64, screen_holds: [bool; 2]) -> PilotFrame {
        let pad = self.gamepad.poll(now_s);
        let sample = if pad.connected { pad } else { self.keyboard.poll(now_s) };
        self.read(sample, now_s, screen_holds)
    }

    /// The pure part of [`Pilot::frame`], for a given reading.
    pub fn read(&mut self, sample: InputSample, now_s: f64, screen_holds: [bool; 2]) -> PilotFrame {
        let b = sample.buttons;
        let mut requests = Vec::new();
        if self.emergency.update(b.emergency, now_s) {
            requests.push(Request::Emergency);
        }
        if self.takeoff.update(b.takeoff || screen_holds[0], now_s) {
            requests.push(Request::Takeoff);
        }
        if self.land.update(b.land || screen_holds[1], now_s) {
            requests.push(Request::Land);
        }
        let (slower, faster) = (self.slower_edge.rising(b.slower), self.faster_edge.rising(b.faster));
        self.scale_index = pilot::step_scale(self.scale_index, slower, faster);
        let toggle_assist = self.assist_edge.rising(b.assist_toggle);
        let shaped = self.shaping.shape(&sample.sticks);
        let report = StickReport {
            command: shaped.command(&self.limits, self.scale()),
            connected: sample.connected,
            centred: self.shaping.centred(&sample.sticks),
            stamp_s: sample.stamp_s,
        };
        PilotFrame { sample, shaped, report, requests, toggle_assist }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilot::{Buttons, RawSticks};

    fn pilot() -> Pilot {
        Pilot::new(PilotLimits { max_speed_mps: 2.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.0 })
    }

    fn sample(buttons: Buttons, right_y: f32, t: f64) -> InputSample {
        InputSample {
            sticks: RawSticks { right_y, ..Default::default() },
            buttons,
            connected: true,
            device: "test".into(),
            stamp_s: t,
        }
    }

    #[test]
    fn holds_confirm_requests_and_presses_step_the_scale() {
        let mut p = pilot();
        let a = Buttons { takeoff: true, ..Default::default() };
        assert!(p.read(sample(a, 0.0, 0.0), 0.0, [false; 2]).requests.is_empty());
        assert_eq!(p.read(sample(a, 0.0, 1.0), 1.0, [false; 2]).requests, vec![Request::Takeoff]);
        let start = Buttons { emergency: true, ..Default::default() };
        p.read(sample(start, 0.0, 1.1), 1.1, [false; 2]);
        assert_eq!(p.read(sample(start, 0.0, 1.45), 1.45, [false; 2]).requests, vec![Request::Emergency]);
        let lb = Buttons { slower: true, ..Default::default() };
        p.read(sample(lb, 0.0, 2.0), 2.0, [false; 2]);
        p.read(sample(lb, 0.0, 2.1), 2.1, [false; 2]);
        assert_eq!(p.scale(), 0.75, "one press, one step, however long it is held");
        let f = p.read(sample(Buttons::default(), 1.0, 2.2), 2.2, [false; 2]);
        assert!((f.report.command.velocity_body_mps.x - 1.5).abs() < 1e-6, "{:?}", f.report);
        assert!(!f.report.centred);
    }

    #[test]
    fn the_screen_button_holds_like_the_pad() {
        let mut p = pilot();
        p.read(sample(Buttons::default(), 0.0, 0.0), 0.0, [false, true]);
        assert_eq!(p.read(sample(Buttons::default(), 0.0, 1.0), 1.0, [false, true]).requests, vec![Request::Land]);
    }
}
