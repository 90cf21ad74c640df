//! The flight phases the console flies through, for a vehicle that starts on the ground:
//! landed (motors off) -> taking off (a steady climb to the take-off height) -> flying (the
//! pilot's stick through the assist) -> landing (a steady descent slower than a touchdown may
//! be) -> landed, and an emergency stop from any phase that cuts the motors until the vehicle is
//! down. Pure: the control loop feeds it the vehicle's state and the pilot's requests.

use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Climb rate of the automatic take-off.
pub const TAKEOFF_CLIMB_MPS: f64 = 0.8;
/// Climb rate per metre still to climb, near the take-off height.
const TAKEOFF_GAIN_PER_S: f64 = 0.8;
/// Descent rate of the automatic landing: under the simulator's 0.5 m/s touchdown limit.
pub const LANDING_DESCENT_MPS: f64 = 0.35;
/// Height above resting at which the vehicle counts as down.
const ON_GROUND_M: f64 = 0.02;

/// Where the flight is. Logs keep it by its name, which is also what the status bar shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// On the ground, motors off.
    #[default]
    Landed,
    /// Climbing to the take-off height.
    TakingOff,
    /// The pilot flies.
    Flying,
    /// Descending to touchdown.
    Landing,
    /// Motors cut until the vehicle is down.
    Emergency,
}

impl Phase {
    /// Every phase.
    pub const ALL: [Self; 5] = [Self::Landed, Self::TakingOff, Self::Flying, Self::Landing, Self::Emergency];

    /// Its name, as logs keep it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Landed => "landed",
            Self::TakingOff => "taking-off",
            Self::Flying => "flying",
            Self::Landing => "landing",
            Self::Emergency => "emergency",
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A request from the pilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Take off (confirmed by a hold).
    Takeoff,
    /// Land (confirmed by a hold).
    Land,
    /// Cut the motors now.
    Emergency,
}

/// What the phase asks of the vehicle this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    /// Motors off.
    MotorsOff,
    /// The emergency stop: motors cut wherever the vehicle is.
    Emergency,
    /// This velocity, through the assist (the pilot's stick).
    Assisted(Vector3<f64>),
    /// This velocity, straight to the vehicle: the take-off and landing, which go to and from
    /// the ground the assist would otherwise hold the vehicle off.
    Direct(Vector3<f64>),
}

impl Demand {
    /// The demand a phase made of `v_mps` (`V_in`): how a logged cycle's demand comes back.
    pub fn of_phase(phase: Phase, v_mps: Vector3<f64>) -> Self {
        match phase {
            Phase::Landed => Self::MotorsOff,
            Phase::Emergency => Self::Emergency,
            Phase::TakingOff | Phase::Landing => Self::Direct(v_mps),
            Phase::Flying => Self::Assisted(v_mps),
        }
    }

    /// `V_in`: the velocity asked for (zero with the motors off).
    pub fn velocity_mps(&self) -> Vector3<f64> {
        match self {
            Self::Assisted(v) | Self::Direct(v) => *v,
            Self::MotorsOff | Self::Emergency => Vector3::zeros(),
        }
    }
}

/// The phase machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases {
    phase: Phase,
    /// Height of the vehicle's centre when resting on the ground.
    resting_z_m: f64,
    /// Height the take-off climbs to.
    takeoff_z_m: f64,
}

impl Phases {
    /// A landed vehicle whose centre rests at `resting_z_m` and takes off to `takeoff_z_m`.
    pub fn landed(resting_z_m: f64, takeoff_z_m: f64) -> Self {
        Self { phase: Phase::Landed, resting_z_m, takeoff_z_m: takeoff_z_m.max(resting_z_m + 0.3) }
    }

    /// Back on the ground, landed (after a crashed vehicle's reset).
    pub fn reset(&mut self) {
        self.phase = Phase::Landed;
    }

    /// The phase now.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Applies a request; returns whether it was taken (a take-off while flying is not).
    pub fn request(&mut self, request: Request) -> bool {
        let next = match (request, self.phase) {
            (Request::Emergency, _) => Some(Phase::Emergency),
            (Request::Takeoff, Phase::Landed) => Some(Phase::TakingOff),
            (Request::Land, Phase::TakingOff | Phase::Flying) => Some(Phase::Landing),
            _ => None,
        };
        if let Some(p) = next {
            self.phase = p;
        }
        next.is_some()
    }

