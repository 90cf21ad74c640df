//! Log replay behind the [`Link`] abstraction: a recorded flight's states and scans played back
//! on a clock that the caller's control periods advance (times the playback speed), and that
//! can pause and seek. Commands are taken and ignored: a log cannot be flown differently, only
//! re-assisted (what-if). The log format lives with the recorder; this side only asks a
//! [`RecordedFlight`] for the states and for the newest scan at a time (which a log answers
//! through its index, so clouds are never all in memory).

use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::link::Link;
use crate::status::LinkStatus;
use crate::LinkError;
use assist::VerticalRanges;

/// What a replay plays.
pub trait RecordedFlight: Send {
    /// Every recorded state, in time order (at least one).
    fn states(&self) -> &[VehicleState];
    /// The recording time of the newest scan at or before `t_s` (cheap: asked every period).
    fn scan_time_at(&self, t_s: f64) -> Option<f64>;
    /// The newest scan recorded at or before `t_s`, with its recording time (may read the
    /// recording: asked only when [`RecordedFlight::scan_time_at`] names a new one).
    fn scan_at(&self, t_s: f64) -> Result<Option<(f64, Scan)>, LinkError>;
    /// The link's status recorded at `t_s`.
    fn status_at(&self, t_s: f64) -> LinkStatus;
    /// The rangefinders' readings recorded with state `index` ([`Link::ranges`]); none by
    /// default, for recordings that keep none.
    fn ranges_at(&self, _index: usize) -> VerticalRanges {
        VerticalRanges::default()
    }
}

/// The replaying link.
pub struct ReplayLink<F: RecordedFlight> {
    flight: F,
    name: String,
    time_s: f64,
    speed: f64,
    playing: bool,
    delivered_s: Option<f64>,
    read_error: Option<String>,
}

impl<F: RecordedFlight> ReplayLink<F> {
    /// The last scan that could not be read, if one could not.
    pub fn read_error(&self) -> Option<&str> {
        self.read_error.as_deref()
    }

    /// A replay of `flight`, named `name`, at its start, playing at 1x.
    pub fn new(flight: F, name: &str) -> Result<Self, LinkError> {
        let start = flight
            .states()
            .first()
            .map(|s| s.time_s)
            .ok_or_else(|| LinkError::Replay { what: "the recording has no state".into(), source: None })?;
        Ok(Self {
            flight,
            name: name.to_owned(),
            time_s: start,
            speed: 1.0,
            playing: true,
            delivered_s: None,
            read_error: None,
        })
    }

    /// The recording.
    pub fn flight(&self) -> &F {
        &self.flight
    }

    /// First and last recorded time.
    pub fn span_s(&self) -> (f64, f64) {
        let s = self.flight.states();
        (s.first().map_or(0.0, |s| s.time_s), s.last().map_or(0.0, |s| s.time_s))
    }

    /// The playback time.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The index of the state shown.
    pub fn index(&self) -> usize {
        self.flight.states().partition_point(|s| s.time_s <= self.time_s).saturating_sub(1)
    }

    /// Jumps to `t_s` (clamped to the recording); the next scan is the newest by then.
    pub fn seek(&mut self, t_s: f64) {
        let (start, end) = self.span_s();
        self.time_s = t_s.clamp(start, end);
        self.delivered_s = None;
    }

    /// Plays or pauses; playing from the end starts over.
    pub fn play(&mut self, on: bool) {
        let (start, end) = self.span_s();
        if on && self.time_s >= end {
            self.seek(start);
        }
        self.playing = on;
    }

    /// Whether it plays.
    pub fn playing(&self) -> bool {
        self.playing
    }

    /// Playback speed (positive).
    pub fn set_speed(&mut self, speed: f64) {
        if speed.is_finite() && speed > 0.0 {
            self.speed = speed;
        }
    }

    /// The speed.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The next scan to deliver, if a newer one than the last delivered is due; errors reading
    /// the recording come back as such.
    pub fn next_scan(&mut self) -> Result<Option<Scan>, LinkError> {
        let newest = self.flight.scan_time_at(self.time_s);
        if newest.is_none() || newest == self.delivered_s {
            return Ok(None);
        }
        let Some((at, scan)) = self.flight.scan_at(self.time_s)? else { return Ok(None) };
        self.delivered_s = Some(at);
        Ok(Some(scan))
    }
}

