//! What one control cycle and one scan put in the log, as plain data, and the JSON payloads of
//! the JSON topics (`/cmd/input`, `/cmd/reference`, `/link/status`, `/assist/config`). The
//! same records come from the console's control loop and the headless runner, and come back out
//! of the reader for replay and what-if.

use assist::AssistConfig;
use link::{LinkStatus, Scan, VehicleState};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
    /// The scan, with its capture time and pose.
    pub scan: Scan,
}

/// `/cmd/input`: the stick and what it became.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct InputJson {
    /// The shaped stick, body frame: forward, left, up (m/s) and yaw rate (rad/s); `None` when a
    /// script flew.
    pub stick: Option<[f64; 4]>,
    /// Where the command came from: `stick`, `script`, or `held` (the input gate closed).
    pub source: String,
    /// `velocity` or `angle`.
    pub mode: String,
    /// `V_in`, world frame, m/s.
    pub v_in: [f64; 3],
    /// What went into the assist: `V_in`, or `A_in` in angle mode.
    pub assist_in: [f64; 3],
}

impl InputJson {
    /// Whether the thesis's angle mode was flown.
    pub fn angle(&self) -> bool {
        self.mode == "angle"
    }

    /// What went into the assist, as the assist takes it again.
    pub fn assist_command(&self) -> assist::Command {
        let v = vector(&self.assist_in);
        if self.angle() {
            assist::Command::Angle(v)
        } else {
            assist::Command::Velocity(v)
        }
    }
}

/// `/cmd/reference`: the assist's answer and what was sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ReferenceJson {
    /// The assist's output in its input's units (`V_ref` or `A_ref`).
    pub assist_out: [f64; 3],
    /// The velocity sent, or its equivalent in angle mode, m/s.
    pub v_ref: [f64; 3],
    /// The vehicle's velocity `v_r`, world frame.
    pub v_r: [f64; 3],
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
    /// The flight phase.
    pub phase: String,
}

/// `/link/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StatusJson {
    /// The link's name.
    pub link: String,
    /// Its state.
    pub state: String,
    /// Age of its newest data, seconds.
    pub data_age_s: Option<f64>,
    /// Battery, percent.
    pub battery_percent: Option<f64>,
    /// Battery low.
    pub battery_low: bool,
    /// `none`, `hover` or `land`.
    pub failsafe: String,
    /// The data age when the failsafe began.
    pub failsafe_age_s: Option<f64>,
    /// The vehicle reports its emergency state.
    pub vehicle_emergency: bool,
    /// Where the pose came from: `simulated`, `dead reckoning` or `external`.
    #[serde(default)]
    pub pose: String,
}

/// `/assist/config`: the assist's settings, at the start and at each change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfigJson {
    /// The settings.
    pub config: AssistConfig,
}

/// What a cycle's record is built from, whichever loop ran it.
pub struct CycleParts<'a> {
    /// The state the cycle read.
    pub state: VehicleState,
    /// The pilot's side.
    pub input: InputJson,
    /// The assist's output.
    pub output: &'a assist::AssistOutput,
    /// The velocity sent (or its equivalent in angle mode).
    pub v_ref: Vector3<f64>,
    /// The assist's output was used.
    pub assist_enabled: bool,
    /// Gap to the nearest sensed point.
    pub nearest_m: Option<f64>,
    /// The flight phase's label.
    pub phase: &'a str,
    /// The link's report.
    pub link: LinkStatus,
}

impl CycleRecord {
    /// The record of one cycle.
    pub fn new(p: CycleParts<'_>) -> Self {
        let intervention = crate::console::control::intervention(p.assist_enabled, &vector(&p.input.v_in), &p.v_ref);
        CycleRecord {
            state: p.state,
            reference: ReferenceJson {
                assist_out: array(&p.output.reference),
                v_ref: array(&p.v_ref),
                v_r: array(&p.state.velocity_mps),
                avoidance: array(&(p.output.static_avoidance + p.output.moving_avoidance())),
                velocity_override: p.output.velocity_override.as_ref().map(array),
                assist_enabled: p.assist_enabled,
                intervention,
                nearest_m: p.nearest_m,
                phase: p.phase.into(),
            },
            input: p.input,
            link: p.link,
            shells: p.output.shells.clone(),
        }
    }

    /// A console cycle as the log keeps it: `stick` is the shaped stick (none when a script
    /// flew), `assist_in` what went into the assist.
    pub fn from_telemetry(
        t: &crate::console::control::Telemetry,
        stick: Option<[f64; 4]>,
        assist_in: Vector3<f64>,
    ) -> Self {
        let source = if t.scripted {
            "script"
        } else if matches!(t.gate, crate::console::input::gate::GateState::Open) {
            "stick"
        } else {
            "held"
        };
        Self::new(CycleParts {
            state: t.state,
            input: InputJson {
                stick,
                source: source.into(),
                mode: if t.angle_mode { "angle" } else { "velocity" }.into(),
                v_in: array(&t.command_mps),
                assist_in: array(&assist_in),
            },
            output: &t.output,
            v_ref: t.reference_mps,
            assist_enabled: t.assist_enabled,
            nearest_m: t.nearest.map(|n| n.distance_m),
            phase: t.phase.label(),
            link: t.link_status,
        })
    }
}

/// A vector as a JSON array.
pub fn array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A JSON array as a vector.
pub fn vector(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}
