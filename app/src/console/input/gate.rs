//! The input gate: whether the pilot's stick may fly the vehicle right now.
//!
//! The stick passes only while the device is connected and its latest reading is at most
//! [`STALE_S`] old. The moment either fails the gate closes (the console commands zero, a hover)
//! and shows why. It does not reopen when the input comes back: the pilot must first centre
//! both sticks, so a stick held over while the link dropped cannot send the vehicle off on its
//! own. The console starts closed, waiting for a centred stick, for the same reason.

/// Oldest input the gate lets through.
pub const STALE_S: f64 = 0.2;

/// Why the gate is closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Closed {
    /// No device, or it went away.
    Disconnected,
    /// The device is there but its last reading is too old.
    Stale,
    /// Input is live again (or the console just started): waiting for centred sticks.
    AwaitingCentre,
}

impl Closed {
    /// The banner the console shows.
    pub fn banner(self) -> &'static str {
        match self {
            Self::Disconnected => "Controller disconnected: hovering",
            Self::Stale => "Controller input stale (over 200 ms): hovering",
            Self::AwaitingCentre => "Centre both sticks to take control",
        }
    }
}

/// The gate's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GateState {
    /// The stick flies.
    Open,
    /// The stick is ignored; the console commands zero.
    Closed(Closed),
}

/// The state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputGate {
    state: GateState,
}

impl Default for InputGate {
    fn default() -> Self {
        Self { state: GateState::Closed(Closed::AwaitingCentre) }
    }
}

impl InputGate {
    /// The state now.
    pub fn state(&self) -> GateState {
        self.state
    }

    /// Whether the stick flies.
    pub fn is_open(&self) -> bool {
        self.state == GateState::Open
    }

    /// Advances with the latest reading: `connected`, its age and whether the sticks are centred.
    pub fn update(&mut self, connected: bool, age_s: f64, centred: bool) -> GateState {
        let fresh = age_s.is_finite() && age_s <= STALE_S;
        self.state = match (connected, fresh, self.state) {
            (false, _, _) => GateState::Closed(Closed::Disconnected),
            (true, false, _) => GateState::Closed(Closed::Stale),
            (true, true, GateState::Open) => GateState::Open,
            (true, true, GateState::Closed(_)) if centred => GateState::Open,
            (true, true, GateState::Closed(_)) => GateState::Closed(Closed::AwaitingCentre),
        };
        self.state
    }
}

/// A control that acts only after being held for `hold_s`, so a slip of the thumb cannot take
/// off or land; shows its progress while held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldToConfirm {
    hold_s: f64,
    since_s: Option<f64>,
    fired: bool,
}

impl HoldToConfirm {
    /// A control confirmed after `hold_s`.
    pub fn new(hold_s: f64) -> Self {
        Self { hold_s, since_s: None, fired: false }
    }

    /// Advances with the button's state; true exactly once per hold, when it completes.
    pub fn update(&mut self, pressed: bool, now_s: f64) -> bool {
        if !pressed {
            self.since_s = None;
            self.fired = false;
            return false;
        }
        let since = *self.since_s.get_or_insert(now_s);
        if !self.fired && now_s - since >= self.hold_s {
            self.fired = true;
            return true;
        }
        false
    }

    /// Fraction of the hold done, 0 when released.
    pub fn progress(&self, now_s: f64) -> f32 {
        match self.since_s {
            Some(since) if !self.fired => ((now_s - since) / self.hold_s).clamp(0.0, 1.0) as f32,
            Some(_) => 1.0,
            None => 0.0,
        }
    }
}

/// Rising edges of a button.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Edge {
    was: bool,
}

impl Edge {
    /// True on the reading where `pressed` turns on.
    pub fn rising(&mut self, pressed: bool) -> bool {
        let rose = pressed && !self.was;
        self.was = pressed;
        rose
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_closed_until_the_sticks_are_centred() {
        let mut g = InputGate::default();
        assert_eq!(g.update(true, 0.0, false), GateState::Closed(Closed::AwaitingCentre));
        assert_eq!(g.update(true, 0.0, true), GateState::Open);
        assert_eq!(g.update(true, 0.0, false), GateState::Open, "deflecting an open stick is flying");
    }

    #[test]
    fn disconnect_and_stale_close_at_once_and_need_a_recentre() {
        let mut g = InputGate::default();
        g.update(true, 0.0, true);
        assert_eq!(g.update(false, 0.0, false), GateState::Closed(Closed::Disconnected));
        // Back, stick still held over: stays closed.
        assert_eq!(g.update(true, 0.0, false), GateState::Closed(Closed::AwaitingCentre));
        assert_eq!(g.update(true, 0.01, true), GateState::Open);
        assert_eq!(g.update(true, STALE_S + 0.001, false), GateState::Closed(Closed::Stale));
        assert_eq!(g.update(true, STALE_S, false), GateState::Closed(Closed::AwaitingCentre));
        assert_eq!(g.update(true, f64::NAN, true), GateState::Closed(Closed::Stale), "no timestamp is stale");
    }

    #[test]
    fn hold_fires_once_after_the_hold_time() {
        let mut h = HoldToConfirm::new(1.0);
        assert!(!h.update(true, 0.0));
        assert!((h.progress(0.5) - 0.5).abs() < 1e-6);
        assert!(!h.update(true, 0.99));
        assert!(h.update(true, 1.0));
        assert!(!h.update(true, 2.0), "once per hold");
        assert!(!h.update(false, 2.1));
        assert_eq!(h.progress(2.1), 0.0);
        assert!(!h.update(true, 3.0), "a new hold starts over");
    }

    #[test]
    fn edges_fire_on_press_only() {
        let mut e = Edge::default();
        assert!(e.rising(true));
        assert!(!e.rising(true));
        assert!(!e.rising(false));
        assert!(e.rising(true));
    }
}
