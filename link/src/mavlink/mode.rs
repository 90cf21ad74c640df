//! What a HEARTBEAT says about the vehicle: armed or not (`MAV_MODE_FLAG_SAFETY_ARMED` in
//! `base_mode`) and its flight mode, decoded from `custom_mode` the way each autopilot packs it:
//! PX4 puts its main mode in bits 16-23 and the AUTO sub-mode in bits 24-31; ArduCopter numbers
//! its modes. The names are the ones QGroundControl and Mission Planner show. The same tables
//! give the `custom_mode` to ask for (`MAV_CMD_DO_SET_MODE`).

use crate::mavlink::setpoint::Autopilot;

/// `MAV_MODE_FLAG_SAFETY_ARMED`.
pub const ARMED_FLAG: u8 = 128;
/// `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`.
pub const CUSTOM_MODE_FLAG: u8 = 1;

/// The flight modes the console uses or shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// PX4 MANUAL, ArduCopter STABILIZE.
    Manual,
    /// PX4 ALTCTL, ArduCopter ALT_HOLD.
    Altitude,
    /// PX4 POSCTL, ArduCopter LOITER.
    Position,
    /// PX4 OFFBOARD, ArduCopter GUIDED: external velocity setpoints.
    External,
    /// PX4 AUTO.TAKEOFF (ArduCopter takes off in GUIDED).
    Takeoff,
    /// PX4 AUTO.LOITER, ArduCopter BRAKE.
    Hold,
    /// PX4 AUTO.LAND, ArduCopter LAND.
    Land,
    /// PX4 AUTO.RTL, ArduCopter RTL.
    ReturnToLaunch,
    /// PX4 AUTO.MISSION, ArduCopter AUTO.
    Mission,
    /// Anything else, with the autopilot's number.
    Other(u32),
}

/// `(main, sub)` of PX4's modes.
const PX4: [(FlightMode, u8, u8); 9] = [
    (FlightMode::Manual, 1, 0),
    (FlightMode::Altitude, 2, 0),
    (FlightMode::Position, 3, 0),
    (FlightMode::External, 6, 0),
    (FlightMode::Takeoff, 4, 2),
    (FlightMode::Hold, 4, 3),
    (FlightMode::Mission, 4, 4),
    (FlightMode::ReturnToLaunch, 4, 5),
    (FlightMode::Land, 4, 6),
];

/// ArduCopter's mode numbers.
const COPTER: [(FlightMode, u32); 8] = [
    (FlightMode::Manual, 0),
    (FlightMode::Altitude, 2),
    (FlightMode::Mission, 3),
    (FlightMode::External, 4),
    (FlightMode::Position, 5),
    (FlightMode::ReturnToLaunch, 6),
    (FlightMode::Land, 9),
    (FlightMode::Hold, 17),
];

impl FlightMode {
    /// Decodes `custom_mode`.
    pub fn decode(autopilot: Autopilot, custom_mode: u32) -> Self {
        match autopilot {
            Autopilot::Px4 => {
                let main = ((custom_mode >> 16) & 0xff) as u8;
                let sub = ((custom_mode >> 24) & 0xff) as u8;
                PX4.iter()
                    .find(|(_, m, s)| *m == main && (*s == sub || (*s == 0 && main != 4)))
                    .map_or(Self::Other(custom_mode), |(mode, _, _)| *mode)
            }
            Autopilot::ArduPilot => {
                COPTER.iter().find(|(_, n)| *n == custom_mode).map_or(Self::Other(custom_mode), |(mode, _)| *mode)
            }
        }
    }

    /// The `custom_mode` that asks for this mode, where the autopilot has it.
    pub fn encode(self, autopilot: Autopilot) -> Option<u32> {
        match autopilot {
            Autopilot::Px4 => PX4
                .iter()
                .find(|(mode, _, _)| *mode == self)
                .map(|(_, main, sub)| (u32::from(*main) << 16) | (u32::from(*sub) << 24)),
            Autopilot::ArduPilot => COPTER.iter().find(|(mode, _)| *mode == self).map(|(_, n)| *n),
        }
    }

    /// The name the autopilot's own ground station shows.
    pub fn name(self, autopilot: Autopilot) -> String {
        let known = match (autopilot, self) {
            (Autopilot::Px4, Self::Manual) => "MANUAL",
            (Autopilot::Px4, Self::Altitude) => "ALTCTL",
            (Autopilot::Px4, Self::Position) => "POSCTL",
            (Autopilot::Px4, Self::External) => "OFFBOARD",
            (Autopilot::Px4, Self::Takeoff) => "AUTO.TAKEOFF",
            (Autopilot::Px4, Self::Hold) => "AUTO.LOITER",
            (Autopilot::Px4, Self::Land) => "AUTO.LAND",
            (Autopilot::Px4, Self::ReturnToLaunch) => "AUTO.RTL",
            (Autopilot::Px4, Self::Mission) => "AUTO.MISSION",
            (Autopilot::ArduPilot, Self::Manual) => "STABILIZE",
            (Autopilot::ArduPilot, Self::Altitude) => "ALT_HOLD",
            (Autopilot::ArduPilot, Self::Position) => "LOITER",
            (Autopilot::ArduPilot, Self::External) => "GUIDED",
            (Autopilot::ArduPilot, Self::Takeoff) => "GUIDED (takeoff)",
            (Autopilot::ArduPilot, Self::Hold) => "BRAKE",
            (Autopilot::ArduPilot, Self::Land) => "LAND",
            (Autopilot::ArduPilot, Self::ReturnToLaunch) => "RTL",
            (Autopilot::ArduPilot, Self::Mission) => "AUTO",
            (_, Self::Other(n)) => return format!("mode {n}"),
        };
        known.to_owned()
    }
}

/// Whether a HEARTBEAT's `base_mode` says armed.
pub fn armed(base_mode: u8) -> bool {
    base_mode & ARMED_FLAG != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_round_trips_through_custom_mode() {
        for autopilot in [Autopilot::Px4, Autopilot::ArduPilot] {
            for (mode, ..) in PX4 {
                if let Some(custom) = mode.encode(autopilot) {
                    assert_eq!(FlightMode::decode(autopilot, custom), mode, "{autopilot} {mode:?}");
                }
            }
        }
        // PX4 OFFBOARD is main mode 6: 6 << 16.
        assert_eq!(FlightMode::External.encode(Autopilot::Px4), Some(393216));
        assert_eq!(FlightMode::decode(Autopilot::Px4, 393216).name(Autopilot::Px4), "OFFBOARD");
        // AUTO.LAND: main 4, sub 6.
        assert_eq!(FlightMode::decode(Autopilot::Px4, (4 << 16) | (6 << 24)), FlightMode::Land);
        assert_eq!(FlightMode::decode(Autopilot::ArduPilot, 4).name(Autopilot::ArduPilot), "GUIDED");
        assert_eq!(FlightMode::decode(Autopilot::ArduPilot, 13), FlightMode::Other(13));
        assert_eq!(FlightMode::Other(13).name(Autopilot::ArduPilot), "mode 13");
        assert_eq!(FlightMode::Takeoff.encode(Autopilot::ArduPilot), None, "ArduCopter takes off in GUIDED");
    }

    #[test]
    fn the_armed_flag_is_bit_seven() {
        assert!(armed(128 | 1 | 16));
        assert!(!armed(1 | 16 | 64));
    }
}
