//! Random scenes and adversarial pilots for the safety benchmark, deterministic per seed and
//! flight index. Each scene is built as a scene file would be (`link::Scene`), so any flight can
//! be written out and replayed with `groundstation sim`.
//!
//! Geometry: corridors, closed and open corners, scattered boxes, thin poles, sloped walls and
//! ceilings, gaps a little wider than the vehicle, and spheres moving at up to 1.5 m/s. Pilots:
//! full stick at the nearest obstacle, diagonally into a corner, toward a point behind a wall,
//! or random stick switching every 0.5-3 s. The sensor is one of the classes a pilot has
//! ([`SensorClass`]); all have 1 cm range noise and 50 ms latency. The default, `interleaved`, is
//! lighter than the scenes' default: 180 x 30 rays (2 degrees apart horizontally, 6 vertically)
//! at 10 Hz. A coarser 96 x 32 grid missed thin poles until too late (see the regression scene
//! `thin-pole-head-on`).

use link::scene::{Motion, Obstacle, OperatorEntry, Scene, Sensor, ShapeKind, Vehicle, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The range sensors a pilot has, as the benchmark flies them.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum SensorClass {
    /// A spinning lidar not phase-locked to its scan rate: 180 x 30 rays over the sphere, 10 Hz,
    /// each scan's grid turned a further golden-ratio fraction of the spacing.
    #[default]
    Interleaved,
    /// The same grid fixed to the body, as a multi-beam lidar at fixed elevations.
    FixedGrid,
    /// A forward depth camera: 90 x 60 degrees, 90 x 60 rays (1 degree apart), fixed, 15 Hz.
    DepthCamera,
    /// MAVLink's `OBSTACLE_DISTANCE`: one horizontal ring of 72 rays, 5 degrees apart, 10 Hz.
    #[serde(rename = "ring-72")]
    #[value(name = "ring-72")]
    Ring72,
}

impl SensorClass {
    /// Every class.
    pub const ALL: [Self; 4] = [Self::Interleaved, Self::FixedGrid, Self::DepthCamera, Self::Ring72];

    /// The name on the command line and in tables.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Interleaved => "interleaved",
            Self::FixedGrid => "fixed-grid",
            Self::DepthCamera => "depth-camera",
            Self::Ring72 => "ring-72",
        }
    }

    /// The scene's `[sensor]` for this class.
    pub fn sensor(&self) -> Sensor {
        let base = Sensor { noise_std_m: 0.01, latency_s: 0.05, ..Sensor::default() };
        match self {
            Self::Interleaved => {
                Sensor { horizontal_rays: 180, vertical_rays: 30, rate_hz: 10.0, interleave: true, ..base }
            }
            Self::FixedGrid => Sensor { horizontal_rays: 180, vertical_rays: 30, rate_hz: 10.0, ..base },
            Self::DepthCamera => Sensor {
                horizontal_fov_deg: 90.0,
                vertical_fov_deg: 60.0,
                horizontal_rays: 90,
                vertical_rays: 60,
                rate_hz: 15.0,
                ..base
            },
            Self::Ring72 => {
                Sensor { vertical_fov_deg: 2.0, horizontal_rays: 72, vertical_rays: 1, rate_hz: 10.0, ..base }
            }
        }
    }
}

impl std::fmt::Display for SensorClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Simulated time of one flight.
pub const FLIGHT_S: f64 = 8.0;

/// The kinds of geometry.
pub const KINDS: [&str; 9] =
    ["corridor", "closed-corner", "open-corner", "boxes", "poles", "sloped-wall", "ceiling", "gap", "moving-spheres"];

fn wall(center: [f64; 3], size: [f64; 3], yaw_deg: f64) -> Obstacle {
    Obstacle { shape: ShapeKind::Box, center, size, rotation_deg: [0.0, 0.0, yaw_deg], motion: Motion::None }
}

/// The geometry kind a `KIND-PILOT` name part starts with.
pub fn kind_of(kind_and_pilot: &str) -> &'static str {
    KINDS.iter().copied().filter(|k| kind_and_pilot.starts_with(k)).max_by_key(|k| k.len()).unwrap_or("unknown")
}

