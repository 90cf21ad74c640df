//! What a MAVLink vehicle reports beyond [`crate::LinkStatus`]: its autopilot, mode, armed and
//! landed state, GPS fix, the link's loss, the vehicle's messages and the link's own notices
//! (refused commands, timeouts), what the vehicle will do by itself if the setpoints stop, and
//! its obstacle sectors for the console's radar. The console's status bar and radar show it; the
//! log keeps it on `/link/vehicle`.

use serde::{Deserialize, Serialize};

use super::obstacle::Sector;
use super::setpoint::Autopilot;

/// `MAV_LANDED_STATE`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum LandedState {
    /// Not reported (no `EXTENDED_SYS_STATE`).
    #[default]
    Unknown,
    /// On the ground.
    OnGround,
    /// Flying.
    InAir,
    /// Taking off.
    TakingOff,
    /// Landing.
    Landing,
}

impl LandedState {
    /// From the wire value.
    pub fn from_wire(value: u8) -> Self {
        match value {
            1 => Self::OnGround,
            2 => Self::InAir,
            3 => Self::TakingOff,
            4 => Self::Landing,
            _ => Self::Unknown,
        }
    }

    /// Its name, as logs keep it and the status bar shows it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Unknown => "unknown",
            Self::OnGround => "on-ground",
            Self::InAir => "in-air",
            Self::TakingOff => "taking-off",
            Self::Landing => "landing",
        }
    }
}

impl std::fmt::Display for LandedState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How bad a notice is: `MAV_SEVERITY`'s levels, folded to the three a pilot tells apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Severity {
    /// Emergency, alert, critical, error.
    Error,
    /// Warning.
    Warning,
    /// Notice, info, debug.
    Info,
}

impl Severity {
    /// From `MAV_SEVERITY`.
    pub fn from_wire(value: u8) -> Self {
        match value {
            0..=3 => Self::Error,
            4 => Self::Warning,
            _ => Self::Info,
        }
    }
}

impl std::fmt::Display for Severity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Error => "error",
            Self::Warning => "warning",
            Self::Info => "info",
        })
    }
}

/// Where a notice came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum NoticeSource {
    /// The vehicle's own `STATUSTEXT`.
    Vehicle,
    /// The link: a command refused or unanswered, a failsafe.
    Link,
}

/// One line for the pilot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct Notice {
    /// When, link clock.
    pub time_s: f64,
    /// How bad.
    pub severity: Severity,
    /// Who said it.
    pub source: NoticeSource,
    /// What.
    pub text: String,
}

/// The GPS fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct Gps {
    /// `GPS_FIX_TYPE`: 0 no GPS, 1 no fix, 2 2-D, 3 3-D, 4 DGPS, 5 RTK float, 6 RTK fixed.
    pub fix_type: u8,
    /// Satellites used.
    pub satellites: u8,
}

impl Gps {
    /// The fix in words, as QGroundControl shows it.
    pub fn fix(&self) -> &'static str {
        match self.fix_type {
            0 => "no GPS",
            1 => "no fix",
            2 => "2D fix",
            3 => "3D fix",
            4 => "DGPS",
            5 => "RTK float",
            6 => "RTK fixed",
            7 => "static",
            8 => "PPP",
            _ => "unknown fix",
        }
    }
}

/// How the link treats obstacle sectors the vehicle reports as unknown (`UINT16_MAX`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum UnknownSectors {
    /// Fly into them (PX4's `CP_GO_NO_DATA = 1`).
    #[default]
    Free,
    /// Treat them as blocked (`CP_GO_NO_DATA = 0`): the assist sees an obstacle there.
    Blocked,
}

impl UnknownSectors {
    /// Its name, as the command line and logs write it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Blocked => "blocked",
        }
    }
}

impl std::fmt::Display for UnknownSectors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Counts the link keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct Counts {
    /// Packets taken from the vehicle.
    pub received: u64,
    /// Packets its sequence numbers say were lost.
    pub lost: u64,
    /// Packets from another system or address, refused.
    pub refused: u64,
    /// Datagrams that held no valid packet.
    pub garbage: u64,
    /// Packets sent.
    pub sent: u64,
    /// Setpoints sent.
    pub setpoints: u64,
    /// Commands sent (resends included).
    pub commands: u64,
}

/// A MAVLink vehicle's report.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct VehicleReport {
    /// The autopilot, once a heartbeat said.
    pub autopilot: Option<Autopilot>,
    /// Its system and component ids.
    pub system: Option<(u8, u8)>,
    /// The flight mode as its own ground station names it (`OFFBOARD`, `GUIDED`).
    pub mode: String,
    /// Armed.
    pub armed: bool,
    /// On the ground or flying, as the vehicle says.
    pub landed: LandedState,
    /// The GPS fix, where one is reported.
    pub gps: Option<Gps>,
    /// Packets lost, percent of those expected.
    pub loss_percent: f64,
    /// The counts.
    pub counts: Counts,
    /// The newest notices, oldest first.
    pub notices: Vec<Notice>,
    /// What the vehicle does by itself if the setpoints stop now, for the banner.
    pub if_setpoints_stop: Option<String>,
    /// The newest obstacle sectors (body frame), for the radar.
    pub sectors: Vec<Sector>,
    /// How unknown sectors are treated.
    pub unknown_sectors: UnknownSectors,
}
