//! What one control cycle and one scan put in the log, as plain data, and the JSON payloads of
//! the JSON topics (`/cmd/input`, `/cmd/reference`, `/link/status`, `/assist/config`). Every
//! field compared by value is a serde enum (the command's source and mode, the flight phase,
//! the link's state, failsafe and pose source), so a log is read back into the same types it
//! was written from; each payload derives its JSON schema, which the log carries so Foxglove
//! shows the fields.
//!
//! [`CycleRecord::new`] is the one builder of a cycle's record, from the flight cycle's
//! outcome; the headless runner and the console both record through it.

use std::sync::Arc;

use assist::{AssistConfig, VerticalRanges};
use link::{LinkStatus, Scan, Truth, VehicleState};
use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::angle::AngleMode;
use super::cycle::{CycleOutcome, PilotDemand};
use super::phase::Phase;

/// The version of the log's JSON payloads. Version 1 (before December 2026) kept the source,
/// mode, phase and link fields as display strings; logs of another version are refused.
pub const FORMAT_VERSION: u32 = 2;

/// One control cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleRecord {
    /// The vehicle's state the cycle read (its `time_s` is the log time).
    pub state: VehicleState,
    /// The pilot's side.
    pub input: InputJson,
    /// The assist's side.
    pub reference: ReferenceJson,
    /// The link's report.
    pub link: LinkStatus,
    /// The SEPF shells in use.
    pub shells: Vec<assist::Shell>,
}

/// One scan, logged in the cycle that received it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    /// The cycle's time (the log time).
    pub received_s: f64,
    /// The scan, with its capture time and pose (shared with the cycle: a dense scan is never
    /// copied to be logged).
    pub scan: Arc<Scan>,
}

/// Where a cycle's command came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum CommandSource {
    /// The pilot's stick.
    #[default]
    Stick,
    /// A stick script (the headless runner's operator, or `fly --script`).
    Script,
    /// Nothing: the input gate is closed (stale or disconnected input), the vehicle hovers.
    Held,
    /// A live-view client's Twist (`fly --foxglove-teleop`), through its own input gate.
    Teleop,
}

/// What the stick commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum CommandMode {
    /// `V_in`, m/s, tracked by a velocity loop.
    #[default]
    Velocity,
    /// `A_in`, the thesis's angle mode.
    Angle,
}

impl CommandSource {
    /// Its name, as logs keep it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stick => "stick",
            Self::Script => "script",
            Self::Held => "held",
            Self::Teleop => "teleop",
        }
    }
}

impl CommandMode {
    /// Its name, as logs and the command line (`--command`) have it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Velocity => "velocity",
            Self::Angle => "angle",
        }
    }
}

impl std::fmt::Display for CommandSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Display for CommandMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `/cmd/input`: the stick and what it became.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputJson {
    /// The shaped stick, body frame: forward, left, up (m/s) and yaw rate (rad/s); `None` when a
    /// script flew.
    pub stick: Option<[f64; 4]>,
    /// Where the command came from.
    pub source: CommandSource,
    /// What it commands.
    pub mode: CommandMode,
    /// `V_in`, world frame, m/s.
    pub v_in: [f64; 3],
    /// The yaw rate asked for, rad/s.
    pub yaw_rate_rps: f64,
    /// What went into the assist: `V_in`, or `A_in` in angle mode.
    pub assist_in: [f64; 3],
}

/// `/cmd/reference`: the assist's answer and what was sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ReferenceJson {
    /// The assist's output in its input's units (`V_ref` or `A_ref`).
    pub assist_out: [f64; 3],
    /// The velocity sent, or its equivalent in angle mode, m/s.
    pub v_ref: [f64; 3],
    /// The vehicle's velocity `v_r`, world frame.
    pub v_r: [f64; 3],
    /// The downward rangefinder's distance from the vehicle's centre to the surface below, as
    /// the assist read it (absent: none, and in logs written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_m: Option<f64>,
    /// The upward rangefinder's distance from the vehicle's centre to the surface above, as the
    /// assist read it (absent: none, and in logs written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ceiling_m: Option<f64>,
    /// `V_Sca + sum V_Dca`, in the input's units.
    pub avoidance: [f64; 3],
    /// Angle mode: the velocity the braking guard handed over instead of the tilt.
    pub velocity_override: Option<[f64; 3]>,
    /// The assist's output was used.
    pub assist_enabled: bool,
    /// How much the assist overrode the stick, 0 to 1.
    pub intervention: f64,
    /// Gap from the vehicle's surface to the nearest sensed point.
    pub nearest_m: Option<f64>,
    /// Time to contact with it at the present closing speed, if closing.
    pub time_to_contact_s: Option<f64>,
    /// The flight phase.
    pub phase: Phase,
    /// The simulator's truth (true clearance, collisions); `None` for a real vehicle.
    pub truth: Option<Truth>,
}

