//! What a link says about itself, beyond the vehicle's state: how the connection stands, how old
//! its newest data is, the battery, which failsafe holds and where the pose comes from. The
//! console's status bar shows it; the simulator's is always the same.

/// How the connection stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum LinkState {
    /// The internal simulator: always there.
    Simulated,
    /// No navdata yet.
    Connecting,
    /// The drone is in bootstrap mode; demo navdata asked for.
    Bootstrap,
    /// Demo navdata streaming, on the ground.
    Ready,
    /// Demo navdata streaming, flying.
    Flying,
    /// The drone reports its com watchdog (the client answers with COMWDG).
    Watchdog,
    /// Navdata silent beyond the hover deadline.
    Lost,
}

impl LinkState {
    /// Every state.
    pub const ALL: [Self; 7] =
        [Self::Simulated, Self::Connecting, Self::Bootstrap, Self::Ready, Self::Flying, Self::Watchdog, Self::Lost];

    /// Its name: what logs keep and the status bar shows.
    pub fn name(self) -> &'static str {
        match self {
            Self::Simulated => "simulated",
            Self::Connecting => "connecting",
            Self::Bootstrap => "bootstrap",
            Self::Ready => "ready",
            Self::Flying => "flying",
            Self::Watchdog => "watchdog",
            Self::Lost => "lost",
        }
    }
}

/// What the link's failsafes demand now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Failsafe {
    /// Nothing: the pilot's command flies.
    None,
    /// Data too old (or the pilot's commands stopped): hover at once.
    Hover,
    /// Gone for long: land.
    Land,
}

impl Failsafe {
    /// Every failsafe.
    pub const ALL: [Self; 3] = [Self::None, Self::Hover, Self::Land];

    /// Its name: what logs keep and the status bar shows.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Hover => "hover",
            Self::Land => "land",
        }
    }
}

/// Deadlines of a link's failsafes: for the vehicle's data (navdata, MAVLink telemetry) and for
/// the pilot's commands alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deadlines {
    /// Hover when the data is older than this (spec: 300 ms).
    pub hover_after_s: f64,
    /// Land when older than this (spec: 2 s; configurable).
    pub land_after_s: f64,
}

impl Deadlines {
    /// The failsafe for data (navdata, or the pilot's commands) `age_s` old.
    pub fn failsafe(&self, age_s: f64) -> Failsafe {
        if age_s > self.land_after_s {
            Failsafe::Land
        } else if age_s > self.hover_after_s {
            Failsafe::Hover
        } else {
            Failsafe::None
        }
    }
}

impl Default for Deadlines {
    fn default() -> Self {
        Self { hover_after_s: 0.3, land_after_s: 2.0 }
    }
}

/// Where the pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum PoseSource {
    /// The simulator's truth.
    Simulated,
    /// Integrated from the drone's own velocities, heading and altimeter.
    DeadReckoning,
    /// An external pose stream (motion capture).
    External,
    /// The autopilot's own estimator (a MAVLink vehicle's `LOCAL_POSITION_NED` and `ATTITUDE`).
    Autopilot,
}

impl PoseSource {
    /// Every source.
    pub const ALL: [Self; 4] = [Self::Simulated, Self::DeadReckoning, Self::External, Self::Autopilot];

    /// Its name: what logs keep and the status bar shows.
    pub fn name(self) -> &'static str {
        match self {
            Self::Simulated => "simulated",
            Self::DeadReckoning => "dead-reckoning",
            Self::External => "external",
            Self::Autopilot => "autopilot",
        }
    }
}

macro_rules! display_by_name {
    ($($t:ty),*) => {$(
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    )*};
}
display_by_name!(LinkState, Failsafe, PoseSource, NotReady);

/// Why the vehicle may not take off yet (or arm): the console refuses a take-off and shows this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum NotReady {
    /// No fresh telemetry from the vehicle.
    NoTelemetry,
    /// The link's configuration is not acknowledged yet.
    Configuring,
    /// The vehicle does not report itself on the ground.
    NotOnGround,
    /// The vehicle reports its emergency state.
    VehicleEmergency,
    /// The sensors are not trimmed yet (the AR.Drone's flat trim).
    NotTrimmed,
    /// The simulated vehicle crashed: reset it first.
    Crashed,
    /// The vehicle reports no local position estimate yet (a MAVLink vehicle's
    /// `LOCAL_POSITION_NED`): without one the assist cannot place anything.
    NoPosition,
}

