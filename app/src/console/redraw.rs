//! When the console draws: no faster than the display refreshes, and only a few times a second
//! while nothing on screen changes (the vehicle landed and still, no input), so a software
//! renderer leaves the CPU to the control loop instead of drawing the same picture again.
//!
//! Something changed when new telemetry shows a different picture ([`visible_change`]: the
//! vehicle moved or turned, a scan came, the phase, input gate, notices or link state changed),
//! a window event came (the pointer, keys, a resize), or egui asked to repaint (an animation).
//! The window asks [`Redraw::due`] after every batch of events and wakes at least every
//! [`Redraw::POLL`] to take telemetry.

use std::time::{Duration, Instant};

use super::protocol::Telemetry;

/// The schedule of frames.
#[derive(Debug, Clone)]
pub struct Redraw {
    frame_interval: Duration,
    last_frame: Option<Instant>,
    changed: bool,
    egui_wants: Option<Instant>,
}

impl Redraw {
    /// A frame at least this often, even when nothing changed (clocks and ages on screen).
    pub const IDLE_INTERVAL: Duration = Duration::from_millis(500);
    /// How often the window wakes to take telemetry when no frame is due.
    pub const POLL: Duration = Duration::from_millis(20);
    /// The refresh rate assumed when the display does not say.
    pub const DEFAULT_REFRESH_HZ: f64 = 60.0;

    /// A schedule for a display refreshing at `refresh_hz` (the default when `None` or not
    /// positive).
    pub fn new(refresh_hz: Option<f64>) -> Self {
        let hz = refresh_hz.filter(|hz| *hz > 0.0 && hz.is_finite()).unwrap_or(Self::DEFAULT_REFRESH_HZ);
        Self { frame_interval: Duration::from_secs_f64(1.0 / hz), last_frame: None, changed: true, egui_wants: None }
    }

    /// Something on screen changed.
    pub fn changed(&mut self) {
        self.changed = true;
    }

    /// A frame was drawn at `now`; egui wants the next after `egui_delay` (`Duration::MAX`
    /// when it does not).
    pub fn drawn(&mut self, now: Instant, egui_delay: Duration) {
        self.last_frame = Some(now);
        self.changed = false;
        self.egui_wants = now.checked_add(egui_delay);
    }

    /// When the next frame is due.
    pub fn due(&self) -> Instant {
        let Some(last) = self.last_frame else { return Instant::now() };
        let soonest = last + self.frame_interval;
        let wanted = if self.changed { soonest } else { last + Self::IDLE_INTERVAL };
        match self.egui_wants {
            Some(at) => wanted.min(at.max(soonest)),
            None => wanted,
        }
    }

    /// The shortest time between frames.
    pub fn frame_interval(&self) -> Duration {
        self.frame_interval
    }
}

/// Whether `new` telemetry shows something `old` did not.
pub fn visible_change(old: Option<&Telemetry>, new: &Telemetry) -> bool {
    let Some(old) = old else { return true };
    let (a, b) = (&old.state, &new.state);
    let moved = (a.position_m - b.position_m).norm() > 1e-3 || a.attitude.angle_to(&b.attitude) > 1e-3;
    let (la, lb) = (&old.link_status, &new.link_status);
    moved
        || new.scan.is_some()
        || old.phase != new.phase
        || old.gate != new.gate
        || old.source != new.source
        || old.assist_enabled != new.assist_enabled
        || old.notice != new.notice
        || old.config_error != new.config_error
        || (la.state, la.failsafe, la.not_ready, la.battery_low)
            != (lb.state, lb.failsafe, lb.not_ready, lb.battery_low)
        || (old.intervention - new.intervention).abs() > 0.01
        || old.replay.as_ref().map(|r| r.playing) != new.replay.as_ref().map(|r| r.playing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_follow_changes_no_faster_than_the_display() {
        let mut r = Redraw::new(Some(50.0));
        let t0 = Instant::now();
        assert!(r.due() <= Instant::now(), "the first frame at once");
        r.drawn(t0, Duration::MAX);
        assert_eq!(r.due(), t0 + Redraw::IDLE_INTERVAL, "nothing changed: the idle rate");
        r.changed();
        assert_eq!(r.due(), t0 + Duration::from_millis(20), "changed: the display's rate, not sooner");
        r.drawn(t0, Duration::ZERO);
        assert_eq!(r.due(), t0 + Duration::from_millis(20), "egui's 'now' still waits for the display");
        r.drawn(t0, Duration::from_millis(100));
        assert_eq!(r.due(), t0 + Duration::from_millis(100), "an animation's frame before the idle one");
        assert_eq!(Redraw::new(None).frame_interval(), Duration::from_secs_f64(1.0 / 60.0));
        assert_eq!(Redraw::new(Some(0.0)).frame_interval(), Duration::from_secs_f64(1.0 / 60.0));
    }

    #[test]
    fn a_still_vehicle_is_no_change_and_a_moving_one_is() {
        let still = Telemetry::landed();
        assert!(visible_change(None, &still));
        assert!(!visible_change(Some(&still), &still.clone()));
        let mut moved = still.clone();
        moved.state.position_m.x += 0.01;
        assert!(visible_change(Some(&still), &moved));
        let mut refused = still.clone();
        refused.notice = Some("take-off refused".into());
        assert!(visible_change(Some(&still), &refused));
    }
}