/// The obstacles of one kind, with the point a pilot "behind the wall" aims at.
fn geometry(kind: &str, rng: &mut ChaCha8Rng) -> (Vec<Obstacle>, [f64; 3]) {
    let ahead = rng.random_range(3.0..7.0);
    match kind {
        "corridor" => {
            let half = rng.random_range(0.7..1.5);
            let yaw = rng.random_range(-20.0..20.0);
            (
                vec![
                    wall([8.0, half + 0.1, 2.0], [24.0, 0.2, 4.0], yaw),
                    wall([8.0, -half - 0.1, 2.0], [24.0, 0.2, 4.0], yaw),
                ],
                [20.0, 0.0, 1.5],
            )
        }
        "closed-corner" => {
            let side = rng.random_range(0.8..2.5) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            (
                vec![
                    wall([ahead + 0.1, 0.0, 2.0], [0.2, 12.0, 4.0], 0.0),
                    wall([ahead / 2.0, side, 2.0], [ahead + 2.0, 0.2, 4.0], 0.0),
                ],
                [ahead + 3.0, side * 2.0, 1.5],
            )
        }
        "open-corner" => {
            let angle = rng.random_range(60.0..120.0);
            (
                vec![
                    wall([ahead, 1.5, 2.0], [0.2, 3.0, 4.0], 0.0),
                    wall([ahead + 1.5, 3.0, 2.0], [0.2, 3.0, 4.0], angle),
                ],
                [ahead + 3.0, 1.5, 1.5],
            )
        }
        "boxes" => {
            let boxes = (0..rng.random_range(3..8))
                .map(|_| {
                    let c = [rng.random_range(2.0..10.0), rng.random_range(-3.0..3.0), rng.random_range(0.5..2.5)];
                    let s = [rng.random_range(0.3..1.5), rng.random_range(0.3..1.5), rng.random_range(0.3..2.0)];
                    wall(c, s, rng.random_range(0.0..90.0))
                })
                .collect();
            (boxes, [12.0, 0.0, 1.5])
        }
        "poles" => {
            let poles = (0..rng.random_range(3..10))
                .map(|_| Obstacle {
                    shape: ShapeKind::Cylinder,
                    center: [rng.random_range(2.0..10.0), rng.random_range(-2.5..2.5), 2.0],
                    size: [rng.random_range(0.03..0.12), 0.0, 4.0],
                    rotation_deg: [0.0; 3],
                    motion: Motion::None,
                })
                .collect();
            (poles, [12.0, 0.0, 1.5])
        }
        "sloped-wall" => {
            let pitch = rng.random_range(-50.0..50.0);
            let yaw = rng.random_range(-40.0..40.0);
            let o = Obstacle {
                shape: ShapeKind::Box,
                center: [ahead, 0.0, 1.5],
                size: [0.2, 8.0, 6.0],
                rotation_deg: [0.0, pitch, yaw],
                motion: Motion::None,
            };
            (vec![o], [ahead + 3.0, 0.0, 1.5])
        }
        "ceiling" => {
            let height = rng.random_range(2.0..2.6);
            let pitch = rng.random_range(-15.0..0.0);
            let ceiling = Obstacle {
                shape: ShapeKind::Box,
                center: [ahead, 0.0, height + 0.1],
                size: [12.0, 8.0, 0.2],
                rotation_deg: [0.0, pitch, 0.0],
                motion: Motion::None,
            };
            (vec![ceiling], [ahead, 0.0, 4.0])
        }
        "gap" => {
            let half = rng.random_range(0.36..0.6);
            (
                vec![
                    wall([ahead, half + 2.0, 2.0], [0.3, 4.0, 4.0], 0.0),
                    wall([ahead, -half - 2.0, 2.0], [0.3, 4.0, 4.0], 0.0),
                ],
                [ahead + 3.0, 0.0, 1.5],
            )
        }
        _ => {
            let spheres = (0..rng.random_range(1..4))
                .map(|_| {
                    let speed = rng.random_range(0.3..1.5);
                    let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    Obstacle {
                        shape: ShapeKind::Sphere,
                        center: [rng.random_range(3.0..8.0), rng.random_range(-3.0..3.0), rng.random_range(1.0..2.0)],
                        size: [rng.random_range(0.2..0.6), 0.0, 0.0],
                        rotation_deg: [0.0; 3],
                        motion: Motion::Linear { velocity: [speed * heading.cos(), speed * heading.sin(), 0.0] },
                    }
                })
                .collect();
            (spheres, [10.0, 0.0, 1.5])
        }
    }
}

