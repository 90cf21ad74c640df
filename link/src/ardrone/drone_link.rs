//! [`ArDroneLink`]: the AR.Drone 2.0 behind the [`Link`] abstraction. It starts the network
//! task ([`super::client`]) on its own thread with a single-threaded tokio runtime, and on the
//! control side only copies: [`Link::command`] replaces the newest command (waking the task,
//! which sends at once), [`Link::state`] and [`Link::status`] read the newest pose and status.
//! Nothing here waits on the network.
//!
//! The drone has no range sensor: as in the thesis's experiments, a virtual one (the
//! simulator's [`RangeSensor`]) casts against the scene's obstacles from the pose, so the
//! assist avoids obstacles that exist only in the scene. Dropping the link lands the drone.

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use nalgebra::{Point3, UnitQuaternion};
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::Instant;

use super::client::{Client, ClientConfig, Counters, Outgoing, Shared, Sockets};
use super::session::Origin;
use crate::error::network;
use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::link::Link;
use crate::scene::Scene;
use crate::sim::sensor::RangeSensor;
use crate::sim::world::World;
use crate::status::LinkStatus;
use crate::LinkError;
use assist::VerticalRanges;

/// A connected (or connecting) AR.Drone 2.0.
pub struct ArDroneLink {
    name: String,
    commands: watch::Sender<Outgoing>,
    stop: watch::Sender<bool>,
    shared: Arc<Mutex<Shared>>,
    thread: Option<JoinHandle<()>>,
    epoch: Instant,
    navdata_local: Option<SocketAddr>,
    pose_local: Option<SocketAddr>,
    /// The virtual sensor over the scene's obstacles, casting on its own thread.
    virtual_sensor: RangeSensor,
    /// The height of the drone's centre when it stands on the ground: the altimeter reads from
    /// its underside.
    rest_height_m: f64,
}

/// An altimeter reading older than this is not believed (the navdata come at 15 Hz or more).
const ALTIMETER_FRESH_S: f64 = 0.5;

impl ArDroneLink {
    /// Binds the client's sockets and starts talking to the drone in `config`, which stands at
    /// the start of `scene` (whose obstacles the virtual sensor sees).
    pub fn connect(config: ClientConfig, scene: &Scene) -> Result<Self, LinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(network("starting the AR.Drone client's runtime"))?;
        let any = SocketAddr::new(Ipv4Addr::UNSPECIFIED.into(), 0);
        let sockets = runtime.block_on(async {
            let at = UdpSocket::bind(any).await.map_err(network("binding the AT command socket"))?;
            let navdata = UdpSocket::bind(any).await.map_err(network("binding the navdata socket"))?;
            let pose = match config.pose_bind {
                Some(addr) => Some(
                    UdpSocket::bind(addr).await.map_err(network(&format!("binding the external pose port {addr}")))?,
                ),
                None => None,
            };
            Ok::<_, LinkError>(Sockets { at, navdata, pose })
        })?;
        let navdata_local = sockets.navdata.local_addr().ok();
        let pose_local = sockets.pose.as_ref().and_then(|p| p.local_addr().ok());
        let v = &scene.vehicle;
        let origin =
            Origin { position_m: Point3::new(v.start[0], v.start[1], v.radius_m), yaw_rad: v.yaw_deg.to_radians() };
        let shared = Arc::new(Mutex::new(Shared::new(origin)));
        let (commands, commands_rx) =
            watch::channel(Outgoing { command: VehicleCommand::MotorsOff, at: Instant::now() });
        let (stop, stop_rx) = watch::channel(false);
        let name = format!("AR.Drone {}", config.at_addr.ip());
        let world = Arc::new(World::new(&scene.obstacle, scene.world.ground));
        let virtual_sensor = RangeSensor::new(&scene.sensor, scene.seed, world)
            .on_thread()
            .map_err(network("starting the virtual sensor's thread"))?;
        let client = Client::new(config, sockets, origin, Arc::clone(&shared));
        let thread = std::thread::Builder::new()
            .name("ardrone-client".into())
            .spawn(move || runtime.block_on(client.run(commands_rx, stop_rx)))
            .map_err(network("starting the AR.Drone client's thread"))?;
        Ok(Self {
            name,
            commands,
            stop,
            shared,
            thread: Some(thread),
            epoch: Instant::now(),
            navdata_local,
            pose_local,
            virtual_sensor,
            rest_height_m: origin.position_m.z,
        })
    }

    fn shared(&self) -> Shared {
        match self.shared.lock() {
            Ok(s) => *s,
            Err(poisoned) => *poisoned.into_inner(),
        }
    }

    /// The client's own navdata socket and external pose socket (for tests that play an
    /// intruder on loopback).
    pub fn local_addrs(&self) -> (Option<SocketAddr>, Option<SocketAddr>) {
        (self.navdata_local, self.pose_local)
    }

    /// What the client counted so far.
    pub fn counters(&self) -> Counters {
        self.shared().counters
    }

    fn time_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }
}

impl Link for ArDroneLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&self) -> VehicleState {
        let p = self.shared().pose;
        VehicleState {
            time_s: self.time_s(),
            position_m: p.position_m,
            attitude: UnitQuaternion::from_euler_angles(p.roll_rad, p.pitch_rad, p.yaw_rad),
            velocity_mps: p.velocity_mps,
        }
    }

    fn take_scan(&mut self) -> Option<Scan> {
        let s = self.state();
        self.virtual_sensor.capture_if_due(s.time_s, &s.position_m, &s.attitude);
        self.virtual_sensor.deliver(s.time_s)
    }

    fn command(&mut self, command: &VehicleCommand, _period_s: f64) -> Result<(), LinkError> {
        if self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
            return Err(LinkError::Stopped("the AR.Drone client"));
        }
        self.commands.send_replace(Outgoing { command: *command, at: Instant::now() });
        Ok(())
    }

    /// The altimeter (the ultrasound below the drone, `navdata_demo`'s altitude) plus the
    /// centre's height at rest, while the navdata are fresh.
    fn ranges(&self) -> VerticalRanges {
        let s = self.shared();
        let fresh = s.navdata_at.is_some_and(|t| t.elapsed().as_secs_f64() <= ALTIMETER_FRESH_S);
        VerticalRanges::ground(fresh.then_some(s.pose.altitude_m + self.rest_height_m))
    }

    fn status(&self) -> LinkStatus {
        let s = self.shared();
        LinkStatus {
            state: s.phase,
            data_age_s: Some(s.navdata_at.map_or(f64::INFINITY, |t| t.elapsed().as_secs_f64())),
            battery_percent: s.navdata_at.map(|_| f64::from(s.pose.battery_percent)),
            battery_low: s.battery_low,
            failsafe: s.failsafe,
            failsafe_age_s: s.failsafe_age_s,
            pose: s.pose_source,
            vehicle_emergency: s.drone_emergency,
            not_ready: s.not_ready,
            refused_packets: s.counters.foreign + s.counters.foreign_poses,
            signed: None,
        }
    }
}

impl Drop for ArDroneLink {
    fn drop(&mut self) {
        self.stop.send_replace(true);
        if let Some(thread) = self.thread.take() {
            // The task sends its landing commands and returns; a panic there was already
            // reported by the panic hook, and a drop has no one to hand it to.
            thread.join().ok();
        }
    }
}
