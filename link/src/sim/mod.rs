//! The internal simulator: a quadrotor in a scene's world, with its range sensor.
//!
//! [`Simulator::step`] advances one control period under a [`VehicleCommand`], integrating
//! the body at a fixed 2 ms step (the on-board controller runs every step), checking the
//! vehicle's sphere against every surface after each step, and capturing scans at the sensor
//! rate. Everything is deterministic for a given scene and seed.
//!
//! The ground holds the vehicle up. Touching it at up to [`TOUCHDOWN_MPS`] vertically and
//! sideways is resting or landing, not a collision (`spec/scenes.md`); faster is a crash. While
//! resting the ground does not count toward the clearance.

pub mod controller;
pub mod operator;
pub mod quadrotor;
pub mod sensor;
pub mod world;

use std::sync::Arc;

use nalgebra::{Point3, Vector3};

use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::scene::Scene;
use assist::VerticalRanges;
use controller::Controller;
use quadrotor::{Quadrotor, QuadrotorParams};
use sensor::RangeSensor;
use world::{Clearance, World};

/// Physics step.
pub const PHYSICS_DT_S: f64 = 0.002;

/// Fastest ground contact, vertical or sideways, that is a landing rather than a crash.
pub const TOUCHDOWN_MPS: f64 = 0.5;

/// What the simulator does when the vehicle touches a surface too hard.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnCollision {
    /// Record it and fly on through (the headless runner's reports, as `spec/scenes.md` has them).
    #[default]
    Pass,
    /// A crash: the vehicle stops dead, its motors cut and it drops; it flies again only after
    /// [`Simulator::reset`].
    Crash,
}

impl OnCollision {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Crash => "crash",
        }
    }
}

impl std::fmt::Display for OnCollision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Contact bookkeeping over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactLog {
    /// Time of the first overlap, if any.
    pub first_collision_s: Option<f64>,
    /// Smallest clearance seen, and to what.
    pub min_clearance: Option<Clearance>,
    /// Physics steps spent overlapping something.
    pub colliding_steps: u64,
    /// The clearance at the last physics step.
    pub clearance_m: Option<f64>,
    /// The clearance to the nearest obstacle (the ground left out) at the last physics step.
    pub obstacle_clearance_m: Option<f64>,
    /// The smallest clearance to an obstacle so far: a take-off or a landing touches the
    /// ground, which is no near miss.
    pub min_obstacle_clearance_m: Option<f64>,
    /// What the first collision touched, and where.
    pub first_contact: Option<Contact>,
}

/// Where a collision touched: the surface and its point nearest the vehicle's centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// When.
    pub time_s: f64,
    /// Obstacle index, or `None` for the ground.
    pub obstacle: Option<usize>,
    /// The surface's point nearest the vehicle's centre then, world frame.
    pub point_m: Point3<f64>,
}

/// The simulated vehicle and world.
#[derive(Debug)]
pub struct Simulator {
    world: Arc<World>,
    quad: Quadrotor,
    controller: Controller,
    /// `None` for a vehicle without a range sensor ([`Simulator::without_sensor`]).
    sensor: Option<RangeSensor>,
    radius_m: f64,
    time_s: f64,
    contacts: ContactLog,
    on_ground: bool,
    on_collision: OnCollision,
    crashed: bool,
    start: Quadrotor,
    /// The downward and upward rangefinders' ranges (0: none).
    rangefinder_m: f64,
    upward_rangefinder_m: f64,
    /// Their readings after the last step.
    ranges: VerticalRanges,
}