    /// Advances with the vehicle's height and returns this cycle's demand; `stick_mps` is the
    /// pilot's `V_in` (world frame), zero when the input gate is closed; `headroom_m` is how far
    /// the vehicle may still climb before it is within the assist's stop distance of the
    /// ceiling an upward rangefinder reads ([`crate::flight::FlightCycle::headroom_m`]). The
    /// take-off goes around the assist, so it keeps that limit itself: it ends at its height or
    /// that far up, whichever is lower (under a roof lower than the take-off height it stops
    /// below the roof, and the assist, which keeps the ceiling, takes over).
    pub fn step(&mut self, z_m: f64, stick_mps: Vector3<f64>, headroom_m: Option<f64>) -> Demand {
        let down = z_m <= self.resting_z_m + ON_GROUND_M;
        let top_m = headroom_m.map_or(self.takeoff_z_m, |h| self.takeoff_z_m.min(z_m + h));
        match self.phase {
            Phase::TakingOff if z_m >= top_m - 0.05 => self.phase = Phase::Flying,
            Phase::Landing | Phase::Emergency if down => self.phase = Phase::Landed,
            _ => {}
        }
        match self.phase {
            Phase::Landed => Demand::MotorsOff,
            Phase::Emergency => Demand::Emergency,
            // Straight up, slowing over the last metre so the climb ends at the height. Not
            // through the assist: on the ground the vehicle is inside the ground's shells, and
            // the SEPF's push away from it doubles the climb.
            Phase::TakingOff => {
                let climb = (TAKEOFF_GAIN_PER_S * (top_m - z_m)).clamp(0.15, TAKEOFF_CLIMB_MPS);
                Demand::Direct(Vector3::new(0.0, 0.0, climb))
            }
            Phase::Flying => Demand::Assisted(stick_mps),
            Phase::Landing => Demand::Direct(Vector3::new(0.0, 0.0, -LANDING_DESCENT_MPS)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn take_off_fly_land() {
        let mut f = Phases::landed(0.35, 1.5);
        assert_eq!(f.step(0.35, Vector3::new(1.0, 0.0, 0.0), None), Demand::MotorsOff, "no stick while landed");
        assert!(!f.request(Request::Land));
        assert!(f.request(Request::Takeoff));
        assert_eq!(f.step(0.35, Vector3::zeros(), None), Demand::Direct(Vector3::new(0.0, 0.0, TAKEOFF_CLIMB_MPS)));
        let Demand::Direct(slowing) = f.step(1.2, Vector3::zeros(), None) else { panic!("climbing") };
        assert!((slowing.z - 0.8 * 0.3).abs() < 1e-12, "slowing near the height: {slowing}");
        assert_eq!(f.step(1.46, Vector3::new(1.0, 0.0, 0.0), None), Demand::Assisted(Vector3::new(1.0, 0.0, 0.0)));
        assert_eq!(f.phase(), Phase::Flying);
        assert!(!f.request(Request::Takeoff));
        assert!(f.request(Request::Land));
        assert_eq!(
            f.step(1.0, Vector3::new(1.0, 0.0, 0.0), None),
            Demand::Direct(Vector3::new(0.0, 0.0, -LANDING_DESCENT_MPS))
        );
        assert_eq!(f.step(0.36, Vector3::zeros(), None), Demand::MotorsOff);
        assert_eq!(f.phase(), Phase::Landed);
    }

    #[test]
    fn the_take_off_stops_below_a_roof_lower_than_its_height() {
        let mut f = Phases::landed(0.35, 1.5);
        assert!(f.request(Request::Takeoff));
        // A roof 1.6 m up: with a 0.65 m stop distance the take-off may climb to 0.95 m.
        let headroom = |z: f64| Some(1.6 - z - 0.65);
        let mut z = 0.35;
        let mut top = z;
        for _ in 0..2000 {
            match f.step(z, Vector3::zeros(), headroom(z)) {
                Demand::Direct(v) => {
                    assert!(v.z > 0.0 && v.z <= TAKEOFF_CLIMB_MPS);
                    z += v.z * 0.01;
                    top = top.max(z);
                }
                Demand::Assisted(_) => break,
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(f.phase(), Phase::Flying, "the take-off ended");
        assert!((0.89..=0.95).contains(&top), "it climbed to {top}, below the roof's 0.95 m");
        // Without a reading, or with a high roof, it climbs to its height.
        let mut f = Phases::landed(0.35, 1.5);
        f.request(Request::Takeoff);
        assert_eq!(f.step(1.2, Vector3::zeros(), Some(5.0)), f.step(1.2, Vector3::zeros(), None));
        assert_eq!(f.phase(), Phase::TakingOff);
        assert_eq!(f.step(1.46, Vector3::zeros(), Some(5.0)), Demand::Assisted(Vector3::zeros()));
    }

    #[test]
    fn names_read_back_and_logged_demands_come_back() {
        for p in Phase::ALL {
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{p}\""), "the log's word is the display word");
            assert_eq!(serde_json::from_str::<Phase>(&json).unwrap(), p);
        }
        let v = Vector3::new(1.0, 0.0, 0.0);
        assert_eq!(Demand::of_phase(Phase::Flying, v), Demand::Assisted(v));
        assert_eq!(Demand::of_phase(Phase::Landing, v), Demand::Direct(v));
        assert_eq!(Demand::of_phase(Phase::Emergency, v).velocity_mps(), Vector3::zeros());
    }

    #[test]
    fn emergency_cuts_the_motors_from_any_phase_until_down() {
        let mut f = Phases::landed(0.35, 1.5);
        f.request(Request::Takeoff);
        f.step(1.5, Vector3::zeros(), None);
        assert!(f.request(Request::Emergency));
        assert_eq!(f.step(1.2, Vector3::new(2.0, 0.0, 0.0), None), Demand::Emergency);
        assert_eq!(f.phase(), Phase::Emergency);
        assert!(!f.request(Request::Takeoff), "no take-off until down");
        f.step(0.35, Vector3::zeros(), None);
        assert_eq!(f.phase(), Phase::Landed);
        assert!(f.request(Request::Takeoff));
    }
}