impl NotReady {
    /// Its name, as logs keep it.
    pub fn name(self) -> &'static str {
        match self {
            Self::NoTelemetry => "no-telemetry",
            Self::Configuring => "configuring",
            Self::NotOnGround => "not-on-ground",
            Self::VehicleEmergency => "vehicle-emergency",
            Self::NotTrimmed => "not-trimmed",
            Self::Crashed => "crashed",
            Self::NoPosition => "no-position",
        }
    }

    /// The reason in a sentence, for the pilot.
    pub fn reason(self) -> &'static str {
        match self {
            Self::NoTelemetry => "no fresh telemetry from the vehicle yet",
            Self::Configuring => "the vehicle has not acknowledged its configuration yet",
            Self::NotOnGround => "the vehicle does not report itself on the ground",
            Self::VehicleEmergency => "the vehicle reports an emergency state",
            Self::NotTrimmed => "the flat trim has not been sent yet",
            Self::Crashed => "the vehicle crashed: reset it first",
            Self::NoPosition => "the vehicle reports no local position estimate yet",
        }
    }
}

/// What only a simulated vehicle knows: its true distance to the world's surfaces and its
/// collisions. A real vehicle's link has none; the console then knows only the sensed points.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct Truth {
    /// Gap from the vehicle's sphere to the nearest surface now (negative: overlapping).
    pub clearance_m: Option<f64>,
    /// The smallest gap so far.
    pub min_clearance_m: Option<f64>,
    /// Gap to the nearest obstacle now, the ground left out.
    #[serde(default)]
    pub obstacle_clearance_m: Option<f64>,
    /// The smallest gap to an obstacle so far (a take-off or landing touches the ground, which
    /// is no near miss).
    #[serde(default)]
    pub min_obstacle_clearance_m: Option<f64>,
    /// When the vehicle first touched a surface too hard.
    pub first_collision_s: Option<f64>,
    /// It has crashed and waits for a reset.
    pub crashed: bool,
}

/// A link's report on itself. Logs keep it as JSON (an unknown data age, before the first
/// packet, as `null`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct LinkStatus {
    /// The connection.
    pub state: LinkState,
    /// Age of the newest vehicle data, seconds (`None` for the simulator; infinite before the
    /// first packet).
    pub data_age_s: Option<f64>,
    /// Battery charge, percent, if the vehicle reports one.
    pub battery_percent: Option<f64>,
    /// The vehicle warns of a low battery.
    pub battery_low: bool,
    /// The failsafe in force.
    pub failsafe: Failsafe,
    /// How old the data (navdata, or the pilot's commands) was when that failsafe began.
    pub failsafe_age_s: Option<f64>,
    /// Where the pose comes from.
    pub pose: PoseSource,
    /// The vehicle reports its emergency state (motors cut).
    pub vehicle_emergency: bool,
    /// Why a take-off would be refused now; `None` when the link is ready for one.
    #[serde(default)]
    pub not_ready: Option<NotReady>,
    /// Datagrams refused because they did not come from the vehicle (another address, another
    /// system, no valid signature), so far.
    #[serde(default)]
    pub refused_packets: u64,
    /// Whether the link authenticates its vehicle's packets (MAVLink 2 signing); `None` where
    /// the protocol has no such thing.
    #[serde(default)]
    pub signed: Option<bool>,
}

impl LinkStatus {
    /// The simulator's: always connected, fresh and full.
    pub fn simulated() -> Self {
        Self {
            state: LinkState::Simulated,
            data_age_s: None,
            battery_percent: None,
            battery_low: false,
            failsafe: Failsafe::None,
            failsafe_age_s: None,
            pose: PoseSource::Simulated,
            vehicle_emergency: false,
            not_ready: None,
            refused_packets: 0,
            signed: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn word<T: serde::Serialize>(t: &T) -> String {
        toml::Value::try_from(t).unwrap().as_str().unwrap().to_owned()
    }

    #[test]
    fn the_logged_word_is_the_displayed_word() {
        for s in LinkState::ALL {
            assert_eq!(word(&s), s.to_string());
        }
        for f in Failsafe::ALL {
            assert_eq!(word(&f), f.to_string());
        }
        for p in PoseSource::ALL {
            assert_eq!(word(&p), p.to_string());
        }
        assert_eq!(word(&NotReady::NotTrimmed), NotReady::NotTrimmed.to_string());
    }
}
