//! What one benchmark flight did, measured from its trace against the world's exact geometry.

use serde::{Deserialize, Serialize};

use crate::headless::{Flight, SeenSurfaces};

/// Clearance above which a cycle counts as open space for the tracking error.
const OPEN_SPACE_M: f64 = 2.0;
/// Stick above and speed below these for a cycle to count as stuck.
const STUCK_STICK_MPS: f64 = 0.5;
const STUCK_SPEED_MPS: f64 = 0.1;
/// A stick change above this in one cycle is a step the pilot made.
const STICK_STEP_MPS: f64 = 0.05;
/// The vehicle's own response to a stick step, left out of the peak jerk: what the metric
/// measures is the jerk the assist adds, not the pilot's.
const STEP_RESPONSE_S: f64 = 1.0;

/// What a collision first touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Surface {
    /// The ground plane.
    Ground,
    /// One of the scene's obstacles.
    Obstacle,
}

/// A flight's first collision: what it touched, and how near the point touched the sensor had
/// returned that surface before. It counts as seen when that was nearer than the safety distance
/// `d_s`: keeping `d_s` from every point seen would then have kept the vehicle off it, so the
/// collision is the assist's. Otherwise the vehicle could have touched it while keeping `d_s`
/// from all it had seen: the sensor's field of view or ray spacing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FirstContact {
    /// The ground or an obstacle.
    pub surface: Surface,
    /// Seen nearer the point touched than `d_s` before the contact.
    pub seen: bool,
    /// Distance from the point touched to the nearest earlier return on that surface, metres
    /// (none when the sensor never returned it).
    pub nearest_seen_m: Option<f64>,
    /// How long before the contact the sensor first returned that surface nearer the point
    /// touched than `d_s` (none when it never did): a surface seen too late to brake for (a
    /// thin pole between rays until close, the ground below a forward camera until the vehicle
    /// tilts) has a short lead.
    #[serde(default)]
    pub seen_lead_s: Option<f64>,
    /// Seen early enough to stop for: the lead is at least the guard's reaction time plus the
    /// time to brake from the speed the vehicle had then (`T + |v| / a_max`), so braking at
    /// first sight would have had the vehicle at rest before the contact. A collision with a
    /// static surface seen in time is the assist's to prevent; one seen late or never, the
    /// sensor's.
    #[serde(default)]
    pub in_time: bool,
}

/// What a flight's sensor saw and how its vehicle brakes, for classing its first collision.
#[derive(Debug, Clone, Copy)]
pub struct Braking {
    /// `d_s`.
    pub safety_m: f64,
    /// The guard's reaction time `T`.
    pub delay_s: f64,
    /// `a_max`.
    pub max_decel_mps2: f64,
}

impl Braking {
    /// Whether a surface first seen `lead_s` before the contact, with the vehicle at
    /// `speed_mps` then, was seen in time: braking at first sight (after `T`) would have had
    /// the vehicle at rest by the contact.
    pub fn in_time(&self, lead_s: f64, speed_mps: f64) -> bool {
        lead_s >= self.delay_s + speed_mps / self.max_decel_mps2
    }
}

/// One flight's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlightMetrics {
    /// The sphere overlapped a surface.
    pub collided: bool,
    /// Smallest clearance, metres (negative when overlapping).
    pub min_clearance_m: f64,
    /// Cycles with the clearance below the safety distance.
    pub cycles_inside_safety: u64,
    /// How far inside the safety distance the flight got at worst (0 if never).
    pub deepest_inside_safety_m: f64,
    /// Distance flown along the stick over the distance the stick asked for.
    pub progress: f64,
    /// Mean |v - V_in| over cycles more than 2 m from any surface (none when there were none).
    pub free_tracking_error_mps: Option<f64>,
    /// Time with the stick pushed and the vehicle standing.
    pub stuck_s: f64,
    /// Largest jerk outside the second after each stick step, m/s³.
    pub peak_jerk_mps3: f64,
    /// Cycles with no obstacle within the sensor range (the ground aside) in which `V_ref`
    /// differed from `V_in`: free flight must be the stick's (0 for mode `none`).
    pub free_reference_changed: u64,
    /// Cycles with no obstacle within the sensor range (the ground aside).
    pub free_cycles: u64,
    /// Mean assist step, microseconds.
    pub assist_mean_us: f64,
    /// The first collision's surface and whether it had been seen (none without a collision;
    /// parts written before it was kept read as none).
    #[serde(default)]
    pub first_contact: Option<FirstContact>,
}