impl<F: RecordedFlight> Link for ReplayLink<F> {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&self) -> VehicleState {
        self.flight.states()[self.index()]
    }

    /// A scan that cannot be read is kept, with its causes, as [`ReplayLink::read_error`]
    /// (until a read succeeds) and delivers nothing.
    fn take_scan(&mut self) -> Option<Scan> {
        match self.next_scan() {
            Ok(scan) => {
                if scan.is_some() {
                    self.read_error = None;
                }
                scan
            }
            Err(e) => {
                let mut text = e.to_string();
                let mut cause = std::error::Error::source(&e);
                while let Some(c) = cause {
                    text = format!("{text}: {c}");
                    cause = c.source();
                }
                self.read_error = Some(text);
                None
            }
        }
    }

    /// Advances the playback by `period_s` times the speed, if playing; the command is ignored.
    fn command(&mut self, _command: &VehicleCommand, period_s: f64) -> Result<(), LinkError> {
        if self.playing {
            let (_, end) = self.span_s();
            self.time_s = (self.time_s + period_s * self.speed).min(end);
            if self.time_s >= end {
                self.playing = false;
            }
        }
        Ok(())
    }

    fn status(&self) -> LinkStatus {
        self.flight.status_at(self.time_s)
    }

    /// The readings recorded with the state shown.
    fn ranges(&self) -> VerticalRanges {
        self.flight.ranges_at(self.index())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    struct Fake {
        states: Vec<VehicleState>,
        scans: Vec<(f64, Scan)>,
        reads: std::cell::Cell<usize>,
    }

    impl RecordedFlight for Fake {
        fn states(&self) -> &[VehicleState] {
            &self.states
        }
        fn scan_time_at(&self, t_s: f64) -> Option<f64> {
            self.scans.iter().rev().find(|(at, _)| *at <= t_s).map(|(at, _)| *at)
        }
        fn scan_at(&self, t_s: f64) -> Result<Option<(f64, Scan)>, LinkError> {
            self.reads.set(self.reads.get() + 1);
            Ok(self.scans.iter().rev().find(|(at, _)| *at <= t_s).cloned())
        }
        fn status_at(&self, _t_s: f64) -> LinkStatus {
            LinkStatus::simulated()
        }
        /// Each state's recorded height, its index in centimetres, and the roof 2 m above the
        /// ground (none for the first).
        fn ranges_at(&self, index: usize) -> VerticalRanges {
            let ground_m = (index > 0).then(|| index as f64 / 100.0);
            VerticalRanges { ground_m, ceiling_m: ground_m.map(|g| 2.0 - g) }
        }
    }

    fn fake() -> Fake {
        let state = |t: f64| VehicleState {
            time_s: t,
            position_m: Point3::new(t, 0.0, 1.0),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::x(),
        };
        let scan = |t: f64| Scan {
            capture_time_s: t,
            world_from_body_position_m: Point3::origin(),
            world_from_body_rotation: UnitQuaternion::identity(),
            points: Vec::new(),
        };
        Fake {
            states: (0..100).map(|k| state(k as f64 * 0.01)).collect(),
            scans: vec![(0.0, scan(0.0)), (0.5, scan(0.5))],
            reads: std::cell::Cell::new(0),
        }
    }

    #[test]
    fn plays_at_speed_delivers_each_scan_once_and_seeks() {
        let mut link = ReplayLink::new(fake(), "log").unwrap();
        assert!(link.take_scan().is_some(), "the first scan");
        assert!(link.take_scan().is_none(), "once");
        link.set_speed(2.0);
        for _ in 0..24 {
            link.command(&VehicleCommand::MotorsOff, 0.01).unwrap();
            assert!(link.take_scan().is_none());
        }
        assert_eq!(link.flight().reads.get(), 1, "the recording is read only for a new scan");
        link.command(&VehicleCommand::MotorsOff, 0.01).unwrap();
        assert!((link.state().time_s - 0.5).abs() < 1e-9, "{}", link.state().time_s);
        assert_eq!(link.take_scan().map(|s| s.capture_time_s), Some(0.5));
        assert_eq!(
            link.ranges(),
            VerticalRanges { ground_m: Some(0.5), ceiling_m: Some(1.5) },
            "the readings recorded with the state shown"
        );
        link.seek(0.1);
        assert!((link.state().position_m.x - 0.1).abs() < 1e-9);
        assert_eq!(link.ranges(), VerticalRanges { ground_m: Some(0.1), ceiling_m: Some(1.9) });
        assert_eq!(link.take_scan().map(|s| s.capture_time_s), Some(0.0), "after a seek: the newest by then");
        link.seek(5.0);
        assert!((link.time_s() - 0.99).abs() < 1e-9, "clamped");
        link.command(&VehicleCommand::MotorsOff, 0.01).unwrap();
        assert!(!link.playing(), "stops at the end");
        link.play(true);
        assert!(link.time_s() < 1e-9, "playing from the end starts over");
        let empty = Fake { states: Vec::new(), scans: Vec::new(), reads: std::cell::Cell::new(0) };
        assert!(ReplayLink::new(empty, "empty").is_err());
    }
}
