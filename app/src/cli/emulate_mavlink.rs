//! `groundstation emulate-mavlink`: our stand-in for a PX4 or ArduPilot vehicle on UDP, flying
//! the simulator, with fault injection, for tests and demos. It is not SITL: it behaves as
//! those autopilots document for what the console uses (modes, the offboard and guided rules,
//! ACKs and refusals, streams at the requested intervals, obstacle data from the scene).

use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use clap::ValueEnum;
use link::mavlink::autopilot::AutopilotConfig;
use link::mavlink::emulator::{Emulator, EmulatorConfig};
use link::mavlink::setpoint::Autopilot;
use link::Scene;

use super::emulate::FaultArgs;
use super::parse;

/// `groundstation emulate-mavlink`.
#[derive(Debug, clap::Args)]
pub struct EmulateMavlinkArgs {
    /// Which autopilot to behave as.
    #[arg(long, value_enum, default_value = "px4")]
    pub autopilot: AutopilotArg,
    /// Address to bind (PX4 SITL's 18570 on loopback by default; port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:18570")]
    pub bind: SocketAddr,
    /// The ground station to send to (where `fly --mavlink udpin:0.0.0.0:14550` listens); the
    /// emulator also answers anyone who sends it MAVLink.
    #[arg(long, default_value = "127.0.0.1:14550")]
    pub gcs: SocketAddr,
    /// The vehicle's system id.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=254))]
    pub sysid: u8,
    /// The world the vehicle flies in; its obstacles are what OBSTACLE_DISTANCE and the
    /// forward DISTANCE_SENSOR see (default: open ground).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// Report the obstacle bins behind the vehicle as unknown, as a forward-looking sensor would.
    #[arg(long)]
    pub rear_unknown: bool,
    /// MAVLink 2 signing with the secret key in FILE (64 hex digits, or a passphrase hashed
    /// with SHA-256 as MAVProxy and QGroundControl do): the vehicle signs what it sends
    /// and takes only validly signed packets.
    #[arg(long, value_name = "FILE", value_parser = parse::signing_key_file)]
    pub signing_key: Option<[u8; 32]>,
    /// Stream a camera's video as RTP/H.264 to this address (default `127.0.0.1:5600`, where
    /// `fly --mavlink --video-rtp` listens): the scene rendered from the vehicle's nose, 640 x
    /// 360 at `--video-rate`.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:5600")]
    pub video_to: Option<SocketAddr>,
    /// With `--video-to`: pictures a second.
    #[arg(long, default_value_t = 15.0, value_name = "HZ", value_parser = parse::positive_rate, requires = "video_to")]
    pub video_rate: f64,
    /// Stop after this many seconds and print what happened.
    #[arg(long, value_name = "SECONDS", value_parser = parse::positive_seconds)]
    pub exit_after: Option<f64>,
    /// Fault injection.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Which autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AutopilotArg {
    /// PX4: OFFBOARD, AUTO.TAKEOFF, AUTO.LAND.
    Px4,
    /// ArduPilot (ArduCopter): GUIDED, LAND.
    Ardupilot,
}

impl From<AutopilotArg> for Autopilot {
    fn from(a: AutopilotArg) -> Self {
        match a {
            AutopilotArg::Px4 => Self::Px4,
            AutopilotArg::Ardupilot => Self::ArduPilot,
        }
    }
}

impl EmulateMavlinkArgs {
    /// Runs the emulator until `--exit-after` (or for ever).
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let scene = match &self.scene {
            Some(path) => Scene::load(path)?,
            None => Scene::parse("name = \"emulated MAVLink vehicle\"\n", Path::new("(built in)"))?,
        };
        let autopilot: Autopilot = self.autopilot.into();
        let config = EmulatorConfig {
            bind: self.bind,
            gcs: Some(self.gcs),
            autopilot: AutopilotConfig { autopilot, system_id: self.sysid, rear_unknown: self.rear_unknown },
            faults: self.faults.faults(),
            seed: self.faults.seed,
            signing_key: self.signing_key,
        };
        let camera = match self.video_to {
            Some(to) => Some(link::mavlink::video::MavlinkCamera {
                to,
                camera: link::video::emulated::EmulatedCamera {
                    rate_hz: self.video_rate,
                    model: link::video::camera::CameraModel::ardrone_front(),
                    pictures: Box::new(super::emulate::RenderedCamera::new(&scene)?),
                },
            }),
            None => None,
        };
        let running = Emulator::spawn_with_camera(&scene, config, camera)?;
        writeln!(
            out,
            "emulating a {autopilot} vehicle (system {}) on udp {}, sending to {} (a stand-in, not SITL){}",
            self.sysid,
            running.addr,
            self.gcs,
            self.video_to.map_or(String::new(), |to| format!(", video (RTP/H.264) to udp {to}"))
        )?;
        out.flush()?;
        self.faults.serve(&running.faults, self.exit_after);
        let (stats, vehicle, camera) = running.stop_with_camera()?;
        if let Some(c) = camera {
            writeln!(out, "{}", super::emulate::camera_line(&c))?;
        }
        if vehicle.min_obstacle_clearance_m().is_finite() {
            writeln!(out, "closest approach to an obstacle: {:.3} m", vehicle.min_obstacle_clearance_m())?;
        }
        if let Some(t) = vehicle.sim().contacts().first_collision_s {
            writeln!(out, "collided at {t:.2} s")?;
        }
        writeln!(
            out,
            "{} packets taken, {} rejected, {} sent; faults: {} dropped, {} duplicated, {} garbage",
            stats.received, stats.rejected, stats.sent, stats.dropped, stats.duplicated, stats.garbage_sent
        )?;
        Ok(())
    }
}