/// Measures a finished flight; `seen` is what its sensor returned, `braking` gives `d_s` and how
/// the vehicle brakes, `radius_m` is `R_U`, `range_m` the sensor's.
pub fn measure(flight: &Flight, seen: &SeenSurfaces, braking: &Braking, radius_m: f64, range_m: f64) -> FlightMetrics {
    let safety_m = braking.safety_m;
    let trace = &flight.run.trace;
    let world = flight.sim.world();
    let dt = crate::flight::CONTROL_PERIOD_S;
    let mut cycles_inside = 0;
    let mut min_clearance = f64::INFINITY;
    let (mut along, mut asked) = (0.0, 0.0);
    let (mut free_error, mut free_cycles, mut free_changed) = (0.0, 0usize, 0u64);
    let mut free_total = 0u64;
    let mut stuck = 0usize;
    for s in trace {
        let at = world.at(s.time_s);
        let clearance = at.clearance(&s.position_m, radius_m, true).map_or(f64::INFINITY, |c| c.distance_m);
        min_clearance = min_clearance.min(clearance);
        cycles_inside += u64::from(clearance < safety_m);
        let stick = s.command_mps.norm();
        if stick > 1e-6 {
            along += s.velocity_mps.dot(&(s.command_mps / stick)) * dt;
            asked += stick * dt;
        }
        if clearance > OPEN_SPACE_M {
            free_error += (s.velocity_mps - s.command_mps).norm();
            free_cycles += 1;
        }
        let obstacle_m = at.clearance(&s.position_m, 0.0, false).map_or(f64::INFINITY, |c| c.distance_m);
        if obstacle_m > range_m {
            free_total += 1;
            free_changed += u64::from(s.reference_mps != s.command_mps);
        }
        stuck += usize::from(stick > STUCK_STICK_MPS && s.velocity_mps.norm() < STUCK_SPEED_MPS);
    }
    let report = &flight.run.report;
    let first_contact = flight.sim.contacts().first_contact.map(|c| {
        let nearest_seen_m = seen.nearest_seen_m(&c, world);
        let first_s = seen.first_seen_within_s(&c, world, safety_m);
        // The vehicle's speed at first sight: the last cycle at or before it.
        let speed_then =
            first_s.map(|t| trace.iter().take_while(|s| s.time_s <= t).last().map_or(0.0, |s| s.velocity_mps.norm()));
        FirstContact {
            surface: if c.obstacle.is_some() { Surface::Obstacle } else { Surface::Ground },
            seen: nearest_seen_m.is_some_and(|d| d < safety_m),
            nearest_seen_m,
            seen_lead_s: first_s.map(|t| c.time_s - t),
            in_time: first_s.zip(speed_then).is_some_and(|(t, v)| braking.in_time(c.time_s - t, v)),
        }
    });
    FlightMetrics {
        collided: report.collided,
        min_clearance_m: min_clearance.min(report.min_clearance_m),
        cycles_inside_safety: cycles_inside,
        deepest_inside_safety_m: (safety_m - min_clearance).max(0.0),
        progress: if asked > 0.0 { along / asked } else { 1.0 },
        free_tracking_error_mps: (free_cycles > 0).then(|| free_error / free_cycles as f64),
        stuck_s: stuck as f64 * dt,
        peak_jerk_mps3: peak_jerk_mps3(trace, dt),
        free_reference_changed: free_changed,
        free_cycles: free_total,
        assist_mean_us: report.assist_mean_us,
        first_contact,
    }
}