impl Simulator {
    /// The scene at t = 0, vehicle hovering at its start.
    pub fn new(scene: &Scene) -> Self {
        let v = &scene.vehicle;
        let params = QuadrotorParams {
            attitude_tau_s: v.attitude_time_constant_s,
            yaw_tau_s: 0.1,
            thrust_tau_s: 0.05,
            drag_per_s: v.drag_per_s,
        };
        let controller = Controller {
            velocity_gain_per_s: 2.5,
            climb_gain_per_s: 2.0,
            max_accel_mps2: v.max_decel_mps2,
            max_tilt_rad: v.max_tilt_deg.to_radians(),
        };
        let quad = Quadrotor::hovering(params, Point3::from(v.start), v.yaw_deg.to_radians());
        let world = Arc::new(World::new(&scene.obstacle, scene.world.ground));
        let mut sim = Self {
            sensor: Some(RangeSensor::new(&scene.sensor, scene.seed, Arc::clone(&world))),
            world,
            start: quad,
            quad,
            controller,
            radius_m: v.radius_m,
            time_s: 0.0,
            contacts: ContactLog::default(),
            on_ground: false,
            on_collision: OnCollision::Pass,
            crashed: false,
            rangefinder_m: v.rangefinder_m,
            upward_rangefinder_m: v.upward_rangefinder_m,
            ranges: VerticalRanges::default(),
        };
        sim.ground_contact();
        sim.check_contacts();
        sim.capture();
        sim
    }

    /// The same simulator with its sensor casting on a thread of its own, as a real sensor
    /// delivers ([`RangeSensor::on_thread`]): for a control loop in real time, where a dense
    /// scan must not cost the loop its period. The first scan, captured at t = 0, was cast here.
    pub fn with_sensor_thread(mut self) -> std::io::Result<Self> {
        self.sensor = self.sensor.map(RangeSensor::on_thread).transpose()?;
        Ok(self)
    }

    /// The same simulator with no range sensor: it casts nothing and delivers no scans (an
    /// emulated AR.Drone, whose real counterpart has none).
    pub fn without_sensor(mut self) -> Self {
        self.sensor = None;
        self
    }

    /// The same simulator with `on_collision` as its rule for collisions.
    pub fn with_on_collision(mut self, on_collision: OnCollision) -> Self {
        self.on_collision = on_collision;
        self
    }

    /// Whether the vehicle has crashed (only under [`OnCollision::Crash`]).
    pub fn crashed(&self) -> bool {
        self.crashed
    }

    /// Puts the vehicle back where it started, at rest, and clears a crash; the clock and the
    /// contact history go on.
    pub fn reset(&mut self) {
        self.quad = self.start;
        self.crashed = false;
        self.ground_contact();
    }