impl ReferenceJson {
    /// The rangefinders' readings the assist read.
    pub fn ranges(&self) -> VerticalRanges {
        VerticalRanges { ground_m: self.ground_m, ceiling_m: self.ceiling_m }
    }
}

/// `/link/status`: the link's name and its report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StatusJson {
    /// The link's name.
    pub link: String,
    /// Its report.
    #[serde(flatten)]
    pub status: LinkStatus,
}

/// `/link/vehicle`: a flight controller's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleJson {
    /// The report.
    #[serde(flatten)]
    pub report: link::mavlink::report::VehicleReport,
}

/// `/assist/config`: the settings the cycle flies with, at the start and at each change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConfigJson {
    /// The assist's settings.
    pub config: AssistConfig,
    /// The angle mode's scales, when it is flown.
    pub angle: Option<AngleMode>,
}

impl CycleRecord {
    /// The record of one cycle: the state it read, what the pilot asked, what the cycle
    /// decided, the link's report and, for the simulator, the truth.
    pub fn new(
        state: &VehicleState,
        pilot: &PilotDemand,
        outcome: &CycleOutcome,
        link: LinkStatus,
        truth: Option<Truth>,
    ) -> Self {
        let out = &outcome.output;
        CycleRecord {
            state: *state,
            input: InputJson {
                stick: pilot.stick,
                source: pilot.source,
                mode: outcome.mode,
                v_in: array(&outcome.command_mps),
                yaw_rate_rps: pilot.yaw_rate_rps,
                assist_in: array(&outcome.assist_in.vector()),
            },
            reference: ReferenceJson {
                assist_out: array(&out.reference),
                v_ref: array(&outcome.reference_mps),
                v_r: array(&state.velocity_mps),
                ground_m: outcome.ranges.ground_m,
                ceiling_m: outcome.ranges.ceiling_m,
                avoidance: array(&(out.static_avoidance + out.moving_avoidance())),
                velocity_override: out.velocity_override.as_ref().map(array),
                assist_enabled: pilot.assist_enabled,
                intervention: outcome.intervention,
                nearest_m: outcome.nearest.map(|n| n.distance_m),
                time_to_contact_s: outcome.nearest.and_then(|n| n.time_to_contact_s),
                phase: pilot.phase,
                truth,
            },
            link,
            shells: out.shells.to_vec(),
        }
    }
}

/// Where a flight's cycles and scans go: the recorder, or nowhere.
pub trait CycleSink {
    /// Takes one scan, in the cycle that received it.
    fn scan(&self, record: ScanRecord);
    /// Takes one cycle.
    fn cycle(&self, record: CycleRecord);
}

/// A vector as a JSON array.
pub fn array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A JSON array as a vector.
pub fn vector(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payloads_keep_names_not_display_text() {
        let input = InputJson { source: CommandSource::Held, mode: CommandMode::Angle, ..Default::default() };
        let json = serde_json::to_value(&input).unwrap();
        assert_eq!((json["source"].as_str(), json["mode"].as_str()), (Some("held"), Some("angle")));
        let reference = ReferenceJson { phase: Phase::Emergency, ..Default::default() };
        assert_eq!(serde_json::to_value(&reference).unwrap()["phase"], "emergency");
        let status = StatusJson { link: "x".into(), status: LinkStatus::simulated() };
        let json = serde_json::to_value(&status).unwrap();
        assert_eq!((json["state"].as_str(), json["pose"].as_str()), (Some("simulated"), Some("simulated")));
        assert_eq!(serde_json::from_value::<StatusJson>(json).unwrap(), status);
        let old = r#"{"stick":null,"source":"script","mode":"velocity","v_in":[0,0,0],"assist_in":[0,0,0]}"#;
        assert!(serde_json::from_str::<InputJson>(old).is_err(), "a version-1 payload is not misread");
    }
}
