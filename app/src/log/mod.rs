//! Flight logs (`spec/map-and-logs.md`): every flight, simulated or real, recorded to MCAP with
//! Foxglove's well-known schemas, and read back for `log info`, replay, what-if and pictures.
//!
//! What a cycle and a scan log, and the JSON payloads, are `crate::flight::record`'s.
//!
//! - `convert`: our types as Foxglove messages and back.
//! - `writer`: the MCAP writer; `recorder`: its thread, which never blocks the control loop.
//! - `reader`: the indexed reader (and the linear one for a log cut short by a crash).
//! - `info`: `groundstation log info` and the replay's markers; `whatif`: the flight cycle re-run
//!   over a log; `picture`: a log's 3-D view at one time.

pub mod convert;
pub mod info;
pub mod live;
pub mod picture;
pub mod reader;
pub mod recorder;
pub mod whatif;
pub mod writer;

use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

/// A topic written at a lower rate than the cycles: due when `period_s` has passed since it
/// last went out (to a nanosecond, so float time steps do not skip a beat).
#[derive(Debug, Clone, Copy)]
pub struct Every {
    period_s: f64,
    last_s: Option<f64>,
}

impl Every {
    /// Due at the first call, then every `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self { period_s, last_s: None }
    }

    /// Whether it is due at `t_s` (or `also` asks for it now); if so, it counts as sent, and
    /// the next is due a period later.
    pub fn due_or(&mut self, t_s: f64, also: bool) -> bool {
        let due = also || self.last_s.is_none_or(|at| t_s - at >= self.period_s - 1e-9);
        if due {
            self.last_s = Some(t_s);
        }
        due
    }

    /// Whether it is due at `t_s`; if so, it counts as sent.
    pub fn due(&mut self, t_s: f64) -> bool {
        self.due_or(t_s, false)
    }
}

/// The logs folder: `$XDG_DATA_HOME/groundstation/logs`, else `~/.local/share/groundstation/logs`.
pub fn logs_folder() -> anyhow::Result<PathBuf> {
    let data = match (std::env::var_os("XDG_DATA_HOME"), std::env::var_os("HOME")) {
        (Some(d), _) if !d.is_empty() => PathBuf::from(d),
        (_, Some(home)) => PathBuf::from(home).join(".local/share"),
        _ => anyhow::bail!("no XDG_DATA_HOME or HOME to put the logs folder in; say where with --record FILE"),
    };
    Ok(data.join("groundstation/logs"))
}

/// A new log's path in the logs folder, named by the UTC time: `flight-20261214-031502.mcap`.
pub fn default_path(now: SystemTime) -> anyhow::Result<PathBuf> {
    Ok(logs_folder()?.join(format!("flight-{}.mcap", utc_stamp(now))))
}

/// `YYYYMMDD-HHMMSS` in UTC (days to the civil date by Howard Hinnant's algorithm).
pub fn utc_stamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn every_is_due_once_a_period_and_when_asked() {
        let mut e = Every::new(0.1);
        let due: Vec<bool> = (0..25).map(|k| e.due(f64::from(k) * 0.01)).collect();
        assert_eq!(due.iter().filter(|d| **d).count(), 3, "0.0, 0.1, 0.2: {due:?}");
        assert!(due[0] && due[10] && due[20], "float steps do not skip a beat");
        assert!(e.due_or(0.23, true), "asked");
        assert!(!e.due(0.3), "the period restarts from the asked one");
        assert!(e.due(0.33));
    }

    #[test]
    fn stamps_are_utc_calendar_times() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101-000000");
        // 2026-12-14 03:15:02 UTC.
        assert_eq!(utc_stamp(UNIX_EPOCH + Duration::from_secs(1_797_218_102)), "20261214-031502");
        // 2024-02-29 23:59:59 UTC, a leap day.
        assert_eq!(utc_stamp(UNIX_EPOCH + Duration::from_secs(1_709_251_199)), "20240229-235959");
    }
}

/// The topics.
pub mod topics {
    /// `world -> base_link` each cycle.
    pub const TF: &str = "/tf";
    /// The vehicle's pose in `world`.
    pub const POSE: &str = "/vehicle/pose";
    /// The range sensor's points.
    pub const POINTS: &str = "/sensor/points";
    /// Occupied voxels.
    pub const MAP: &str = "/map/occupied";
    /// The SEPF shells.
    pub const SHELLS: &str = "/assist/shells";
    /// `V_in`, `v_r`, `V_ref` arrows.
    pub const ARROWS: &str = "/assist/arrows";
    /// The vertical rangefinders' beams to the floor and the ceiling they read (not in the
    /// spec's table: the readings themselves are in `/cmd/reference`).
    pub const RANGES: &str = "/sensor/ranges";
    /// The stick and `V_in` / `A_in`.
    pub const INPUT: &str = "/cmd/input";
    /// `V_ref` / `A_ref` and the assist's state.
    pub const REFERENCE: &str = "/cmd/reference";
    /// The link's state.
    pub const STATUS: &str = "/link/status";
    /// The assist's settings (not in the spec's table: what-if starts from them).
    pub const CONFIG: &str = "/assist/config";
    /// Every topic every log has, in the order above.
    pub const ALL: [&str; 11] = [TF, POSE, POINTS, MAP, SHELLS, ARROWS, RANGES, INPUT, REFERENCE, STATUS, CONFIG];
    /// A flight controller's report (MAVLink vehicles: mode, armed, GPS, its messages, the
    /// obstacle bins), whenever it changes, at most 10 Hz; no messages for other links.
    pub const VEHICLE: &str = "/link/vehicle";
    /// The vehicle's front camera: `foxglove.CompressedVideo`, H.264 in Annex B, one access unit
    /// a message (keyframes with their SPS and PPS), as it came off the link; no messages for
    /// a flight without video.
    pub const CAMERA: &str = "/camera/front";
    /// The camera's frame id in `/camera/front`.
    pub const CAMERA_FRAME: &str = "camera_front";
    /// Every topic of ours.
    pub const OURS: [&str; 13] =
        [TF, POSE, POINTS, MAP, SHELLS, ARROWS, RANGES, INPUT, REFERENCE, STATUS, CONFIG, VEHICLE, CAMERA];
}