    /// The vehicle's state now.
    pub fn state(&self) -> VehicleState {
        VehicleState {
            time_s: self.time_s,
            position_m: self.quad.position_m,
            attitude: self.quad.attitude(),
            velocity_mps: self.quad.velocity_mps,
        }
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Contacts so far.
    pub fn contacts(&self) -> ContactLog {
        self.contacts
    }

    /// The sensor, if the vehicle has one.
    pub fn sensor(&self) -> Option<&RangeSensor> {
        self.sensor.as_ref()
    }

    /// Advances `dt_s` (rounded to whole physics steps) under `command`.
    pub fn step(&mut self, command: &VehicleCommand, dt_s: f64) {
        let steps = (dt_s / PHYSICS_DT_S).round().max(1.0) as usize;
        for _ in 0..steps {
            // A crashed vehicle has no motors.
            let command = if self.crashed { &VehicleCommand::MotorsOff } else { command };
            let setpoint = self.controller.setpoint(&self.quad, command);
            self.quad.step(&setpoint, PHYSICS_DT_S);
            self.time_s += PHYSICS_DT_S;
            self.ground_contact();
            self.check_contacts();
        }
        self.capture();
    }

    /// The newest scan delivered by now, if a new one arrived.
    pub fn take_scan(&mut self) -> Option<Scan> {
        let t_s = self.time_s;
        self.sensor.as_mut().and_then(|s| s.deliver(t_s))
    }

    /// What the rangefinders read after the last step: the distance from the vehicle's centre
    /// straight down (world vertical, so a tilt needs no correction, as an autopilot's
    /// tilt-corrected reading) to the ground or an obstacle's top, and straight up to an
    /// obstacle's underside, noise-free; each `None` without that rangefinder or with nothing
    /// within its range.
    pub fn ranges(&self) -> VerticalRanges {
        self.ranges
    }

    fn capture(&mut self) {
        let (t, p, q) = (self.time_s, self.quad.position_m, self.quad.attitude());
        let at = self.world.at(t);
        let read = |direction: Vector3<f64>, range_m: f64| {
            (range_m > 0.0).then(|| at.cast(&p, &direction, range_m)).flatten().map(|hit| hit.distance_m)
        };
        self.ranges = VerticalRanges {
            ground_m: read(-Vector3::z(), self.rangefinder_m),
            ceiling_m: read(Vector3::z(), self.upward_rangefinder_m),
        };
        if let Some(sensor) = &mut self.sensor {
            sensor.capture_if_due(t, &p, &q);
        }
    }

    /// Whether the vehicle rests on the ground.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }

    /// The ground's reaction: the sphere cannot sink below it. A hard or skidding contact is
    /// recorded as a collision.
    fn ground_contact(&mut self) {
        let floor_m = self.radius_m;
        if !self.world.ground || self.quad.position_m.z > floor_m {
            self.on_ground = false;
            return;
        }
        let v = &mut self.quad.velocity_mps;
        let impact = (-v.z).max(0.0);
        let skid = v.xy().norm();
        self.quad.position_m.z = floor_m;
        v.z = v.z.max(0.0);
        if impact > TOUCHDOWN_MPS || skid > TOUCHDOWN_MPS {
            let p = self.quad.position_m;
            self.record_collision(None, Point3::new(p.x, p.y, 0.0));
        }
        self.on_ground = true;
    }

    fn record_collision(&mut self, obstacle: Option<usize>, point_m: Point3<f64>) {
        self.contacts.colliding_steps += 1;
        self.contacts.first_collision_s.get_or_insert(self.time_s);
        self.contacts.first_contact.get_or_insert(Contact { time_s: self.time_s, obstacle, point_m });
        if self.on_collision == OnCollision::Crash && !self.crashed {
            // Stopped dead by what it hit; the motors cut and it drops from there.
            self.crashed = true;
            self.quad.velocity_mps = nalgebra::Vector3::zeros();
        }
    }

    fn check_contacts(&mut self) {
        let at = self.world.at(self.time_s);
        let obstacle = at.clearance(&self.quad.position_m, self.radius_m, false);
        let ground = (self.world.ground && !self.on_ground)
            .then(|| Clearance { distance_m: self.quad.position_m.z - self.radius_m, obstacle: None });
        if let Some(o) = obstacle {
            let log = &mut self.contacts;
            log.obstacle_clearance_m = Some(o.distance_m);
            log.min_obstacle_clearance_m =
                Some(log.min_obstacle_clearance_m.map_or(o.distance_m, |m| m.min(o.distance_m)));
        }
        // The nearer of the two; the ground wins a tie (the first of equals), as it did when one
        // query did both.
        let Some(c) = [ground, obstacle].into_iter().flatten().min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
        else {
            return;
        };
        self.contacts.clearance_m = Some(c.distance_m);
        if c.distance_m < 0.0 {
            let p = self.quad.position_m;
            let point_m = match c.obstacle {
                Some(i) => at.nearest_point(i, &p),
                None => Point3::new(p.x, p.y, 0.0),
            };
            self.record_collision(c.obstacle, point_m);
        }
        if self.contacts.min_clearance.is_none_or(|m| c.distance_m < m.distance_m) {
            self.contacts.min_clearance = Some(c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use std::path::Path;

    fn sim(start_z: f64) -> Simulator {
        let text = format!("name = \"g\"\n[vehicle]\nstart = [0.0, 0.0, {start_z}]\n[sensor]\nhorizontal_rays = 4\nvertical_rays = 2\n");
        Simulator::new(&Scene::parse(&text, Path::new("g.toml")).unwrap())
    }

    fn fly(sim: &mut Simulator, velocity: Vector3<f64>, seconds: f64) {
        let command = VehicleCommand::Velocity { velocity_mps: velocity, yaw_rate_rps: 0.0 };
        for _ in 0..(seconds / 0.01) as usize {
            sim.step(&command, 0.01);
        }
    }

    /// The vehicle 2 m up, with `vehicle` (more keys of its table), a sparse sensor, and one
    /// box placed by `placed` (its `center` and `size` keys).
    fn with_box(vehicle: &str, placed: &str) -> Simulator {
        let text = format!(
            "name = \"r\"\n[vehicle]\nstart = [0.0, 0.0, 2.0]\n{vehicle}\n[sensor]\nhorizontal_rays = 4\nvertical_rays = 2\n\
             [[obstacle]]\nshape = \"box\"\n{placed}\n"
        );
        Simulator::new(&Scene::parse(&text, Path::new("r.toml")).unwrap())
    }

    #[test]
    fn the_upward_rangefinder_reads_the_underside_of_a_roof_within_its_range() {
        let scene = |extra: &str| with_box(extra, "center = [1.0, 0.0, 3.1]\nsize = [3.0, 3.0, 0.2]");
        let s = scene("upward_rangefinder_m = 6.0");
        let r = s.ranges();
        assert!((r.ceiling_m.unwrap() - 1.0).abs() < 1e-9, "the roof's underside 1 m up: {r:?}");
        assert!((r.ground_m.unwrap() - 2.0).abs() < 1e-9, "and the ground below: {r:?}");
        // Past the roof's edge it reads nothing; by default there is none; out of range, nothing.
        let mut out = scene("upward_rangefinder_m = 6.0");
        fly(&mut out, Vector3::new(-1.0, 0.0, 0.0), 2.0);
        assert!(out.state().position_m.x < -0.7 && out.ranges().ceiling_m.is_none(), "{:?}", out.ranges());
        assert_eq!(scene("").ranges().ceiling_m, None);
        assert_eq!(scene("upward_rangefinder_m = 0.9").ranges().ceiling_m, None);
        assert!(Scene::parse("name = \"r\"\n[vehicle]\nupward_rangefinder_m = -1.0\n", Path::new("r.toml"))
            .unwrap_err()
            .to_string()
            .contains("vehicle.upward_rangefinder_m"));
    }

    #[test]
    fn the_rangefinder_reads_the_ground_or_a_box_top_below_within_its_range() {
        let scene = |extra: &str| with_box(extra, "center = [3.0, 0.0, 0.4]\nsize = [1.0, 1.0, 0.8]");
        let mut s = scene("");
        let z = s.state().position_m.z;
        assert!(
            (s.ranges().ground_m.unwrap() - z).abs() < 1e-9,
            "over open ground: {:?} at z {z}",
            s.ranges().ground_m
        );
        // Tilted by a forward push, it still reads the vertical distance.
        fly(&mut s, Vector3::new(2.0, 0.0, 0.0), 0.5);
        let tilt = s.state().attitude.angle();
        assert!(tilt > 0.05, "tilted: {tilt}");
        assert!((s.ranges().ground_m.unwrap() - s.state().position_m.z).abs() < 1e-9);
        // Over the box its top is 0.8 m nearer.
        for _ in 0..100 {
            if s.state().position_m.x > 2.8 {
                break;
            }
            fly(&mut s, Vector3::new(1.0, 0.0, 0.0), 0.1);
        }
        let (x, z) = (s.state().position_m.x, s.state().position_m.z);
        assert!((2.6..3.4).contains(&x), "over the box: x {x}");
        assert!((s.ranges().ground_m.unwrap() - (z - 0.8)).abs() < 1e-9, "{:?} at z {z}", s.ranges().ground_m);
        // Out of range, or without a rangefinder, it reads nothing.
        assert_eq!(scene("rangefinder_m = 1.5").ranges().ground_m, None);
        assert_eq!(scene("rangefinder_m = 0.0").ranges().ground_m, None);
        assert!(Scene::parse("name = \"r\"\n[vehicle]\nrangefinder_m = -1.0\n", Path::new("r.toml"))
            .unwrap_err()
            .to_string()
            .contains("vehicle.rangefinder_m"));
    }

    #[test]
    fn resting_on_the_ground_is_not_a_collision_and_takeoff_works() {
        let mut s = sim(0.0);
        assert!(s.on_ground());
        fly(&mut s, Vector3::zeros(), 2.0);
        assert!(s.contacts().first_collision_s.is_none());
        assert!((s.state().position_m.z - 0.35).abs() < 1e-9);
        fly(&mut s, Vector3::new(0.0, 0.0, 0.5), 3.0);
        assert!(!s.on_ground() && s.state().position_m.z > 1.0);
        assert!(s.contacts().first_collision_s.is_none());
    }

    #[test]
    fn a_gentle_descent_lands_and_a_fast_one_crashes() {
        let mut gentle = sim(1.5);
        fly(&mut gentle, Vector3::new(0.0, 0.0, -0.3), 8.0);
        assert!(gentle.on_ground());
        assert!(gentle.contacts().first_collision_s.is_none(), "{:?}", gentle.contacts());
        let mut fast = sim(1.5);
        fly(&mut fast, Vector3::new(0.0, 0.0, -2.0), 3.0);
        assert!(fast.contacts().first_collision_s.is_some());
        assert!(fast.state().position_m.z >= 0.35 - 1e-9, "the ground holds the vehicle up");
    }

    #[test]
    fn a_crash_stops_the_vehicle_drops_it_and_a_reset_puts_it_back() {
        let text =
            "name = \"c\"\n[vehicle]\nstart = [0.0, 0.0, 1.5]\n[sensor]\nhorizontal_rays = 4\nvertical_rays = 2\n\
                    [[obstacle]]\nshape = \"box\"\ncenter = [3.0, 0.0, 2.0]\nsize = [0.2, 4.0, 4.0]\n";
        let scene = Scene::parse(text, Path::new("c.toml")).unwrap();
        let mut pass = Simulator::new(&scene);
        fly(&mut pass, Vector3::new(1.5, 0.0, 0.0), 6.0);
        assert!(pass.contacts().first_collision_s.is_some() && !pass.crashed());
        assert!(pass.state().position_m.x > 4.0, "passes through: {}", pass.state().position_m);
        let mut crash = Simulator::new(&scene).with_on_collision(OnCollision::Crash);
        fly(&mut crash, Vector3::new(1.5, 0.0, 0.0), 6.0);
        assert!(crash.crashed());
        let p = crash.state().position_m;
        assert!(p.x < 3.0, "stopped at the wall: {p}");
        assert!(crash.on_ground(), "dropped to the ground: {p}");
        assert!(crash.contacts().clearance_m.unwrap() < 0.0, "still against the wall");
        crash.reset();
        assert!(!crash.crashed());
        assert!((crash.state().position_m - Point3::new(0.0, 0.0, 1.5)).norm() < 1e-9);
        fly(&mut crash, Vector3::new(0.0, 0.0, 0.3), 1.0);
        assert!(crash.state().position_m.z > 1.6, "flies again");
    }

    #[test]
    fn motors_off_rests_on_the_ground_and_drops_from_the_air() {
        let mut landed = sim(0.0);
        for _ in 0..200 {
            landed.step(&VehicleCommand::MotorsOff, 0.01);
        }
        assert!(landed.on_ground() && landed.contacts().first_collision_s.is_none());
        let mut aloft = sim(1.5);
        for _ in 0..200 {
            aloft.step(&VehicleCommand::MotorsOff, 0.01);
        }
        assert!(aloft.on_ground());
        assert!(aloft.contacts().first_collision_s.is_some(), "a fall from 1.5 m hits at over 4 m/s");
    }
}
