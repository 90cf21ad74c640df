//! The setpoint stream each autopilot needs, as rules the link can check: velocity setpoints go
//! out at [`RATE_HZ`]; PX4 enters OFFBOARD only after setpoints have streamed for a while
//! ([`PX4_WARM_UP_S`], with no gap over [`PX4_MAX_GAP_S`]) and leaves it when they stop for
//! `COM_OF_LOSS_T` (1 s by default); ArduPilot in GUIDED takes velocity commands at any time and
//! stops the vehicle when none came for 3 s. [`Stream::vehicle_gives_up_s`] says when the
//! vehicle itself will act if the stream stops, for the console's banner.

/// Setpoints per second.
pub const RATE_HZ: f64 = 50.0;
/// Streaming time PX4 needs before the switch to OFFBOARD.
pub const PX4_WARM_UP_S: f64 = 1.0;
/// A gap longer than this restarts PX4's warm-up.
pub const PX4_MAX_GAP_S: f64 = 0.5;
/// PX4's `COM_OF_LOSS_T` default: offboard signal lost after this.
pub const PX4_OFFBOARD_LOSS_S: f64 = 1.0;
/// ArduPilot's GUIDED velocity command timeout.
pub const ARDUPILOT_VELOCITY_TIMEOUT_S: f64 = 3.0;

/// Which autopilot, from its HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Autopilot {
    /// `MAV_AUTOPILOT_PX4`.
    Px4,
    /// `MAV_AUTOPILOT_ARDUPILOTMEGA`.
    #[serde(rename = "ardupilot")]
    ArduPilot,
}

impl std::fmt::Display for Autopilot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Px4 => "px4",
            Self::ArduPilot => "ardupilot",
        })
    }
}

/// The setpoints sent so far.
#[derive(Debug, Clone, Copy)]
pub struct Stream {
    autopilot: Autopilot,
    since_s: Option<f64>,
    last_s: Option<f64>,
}

impl Stream {
    /// Nothing sent yet.
    pub fn new(autopilot: Autopilot) -> Self {
        Self { autopilot, since_s: None, last_s: None }
    }

    /// Whether the next setpoint is due at `now_s`.
    pub fn due(&self, now_s: f64) -> bool {
        self.last_s.is_none_or(|last| now_s - last >= 1.0 / RATE_HZ - 1e-9)
    }

    /// A setpoint went out at `now_s`.
    pub fn sent(&mut self, now_s: f64) {
        let gap_broke = self.last_s.is_none_or(|last| now_s - last > PX4_MAX_GAP_S);
        if gap_broke {
            self.since_s = Some(now_s);
        }
        self.last_s = Some(now_s);
    }

    /// Whether the autopilot will accept the switch to its external-control mode now.
    pub fn ready_for_mode_switch(&self, now_s: f64) -> bool {
        match self.autopilot {
            Autopilot::ArduPilot => true,
            Autopilot::Px4 => match (self.since_s, self.last_s) {
                (Some(since), Some(last)) => now_s - last <= PX4_MAX_GAP_S && last - since >= PX4_WARM_UP_S - 1e-9,
                _ => false,
            },
        }
    }

    /// When the vehicle will act on its own if nothing more is sent (PX4: offboard loss;
    /// ArduPilot: the velocity timeout), or `None` before the first setpoint.
    pub fn vehicle_gives_up_s(&self) -> Option<f64> {
        let after = match self.autopilot {
            Autopilot::Px4 => PX4_OFFBOARD_LOSS_S,
            Autopilot::ArduPilot => ARDUPILOT_VELOCITY_TIMEOUT_S,
        };
        self.last_s.map(|last| last + after)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stream_for(autopilot: Autopilot, from_s: f64, to_s: f64) -> Stream {
        let mut s = Stream::new(autopilot);
        let mut t = from_s;
        while t <= to_s + 1e-9 {
            if s.due(t) {
                s.sent(t);
            }
            t += 0.01;
        }
        s
    }

    #[test]
    fn px4_needs_a_second_of_setpoints_before_offboard() {
        let s = stream_for(Autopilot::Px4, 0.0, 0.5);
        assert!(!s.ready_for_mode_switch(0.5));
        let s = stream_for(Autopilot::Px4, 0.0, 1.0);
        assert!(s.ready_for_mode_switch(1.0));
        assert!(!s.ready_for_mode_switch(1.6), "a gap over 0.5 s: not streaming any more");
        assert_eq!(s.vehicle_gives_up_s().map(|t| (t * 100.0).round() / 100.0), Some(2.0));
        // A gap restarts the warm-up.
        let mut s = stream_for(Autopilot::Px4, 0.0, 1.0);
        s.sent(2.0);
        assert!(!s.ready_for_mode_switch(2.0));
    }

    #[test]
    fn ardupilot_takes_guided_at_once_and_stops_after_three_seconds() {
        let s = Stream::new(Autopilot::ArduPilot);
        assert!(s.ready_for_mode_switch(0.0));
        assert_eq!(s.vehicle_gives_up_s(), None);
        let s = stream_for(Autopilot::ArduPilot, 0.0, 0.1);
        assert!((s.vehicle_gives_up_s().unwrap() - 3.1).abs() < 0.011);
    }

    #[test]
    fn setpoints_go_out_at_fifty_hertz() {
        let s = stream_for(Autopilot::Px4, 0.0, 0.99);
        let mut count = Stream::new(Autopilot::Px4);
        let mut n = 0;
        let mut t = 0.0;
        while t < 1.0 - 1e-9 {
            if count.due(t) {
                count.sent(t);
                n += 1;
            }
            t += 0.001;
        }
        assert_eq!(n, 50);
        assert!(s.due(1.1));
    }
}
