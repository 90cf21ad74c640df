//! The internal simulator: a quadrotor in a scene's world, with its range sensor.
//!
//! [`Simulator::step`] advances one control period under a [`VehicleCommand`], integrating
//! the body at a fixed 2 ms step (the on-board controller runs every step), checking the
//! vehicle's sphere against every surface after each step, and capturing scans at the sensor
//! rate. Everything is deterministic for a given scene and seed.

pub mod controller;
pub mod operator;
pub mod quadrotor;
pub mod sensor;
pub mod world;

use nalgebra::Point3;

use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::scene::Scene;
use controller::Controller;
use quadrotor::{Quadrotor, QuadrotorParams};
use sensor::RangeSensor;
use world::{Clearance, World};

/// Physics step.
pub const PHYSICS_DT_S: f64 = 0.002;

/// Contact bookkeeping over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactLog {
    /// Time of the first overlap, if any.
    pub first_collision_s: Option<f64>,
    /// Smallest clearance seen, and to what.
    pub min_clearance: Option<Clearance>,
    /// Physics steps spent overlapping something.
    pub colliding_steps: u64,
}

/// The simulated vehicle and world.
#[derive(Debug, Clone)]
pub struct Simulator {
    world: World,
    quad: Quadrotor,
    controller: Controller,
    sensor: RangeSensor,
    radius_m: f64,
    time_s: f64,
    contacts: ContactLog,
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
        let mut sim = Self {
            world: World::new(&scene.obstacle, scene.world.ground),
            quad: Quadrotor::hovering(params, Point3::from(v.start), v.yaw_deg.to_radians()),
            controller,
            sensor: RangeSensor::new(&scene.sensor, scene.seed),
            radius_m: v.radius_m,
            time_s: 0.0,
            contacts: ContactLog::default(),
        };
        sim.check_contacts();
        sim.capture();
        sim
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

    /// The sensor.
    pub fn sensor(&self) -> &RangeSensor {
        &self.sensor
    }

    /// Advances `dt_s` (rounded to whole physics steps) under `command`.
    pub fn step(&mut self, command: &VehicleCommand, dt_s: f64) {
        let steps = (dt_s / PHYSICS_DT_S).round().max(1.0) as usize;
        for _ in 0..steps {
            let setpoint = self.controller.setpoint(&self.quad, command);
            self.quad.step(&setpoint, PHYSICS_DT_S);
            self.time_s += PHYSICS_DT_S;
            self.check_contacts();
        }
        self.capture();
    }

    /// The newest scan delivered by now, if a new one arrived.
    pub fn take_scan(&mut self) -> Option<Scan> {
        self.sensor.deliver(self.time_s)
    }

    fn capture(&mut self) {
        let (t, p, q) = (self.time_s, self.quad.position_m, self.quad.attitude());
        self.sensor.capture_if_due(&self.world, t, &p, &q);
    }

    fn check_contacts(&mut self) {
        let Some(c) = self.world.at(self.time_s).clearance(&self.quad.position_m, self.radius_m) else { return };
        if c.distance_m < 0.0 {
            self.contacts.colliding_steps += 1;
            self.contacts.first_collision_s.get_or_insert(self.time_s);
        }
        if self.contacts.min_clearance.is_none_or(|m| c.distance_m < m.distance_m) {
            self.contacts.min_clearance = Some(c);
        }
    }
}
