//! What a link says about itself, beyond the vehicle's state: how the connection stands, how old
//! its newest data is, the battery, which failsafe holds and where the pose comes from. The
//! console's status bar shows it; the simulator's is always the same.

/// How the connection stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

    /// The state whose [`LinkState::label`] this is.
    pub fn from_label(label: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.label() == label)
    }

    /// For the status bar.
    pub fn label(self) -> &'static str {
        match self {
            Self::Simulated => "simulated",
            Self::Connecting => "connecting",
            Self::Bootstrap => "bootstrap",
            Self::Ready => "ready",
            Self::Flying => "flying",
            Self::Watchdog => "watchdog",
            Self::Lost => "LOST",
        }
    }
}

/// What the link's failsafes demand now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

    /// A name for logs and displays.
    pub fn label(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Hover => "hover",
            Self::Land => "land",
        }
    }

    /// The failsafe whose [`Failsafe::label`] this is.
    pub fn from_label(label: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.label() == label)
    }
}

/// Where the pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseSource {
    /// The simulator's truth.
    Simulated,
    /// Integrated from the drone's own velocities, heading and altimeter.
    DeadReckoning,
    /// An external pose stream (motion capture).
    External,
}

impl PoseSource {
    /// Every source.
    pub const ALL: [Self; 3] = [Self::Simulated, Self::DeadReckoning, Self::External];

    /// A name for logs and displays.
    pub fn label(self) -> &'static str {
        match self {
            Self::Simulated => "simulated",
            Self::DeadReckoning => "dead reckoning",
            Self::External => "external",
        }
    }

    /// The source whose [`PoseSource::label`] this is.
    pub fn from_label(label: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.label() == label)
    }
}

/// A link's report on itself.
#[derive(Debug, Clone, Copy, PartialEq)]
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_label_reads_back() {
        for s in LinkState::ALL {
            assert_eq!(LinkState::from_label(s.label()), Some(s));
        }
        for f in Failsafe::ALL {
            assert_eq!(Failsafe::from_label(f.label()), Some(f));
        }
        for p in PoseSource::ALL {
            assert_eq!(PoseSource::from_label(p.label()), Some(p));
        }
        assert_eq!(Failsafe::from_label("panic"), None);
    }
}
