//! [`MavlinkLink`]: a PX4 or ArduPilot vehicle behind the [`Link`] abstraction. It starts the
//! network task ([`super::client`]) on its own thread with a single-threaded tokio runtime, and
//! on the control side only copies: [`Link::command`] replaces the newest command (waking the
//! task, which sends at once), [`Link::state`], [`Link::status`] and
//! [`Link::vehicle_report`] read the newest copies. Nothing here waits on the network.
//!
//! The vehicle's own obstacle data (`OBSTACLE_DISTANCE`, `DISTANCE_SENSOR`) is its scan; a scene
//! with obstacles adds a virtual sensor over them, as for the AR.Drone, and each delivery holds
//! the newest of both. Dropping the link asks a flying vehicle to land.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use tokio::sync::watch;
use tokio::time::Instant;

use super::client::{Client, MavlinkConfig, Outgoing, Shared, Transport};
use super::report::{Counts, VehicleReport};
use super::session::Session;
use crate::error::network;
use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::link::Link;
use crate::scene::Scene;
use crate::sim::sensor::RangeSensor;
use crate::sim::world::World;
use crate::status::LinkStatus;
use crate::LinkError;
use assist::VerticalRanges;

/// A connected (or connecting) MAVLink vehicle.
pub struct MavlinkLink {
    name: String,
    commands: watch::Sender<Outgoing>,
    stop: watch::Sender<bool>,
    shared: Arc<Mutex<Shared>>,
    thread: Option<JoinHandle<()>>,
    epoch: Instant,
    local_addr: Option<std::net::SocketAddr>,
    virtual_sensor: Option<RangeSensor>,
    vehicle_scan: Option<Scan>,
    virtual_scan: Option<Scan>,
}

impl MavlinkLink {
    /// Opens `config.address` and starts talking to the vehicle, which stands at the start of
    /// `scene` (whose obstacles, if any, a virtual sensor sees).
    pub fn connect(config: MavlinkConfig, scene: &Scene) -> Result<Self, LinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(network("starting the MAVLink link's runtime"))?;
        let address = config.address.clone();
        let transport = runtime
            .block_on(Transport::open(&address, config.signing_key))
            .map_err(network(&format!("opening the MAVLink connection {address}")))?;
        let local_addr = transport.local_addr();
        let tlog = match &config.tlog {
            Some(path) => {
                Some(std::fs::File::create(path).map_err(|source| LinkError::Read { file: path.clone(), source })?)
            }
            None => None,
        };
        let epoch = Instant::now();
        let session = Session::new(config.session);
        let shared = Arc::new(Mutex::new(Shared {
            state: session.state(0.0),
            status: session.status(0.0),
            report: session.report(0.0),
            scan: None,
            ranges: VerticalRanges::default(),
            counts: Counts::default(),
            error: None,
        }));
        let (commands, commands_rx) =
            watch::channel(Outgoing { command: VehicleCommand::MotorsOff, at: Instant::now() });
        let (stop, stop_rx) = watch::channel(false);
        let virtual_sensor = if scene.obstacle.is_empty() {
            None
        } else {
            let world = Arc::new(World::new(&scene.obstacle, scene.world.ground));
            Some(
                RangeSensor::new(&scene.sensor, scene.seed, world)
                    .on_thread()
                    .map_err(network("starting the virtual sensor's thread"))?,
            )
        };
        let client = Client::new(config, transport, Arc::clone(&shared), epoch, tlog);
        let thread = std::thread::Builder::new()
            .name("mavlink-client".into())
            .spawn(move || runtime.block_on(client.run(commands_rx, stop_rx)))
            .map_err(network("starting the MAVLink link's thread"))?;
        Ok(Self {
            name: format!("MAVLink {address}"),
            commands,
            stop,
            shared,
            thread: Some(thread),
            epoch,
            local_addr,
            virtual_sensor,
            vehicle_scan: None,
            virtual_scan: None,
        })
    }

    fn with_shared<T>(&self, f: impl FnOnce(&mut Shared) -> T) -> T {
        match self.shared.lock() {
            Ok(mut s) => f(&mut s),
            Err(poisoned) => f(&mut poisoned.into_inner()),
        }
    }

    /// What the link counted so far.
    pub fn counts(&self) -> Counts {
        self.with_shared(|s| s.counts)
    }

    /// The local UDP address (`udpin`'s bound port, `udpout`'s source port).
    pub fn local_addr(&self) -> Option<std::net::SocketAddr> {
        self.local_addr
    }

    /// Why the task stopped, if it did.
    pub fn error(&self) -> Option<String> {
        self.with_shared(|s| s.error.clone())
    }

    fn time_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }
}

impl Link for MavlinkLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&self) -> VehicleState {
        let mut s = self.with_shared(|s| s.state);
        s.time_s = self.time_s();
        s
    }

    fn take_scan(&mut self) -> Option<Scan> {
        let fresh_vehicle = self.with_shared(|s| s.scan.take());
        let s = self.state();
        let fresh_virtual = self.virtual_sensor.as_mut().and_then(|sensor| {
            sensor.capture_if_due(s.time_s, &s.position_m, &s.attitude);
            sensor.deliver(s.time_s)
        });
        if fresh_vehicle.is_none() && fresh_virtual.is_none() {
            return None;
        }
        if fresh_vehicle.is_some() {
            self.vehicle_scan = fresh_vehicle;
        }
        if fresh_virtual.is_some() {
            self.virtual_scan = fresh_virtual;
        }
        match (&self.vehicle_scan, &self.virtual_scan) {
            (Some(v), Some(w)) if v.capture_time_s >= w.capture_time_s => Some(v.clone().with_points_of(w)),
            (Some(v), Some(w)) => Some(w.clone().with_points_of(v)),
            (Some(only), None) | (None, Some(only)) => Some(only.clone()),
            (None, None) => None,
        }
    }

    fn command(&mut self, command: &VehicleCommand, _period_s: f64) -> Result<(), LinkError> {
        if self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
            return Err(LinkError::Stopped("the MAVLink link"));
        }
        let changed = self.commands.borrow().command != *command;
        let out = Outgoing { command: *command, at: Instant::now() };
        if changed {
            self.commands.send_replace(out);
        } else {
            // The same command again: refresh its age without waking the task.
            self.commands.send_if_modified(|o| {
                *o = out;
                false
            });
        }
        Ok(())
    }

    fn status(&self) -> LinkStatus {
        let mut status = self.with_shared(|s| s.status);
        // The task publishes after each event; the age grows between them.
        let now_s = self.time_s();
        let published_s = self.with_shared(|s| s.state.time_s);
        if let Some(age) = &mut status.data_age_s {
            *age += (now_s - published_s).max(0.0);
        }
        status
    }

    /// `DISTANCE_SENSOR`s facing down (`MAV_SENSOR_ROTATION_PITCH_270`) and up
    /// (`MAV_SENSOR_ROTATION_PITCH_90`), or any within 30 degrees of the vertical,
    /// tilt-corrected.
    fn ranges(&self) -> VerticalRanges {
        self.with_shared(|s| s.ranges)
    }

    fn vehicle_report(&self) -> Option<VehicleReport> {
        Some(self.with_shared(|s| s.report.clone()))
    }
}

impl Drop for MavlinkLink {
    fn drop(&mut self) {
        self.stop.send_replace(true);
        if let Some(thread) = self.thread.take() {
            // The task asks a flying vehicle to land and returns; a panic there was already
            // reported by the panic hook, and a drop has no one to hand it to.
            thread.join().ok();
        }
    }
}
