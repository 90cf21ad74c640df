//! The gilrs backend: the first connected gamepad, read with gilrs's standard (SDL-style)
//! mapping, so an Xbox pad's A/B/Y/Start/LB/RB and sticks land where [`super::pilot`] expects.
//! Rumble plays one endless strong-motor effect and sets its gain each frame.

use gilrs::ff::{BaseEffect, BaseEffectType, Effect, EffectBuilder, Repeat};
use gilrs::{Axis, Button, GamepadId, Gilrs};

use super::pilot::{Buttons, InputSample, PilotInput, RawSticks};

/// gilrs and the pad in use.
pub struct GamepadInput {
    gilrs: Option<Gilrs>,
    active: Option<GamepadId>,
    rumble: Option<(GamepadId, Effect)>,
    status: String,
}

impl std::fmt::Debug for GamepadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GamepadInput").field("active", &self.active).field("status", &self.status).finish()
    }
}

impl GamepadInput {
    /// Starts gilrs. Where it cannot start (no udev, say) the backend stays, reporting no pad.
    pub fn new() -> Self {
        match Gilrs::new() {
            Ok(gilrs) => Self { gilrs: Some(gilrs), active: None, rumble: None, status: "no gamepad".into() },
            Err(e) => {
                tracing::warn!("gamepads unavailable: {e}");
                Self { gilrs: None, active: None, rumble: None, status: format!("gamepads unavailable: {e}") }
            }
        }
    }

    /// Whether a pad is connected now.
    pub fn is_connected(&self) -> bool {
        self.active.is_some()
    }
}

impl Default for GamepadInput {
    fn default() -> Self {
        Self::new()
    }
}

impl PilotInput for GamepadInput {
    fn name(&self) -> &str {
        &self.status
    }

    fn poll(&mut self, now_s: f64) -> InputSample {
        let Some(gilrs) = &mut self.gilrs else {
            return InputSample { device: self.status.clone(), stamp_s: now_s, ..Default::default() };
        };
        while gilrs.next_event().is_some() {}
        self.active = gilrs.gamepads().find(|(_, g)| g.is_connected()).map(|(id, _)| id);
        let Some(pad) = self.active.map(|id| gilrs.gamepad(id)) else {
            self.status = "no gamepad".into();
            return InputSample { device: self.status.clone(), stamp_s: now_s, ..Default::default() };
        };
        self.status = pad.name().to_owned();
        InputSample {
            sticks: RawSticks {
                left_x: pad.value(Axis::LeftStickX),
                left_y: pad.value(Axis::LeftStickY),
                right_x: pad.value(Axis::RightStickX),
                right_y: pad.value(Axis::RightStickY),
            },
            buttons: Buttons {
                takeoff: pad.is_pressed(Button::South),
                land: pad.is_pressed(Button::East),
                assist_toggle: pad.is_pressed(Button::North),
                emergency: pad.is_pressed(Button::Start),
                slower: pad.is_pressed(Button::LeftTrigger),
                faster: pad.is_pressed(Button::RightTrigger),
            },
            connected: true,
            device: self.status.clone(),
            stamp_s: now_s,
        }
    }

    fn rumble(&mut self, strength: f32) {
        let (Some(gilrs), Some(id)) = (&mut self.gilrs, self.active) else { return };
        if self.rumble.as_ref().is_none_or(|(pad, _)| *pad != id) {
            self.rumble = None;
            if !gilrs.gamepad(id).is_ff_supported() {
                return;
            }
            let effect = EffectBuilder::new()
                .add_effect(BaseEffect { kind: BaseEffectType::Strong { magnitude: u16::MAX }, ..Default::default() })
                .repeat(Repeat::Infinitely)
                .gamepads(&[id])
                .gain(0.0)
                .finish(gilrs);
            match effect.and_then(|e| e.play().map(|()| e)) {
                Ok(e) => self.rumble = Some((id, e)),
                Err(e) => tracing::debug!("no rumble: {e}"),
            }
        }
        if let Some((_, effect)) = &self.rumble {
            // A failed gain update only loses feedback; flying goes on.
            // A pad that refuses a new gain keeps the old one; rumble is a cue, not a control.
            effect.set_gain(strength.clamp(0.0, 1.0)).ok();
        }
    }
}
