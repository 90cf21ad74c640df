//! The keyboard backend, fed the window's key events (physical keys, so the layout does not
//! matter). Keys read as full deflection:
//!
//! | keys | does |
//! | --- | --- |
//! | W / S or Up / Down | forward / back |
//! | A / D or Left / Right | left / right |
//! | Space / Shift | climb / descend |
//! | Q / E | yaw left / right |
//! | T (hold) / L (hold) | take off / land |
//! | G | assist on/off |
//! | X (hold) | emergency stop |
//! | - / = | speed scale down / up |
//!
//! It counts as disconnected while the window has no keyboard focus: keys released elsewhere
//! never arrive, so a held key could otherwise stick.

use std::collections::HashSet;

use winit::keyboard::KeyCode;

use super::pilot::{Buttons, InputSample, PilotInput, RawSticks};

/// Keys held now and whether the window has focus.
#[derive(Debug, Clone, Default)]
pub struct KeyboardInput {
    held: HashSet<KeyCode>,
    focused: bool,
}

impl KeyboardInput {
    /// A key went down or up.
    pub fn key(&mut self, code: KeyCode, pressed: bool) {
        if pressed {
            self.held.insert(code);
        } else {
            self.held.remove(&code);
        }
    }

    /// The window gained or lost focus; losing it releases every key.
    pub fn focus(&mut self, focused: bool) {
        self.focused = focused;
        if !focused {
            self.held.clear();
        }
    }

    fn axis(&self, plus: &[KeyCode], minus: &[KeyCode]) -> f32 {
        let any = |keys: &[KeyCode]| keys.iter().any(|k| self.held.contains(k));
        f32::from(u8::from(any(plus))) - f32::from(u8::from(any(minus)))
    }

    /// The sticks and buttons the held keys make.
    pub fn sample(&self, now_s: f64) -> InputSample {
        use KeyCode as K;
        let held = |k: KeyCode| self.held.contains(&k);
        InputSample {
            sticks: RawSticks {
                left_x: self.axis(&[K::KeyE], &[K::KeyQ]),
                left_y: self.axis(&[K::Space], &[K::ShiftLeft, K::ShiftRight]),
                right_x: self.axis(&[K::KeyD, K::ArrowRight], &[K::KeyA, K::ArrowLeft]),
                right_y: self.axis(&[K::KeyW, K::ArrowUp], &[K::KeyS, K::ArrowDown]),
            },
            buttons: Buttons {
                takeoff: held(K::KeyT),
                land: held(K::KeyL),
                assist_toggle: held(K::KeyG),
                emergency: held(K::KeyX),
                slower: held(K::Minus),
                faster: held(K::Equal),
            },
            connected: self.focused,
            device: "keyboard".into(),
            stamp_s: now_s,
        }
    }
}

impl PilotInput for KeyboardInput {
    fn name(&self) -> &str {
        "keyboard"
    }

    fn poll(&mut self, now_s: f64) -> InputSample {
        self.sample(now_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_make_full_deflection_and_opposites_cancel() {
        let mut k = KeyboardInput::default();
        k.focus(true);
        k.key(KeyCode::KeyW, true);
        k.key(KeyCode::KeyQ, true);
        let s = k.poll(1.0);
        assert_eq!((s.sticks.right_y, s.sticks.left_x), (1.0, -1.0));
        k.key(KeyCode::ArrowDown, true);
        assert_eq!(k.poll(1.0).sticks.right_y, 0.0);
        assert!(k.poll(1.0).connected);
    }

    #[test]
    fn losing_focus_releases_everything_and_disconnects() {
        let mut k = KeyboardInput::default();
        k.focus(true);
        k.key(KeyCode::KeyD, true);
        k.key(KeyCode::KeyT, true);
        k.focus(false);
        let s = k.poll(2.0);
        assert!(!s.connected);
        assert_eq!(s.sticks, RawSticks::default());
        assert!(!s.buttons.takeoff);
    }
}
