//! The abstraction every vehicle sits behind: the simulator, the AR.Drone client and log
//! replay. A control loop reads the state and the newest scan, then sends one command per
//! control period; it never needs to know which vehicle it flies.

use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::status::{LinkStatus, NotReady, Truth};
use crate::LinkError;
use assist::VerticalRanges;

/// One vehicle, driven one control period at a time.
pub trait Link {
    /// A short name for status displays.
    fn name(&self) -> &str;

    /// The vehicle's latest state.
    fn state(&self) -> VehicleState;

    /// The newest scan delivered since the last call, if any.
    fn take_scan(&mut self) -> Option<Scan>;

    /// Sends the command for the next `period_s`. A simulated vehicle advances its clock by
    /// that much; a real one transmits and returns.
    fn command(&mut self, command: &VehicleCommand, period_s: f64) -> Result<(), LinkError>;

    /// How the connection stands. Never waits on the network.
    fn status(&self) -> LinkStatus;

    /// What the vehicle's vertical rangefinders read: the distance from its centre straight
    /// down to the surface below and straight up to the surface above, each `None` without that
    /// rangefinder, with nothing in its range, or with no fresh reading. The assist keeps the
    /// stop distance from both (`assist::AssistInput::ranges`).
    fn ranges(&self) -> VerticalRanges {
        VerticalRanges::default()
    }

    /// The simulator's truth about clearance and collisions; `None` where the link cannot know.
    fn truth(&self) -> Option<Truth> {
        None
    }

    /// What a flight controller reports beyond [`LinkStatus`] (mode, armed, GPS, its messages,
    /// obstacle sectors); `None` for links without one (the simulator, the AR.Drone).
    fn vehicle_report(&self) -> Option<crate::mavlink::report::VehicleReport> {
        None
    }

    /// Puts a crashed simulated vehicle back at its start; whether the link could.
    fn reset(&mut self) -> bool {
        false
    }
}

impl Link for crate::Simulator {
    fn name(&self) -> &str {
        "simulator"
    }

    fn state(&self) -> VehicleState {
        crate::Simulator::state(self)
    }

    fn take_scan(&mut self) -> Option<Scan> {
        crate::Simulator::take_scan(self)
    }

    fn command(&mut self, command: &VehicleCommand, period_s: f64) -> Result<(), LinkError> {
        self.step(command, period_s);
        Ok(())
    }

    fn status(&self) -> LinkStatus {
        LinkStatus { not_ready: self.crashed().then_some(NotReady::Crashed), ..LinkStatus::simulated() }
    }

    fn ranges(&self) -> VerticalRanges {
        crate::Simulator::ranges(self)
    }

    fn truth(&self) -> Option<Truth> {
        let c = self.contacts();
        Some(Truth {
            clearance_m: c.clearance_m,
            min_clearance_m: c.min_clearance.map(|m| m.distance_m),
            obstacle_clearance_m: c.obstacle_clearance_m,
            min_obstacle_clearance_m: c.min_obstacle_clearance_m,
            first_collision_s: c.first_collision_s,
            crashed: self.crashed(),
        })
    }

    fn reset(&mut self) -> bool {
        crate::Simulator::reset(self);
        true
    }
}