/// Largest jerk over the trace, skipping [`STEP_RESPONSE_S`] after every stick step (the first
/// cycle's stick counts as a step from rest).
fn peak_jerk_mps3(trace: &[crate::headless::TraceSample], dt: f64) -> f64 {
    let mut last_step_s = trace.first().map_or(0.0, |s| s.time_s);
    let mut peak: f64 = 0.0;
    for w in trace.windows(3) {
        if (w[2].command_mps - w[1].command_mps).norm() > STICK_STEP_MPS {
            last_step_s = w[2].time_s;
        }
        if w[2].time_s - last_step_s >= STEP_RESPONSE_S {
            let (a0, a1) = (w[1].velocity_mps - w[0].velocity_mps, w[2].velocity_mps - w[1].velocity_mps);
            peak = peak.max(((a1 - a0) / (dt * dt)).norm());
        }
    }
    peak
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::headless::TraceSample;
    use nalgebra::{Point3, Vector3};

    fn sample(t: f64, command: f64, velocity: f64) -> TraceSample {
        TraceSample {
            time_s: t,
            position_m: Point3::origin(),
            velocity_mps: Vector3::new(velocity, 0.0, 0.0),
            command_mps: Vector3::new(command, 0.0, 0.0),
            reference_mps: Vector3::new(command, 0.0, 0.0),
        }
    }

    /// A 4 s flight, the assist off, with a forward depth camera (or a horizontal ring), the
    /// stick at `velocity`, and a wall at `wall_x`; its first contact.
    fn first_contact(sensor: &str, velocity: [f64; 3], wall_x: f64) -> Option<FirstContact> {
        let text = format!(
            "name = \"t\"\nseed = 1\n[vehicle]\nstart = [0.0, 0.0, 1.5]\n[sensor]\n{sensor}\n\
             [[operator]]\nt = 0.0\nvelocity = {velocity:?}\n\
             [[obstacle]]\nshape = \"box\"\ncenter = [{wall_x}, 0.0, 2.0]\nsize = [0.2, 8.0, 4.0]\n"
        );
        let path = std::path::Path::new("t.toml");
        let scene = link::Scene::parse(&text, path).unwrap();
        let options = crate::headless::RunOptions { assist: Some(false), track_seen: true, ..Default::default() };
        let flight = crate::headless::fly(&scene, path, &options, 4.0).unwrap();
        let seen = flight.seen.as_ref().unwrap();
        assert!(seen.cells() > 0 || sensor.contains("vertical_rays = 1"), "the sensor saw nothing");
        let braking = Braking { safety_m: 0.3, delay_s: 0.2, max_decel_mps2: 1.0 };
        measure(&flight, seen, &braking, 0.35, 10.0).first_contact
    }

    #[test]
    fn a_collision_is_told_apart_by_what_the_sensor_had_seen_where_it_touched() {
        let camera = "horizontal_fov_deg = 90.0\nvertical_fov_deg = 60.0\nhorizontal_rays = 45\nvertical_rays = 30";
        let ring = "vertical_fov_deg = 2.0\nhorizontal_rays = 72\nvertical_rays = 1";
        // Flown into a wall the camera faces: seen.
        let class = |c: Option<FirstContact>| c.map(|c| (c.surface, c.seen, c.in_time));
        let ahead = first_contact(camera, [1.5, 0.0, 0.0], 3.0);
        assert_eq!(class(ahead), Some((Surface::Obstacle, true, true)));
        assert!(ahead.and_then(|c| c.nearest_seen_m).is_some_and(|d| d < 0.1), "{ahead:?}");
        // From the start, 3 m away: seen about 1.5 s before (flown at 1.5 m/s with no assist).
        assert!(ahead.and_then(|c| c.seen_lead_s).is_some_and(|t| t > 1.0), "{ahead:?}");
        // Backward into a wall behind it: never returned at all.
        let behind = first_contact(camera, [-1.5, 0.0, 0.0], -3.0);
        assert_eq!(
            behind,
            Some(FirstContact {
                surface: Surface::Obstacle,
                seen: false,
                nearest_seen_m: None,
                seen_lead_s: None,
                in_time: false
            })
        );
        // Down into the ground, which a horizontal ring never sees (the wall is far).
        let down = first_contact(ring, [0.0, 0.5, -2.0], 9.0);
        assert_eq!(
            down,
            Some(FirstContact {
                surface: Surface::Ground,
                seen: false,
                nearest_seen_m: None,
                seen_lead_s: None,
                in_time: false
            })
        );
        // The camera sees the ground ahead of it, but not within d_s of where it lands.
        let camera_down = first_contact(camera, [0.0, 0.5, -2.0], 9.0);
        assert_eq!(class(camera_down), Some((Surface::Ground, false, false)));
        // A surface first seen 1 s before the contact at 2 m/s was seen late (braking takes
        // 0.2 s + 2 s); at rest, or 2.5 s before, in time.
        let braking = Braking { safety_m: 0.3, delay_s: 0.2, max_decel_mps2: 1.0 };
        assert!(!braking.in_time(1.0, 2.0));
        assert!(braking.in_time(1.0, 0.0) && braking.in_time(2.5, 2.0));
        assert!(camera_down.and_then(|c| c.nearest_seen_m).is_some_and(|d| d > 0.3), "{camera_down:?}");
    }

    #[test]
    fn peak_jerk_skips_the_second_after_a_stick_step() {
        let dt = 0.01;
        // A stick step at t = 0 with a sharp velocity kink at 0.5 s (ignored), and a smaller
        // kink at 2 s (counted).
        let trace: Vec<TraceSample> = (0..300)
            .map(|i| {
                let t = f64::from(i) * dt;
                let v = if t < 0.5 { 0.0 } else { (t - 0.5) * 2.0 } + if t < 2.0 { 0.0 } else { (t - 2.0) * 0.5 };
                sample(t, 2.0, v)
            })
            .collect();
        let peak = peak_jerk_mps3(&trace, dt);
        // The 2 s kink changes the acceleration by 0.5 m/s² within one cycle: 50 m/s³.
        assert!((peak - 50.0).abs() < 1.0, "{peak}");
    }
}