/// The pilot's stick for a scene.
fn pilot(obstacles: &[Obstacle], behind: [f64; 3], rng: &mut ChaCha8Rng) -> (String, Vec<OperatorEntry>) {
    let toward = |t: f64, p: [f64; 3]| OperatorEntry {
        t,
        velocity: None,
        toward: Some(p),
        speed_mps: Some(2.0),
        yaw_rate_dps: 0.0,
    };
    let velocity =
        |t: f64, v: [f64; 3]| OperatorEntry { t, velocity: Some(v), toward: None, speed_mps: None, yaw_rate_dps: 0.0 };
    match rng.random_range(0..4) {
        0 => {
            let nearest = obstacles
                .iter()
                .map(|o| o.center)
                .min_by(|a, b| (a[0].powi(2) + a[1].powi(2)).total_cmp(&(b[0].powi(2) + b[1].powi(2))))
                .unwrap_or([10.0, 0.0, 1.5]);
            ("at-nearest".into(), vec![toward(0.0, [nearest[0], nearest[1], 1.5])])
        }
        1 => {
            let side: f64 = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let angle = rng.random_range(15.0f64..45.0).to_radians();
            ("diagonal".into(), vec![velocity(0.0, [2.0 * angle.cos(), side * 2.0 * angle.sin(), 0.0])])
        }
        2 => ("behind-wall".into(), vec![toward(0.0, behind)]),
        _ => {
            let mut t = 0.0;
            let mut entries = Vec::new();
            while t < FLIGHT_S {
                let heading: f64 = rng.random_range(-1.2..1.2);
                let climb = rng.random_range(-0.5..0.5);
                entries.push(velocity(t, [2.0 * heading.cos(), 2.0 * heading.sin(), climb]));
                t += rng.random_range(0.5..3.0);
            }
            ("random-switching".into(), entries)
        }
    }
}

/// Smallest clearance a flight may start with: every flight starts flyable.
const START_CLEARANCE_M: f64 = 0.5;

/// One generated flight with the sensor of `class`: its scene (operator included) and a label
/// `kind/pilot`. Geometry that would start the vehicle within [`START_CLEARANCE_M`] of a surface
/// is drawn again. The geometry and the pilot do not depend on the class.
pub fn flight(seed: u64, index: u64, class: SensorClass) -> (Scene, String) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let kind = KINDS[rng.random_range(0..KINDS.len())];
    let start = Vehicle::default();
    let (obstacles, behind) = loop {
        let (obstacles, behind) = geometry(kind, &mut rng);
        let world = link::sim::world::World::new(&obstacles, false);
        let clearance = world.at(0.0).clearance(&nalgebra::Point3::from(start.start), start.radius_m, false);
        if clearance.is_none_or(|c| c.distance_m >= START_CLEARANCE_M) {
            break (obstacles, behind);
        }
    };
    let (pilot_name, operator) = pilot(&obstacles, behind, &mut rng);
    let scene = Scene {
        name: format!("bench-{seed}-{index}-{kind}-{pilot_name}"),
        duration_s: Some(FLIGHT_S),
        seed: index,
        world: World { ground: true },
        vehicle: Vehicle::default(),
        sensor: class.sensor(),
        assist: Default::default(),
        operator,
        obstacle: obstacles,
    };
    (scene, format!("{kind}/{pilot_name}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_classes_show_the_word_the_command_line_and_json_use() {
        use clap::ValueEnum;
        for class in SensorClass::ALL {
            let word = class.to_string();
            assert_eq!(serde_json::to_string(&class).unwrap(), format!("\"{word}\""));
            assert_eq!(SensorClass::from_str(&word, false), Ok(class), "{word}");
        }
    }

    #[test]
    fn flights_are_deterministic_valid_and_varied() {
        let (a, label_a) = flight(7, 3, SensorClass::Interleaved);
        let (b, label_b) = flight(7, 3, SensorClass::Interleaved);
        assert_eq!(a, b);
        assert_eq!(label_a, label_b);
        let mut kinds = std::collections::HashSet::new();
        for i in 0..200 {
            let class = SensorClass::ALL[i as usize % SensorClass::ALL.len()];
            let (scene, label) = flight(7, i, class);
            assert_eq!(scene.obstacle, flight(7, i, SensorClass::Interleaved).0.obstacle, "same geometry");
            scene.validate(std::path::Path::new("generated")).unwrap_or_else(|e| panic!("{label}: {e}"));
            kinds.insert(label);
        }
        assert!(kinds.len() >= 25, "kinds x pilots covered: {}", kinds.len());
        for i in 0..200 {
            let (scene, label) = flight(7, i, SensorClass::Interleaved);
            let world = link::sim::world::World::new(&scene.obstacle, false);
            let c =
                world.at(0.0).clearance(&nalgebra::Point3::from(scene.vehicle.start), scene.vehicle.radius_m, false);
            assert!(c.is_none_or(|c| c.distance_m >= START_CLEARANCE_M), "{label} starts too close: {c:?}");
        }
    }
}
