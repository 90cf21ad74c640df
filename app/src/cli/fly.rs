//! `groundstation fly`: the pilot console on the simulator or an AR.Drone 2.0.

use std::io::Write;
use std::path::PathBuf;

use clap::ValueEnum;
use link::sim::OnCollision;
use link::Scene;

use super::{parse, scene_or_playground, usage, ModeArg, WindowArgs};
use crate::console::{ConsoleOptions, Vehicle};
use crate::flight::CommandMode;

/// The scene of a MAVLink flight without `--scene`: open ground, no virtual obstacles.
const OPEN_GROUND: &str = "(built in) open ground";

/// `groundstation fly`.
#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Fly the internal simulator, in SCENE (default: the built-in playground scene).
    #[arg(long, value_name = "SCENE", num_args = 0..=1, conflicts_with_all = ["ardrone", "mavlink"])]
    pub sim: Option<Option<PathBuf>>,
    /// Fly an AR.Drone 2.0 at ADDR (default 192.168.1.1, the drone's own Wi-Fi), with the
    /// obstacles of `--scene` as virtual ones.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "192.168.1.1", conflicts_with = "mavlink")]
    pub ardrone: Option<std::net::IpAddr>,
    /// Fly a PX4 or ArduPilot vehicle over MAVLink: `udpin:0.0.0.0:14550` (the default: where PX4
    /// SITL and most telemetry radios' bridges send), `udpout:HOST:PORT`, `tcpout:HOST:PORT`
    /// (ArduPilot SITL's 5760), `serial:/dev/ttyUSB0:57600`. The vehicle's OBSTACLE_DISTANCE and
    /// DISTANCE_SENSOR feed the assist.
    #[arg(long, value_name = "CONNECTION", num_args = 0..=1, default_missing_value = "udpin:0.0.0.0:14550", value_parser = parse::mavlink_address)]
    pub mavlink: Option<link::mavlink::address::Address>,
    /// With `--mavlink`: fly only this system (and component), not the first autopilot heard.
    #[arg(long, value_name = "SYS[:COMP]", value_parser = parse::target)]
    pub target: Option<(u8, Option<u8>)>,
    /// With `--mavlink`: fly a vehicle whose heartbeat names no autopilot (MAV_AUTOPILOT_GENERIC,
    /// as MAVSDK's server components send) by this autopilot's rules; without it such a vehicle
    /// is not flown.
    #[arg(long, value_enum, value_name = "AUTOPILOT")]
    pub generic_as: Option<super::emulate_mavlink::AutopilotArg>,
    /// With `--mavlink`: MAVLink 2 signing with the secret key in FILE (64 hex digits, or a
    /// passphrase hashed with SHA-256 as MAVProxy and QGroundControl do): everything sent
    /// is signed, and only packets whose signature verifies are believed. The vehicle must have
    /// the same key (PX4: `MAV_SIGN_CFG`; ArduPilot: set up from the ground station).
    #[arg(long, value_name = "FILE", value_parser = parse::signing_key_file)]
    pub signing_key: Option<[u8; 32]>,
    /// With `--mavlink`: our system id as a ground station.
    #[arg(long, default_value_t = 255, value_parser = clap::value_parser!(u8).range(1..=255))]
    pub sysid: u8,
    /// With `--mavlink`: how obstacle bins the vehicle reports as unknown count: `free` (PX4's
    /// CP_GO_NO_DATA = 1) or `blocked` (CP_GO_NO_DATA = 0: the assist sees an obstacle there).
    #[arg(long, value_enum, default_value = "free")]
    pub unknown_sectors: UnknownSectorsArg,
    /// With `--mavlink`: also write the MAVLink stream, both ways, as a `.tlog` (QGroundControl's
    /// telemetry log, which pymavlink reads) here.
    #[arg(long, value_name = "FILE.tlog")]
    pub tlog: Option<PathBuf>,
    /// With `--ardrone` or `--mavlink`: the scene whose obstacles a virtual range sensor sees and
    /// whose start is where the vehicle stands (default: the built-in playground scene for the
    /// AR.Drone; open ground for MAVLink, whose vehicle has its own obstacle data). Its x axis
    /// is north for a MAVLink vehicle.
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// With `--ardrone`: the drone's AT command port.
    #[arg(long, default_value_t = 5556)]
    pub at_port: u16,
    /// With `--ardrone`: the drone's navdata port.
    #[arg(long, default_value_t = 5554)]
    pub navdata_port: u16,
    /// With `--ardrone`: the drone's video port (PaVE-framed H.264 on TCP).
    #[arg(long, default_value_t = 5555)]
    pub video_port: u16,
    /// With `--mavlink`: take the camera's RTP/H.264 stream on this UDP address (default
    /// `0.0.0.0:5600`, where PX4's and ArduPilot's camera companions and QGroundControl meet).
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "0.0.0.0:5600")]
    pub video_rtp: Option<std::net::SocketAddr>,
    /// With `--video-rtp`: take video only from this address (default: the first sender).
    #[arg(long, value_name = "ADDR", requires = "video_rtp")]
    pub video_from: Option<std::net::IpAddr>,
    /// No video: do not connect to the AR.Drone's camera.
    #[arg(long, conflicts_with = "video_rtp")]
    pub no_video: bool,
    /// With `--ardrone`: listen for an external pose stream (motion capture) on this UDP port;
    /// see the README for the datagram format. Fresh poses replace dead reckoning.
    #[arg(long, value_name = "PORT")]
    pub pose_port: Option<u16>,
    /// With `--pose-port`: take poses only from this sender, `HOST` or `HOST:PORT` (default:
    /// this machine only, 127.0.0.0/8 and ::1); poses from anyone else are counted and ignored.
    #[arg(long, value_name = "ADDR[:PORT]", value_parser = parse::pose_from, requires = "pose_port")]
    pub pose_from: Option<link::ardrone::client::PoseFrom>,
    /// With `--ardrone` or `--mavlink`: land when the vehicle has been silent this long, seconds
    /// (it hovers after 0.3 s).
    #[arg(long, default_value_t = 2.0, value_name = "SECONDS", value_parser = parse::land_after_s)]
    pub land_after: f64,
    /// What the stick commands: a velocity (tracked by a velocity loop), or, as in the thesis's
    /// AR.Drone experiments, an attitude (the assist then shapes the tilt).
    #[arg(long, value_enum, default_value = "velocity")]
    pub command: CommandArg,
    /// With `--sim`: what a collision does: `crash` stops the vehicle and drops it until it is
    /// reset (a button on screen), `pass` flies on through as the headless runner does.
    #[arg(long, value_enum, default_value = "crash")]
    pub on_collision: OnCollisionArg,
    /// Fly this stick script (a file of `[[operator]]` entries as in a scene) instead of the
    /// pilot; the console takes off by itself once the link is ready and starts the script
    /// once airborne.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// Assist mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// The window.
    #[command(flatten)]
    pub window: WindowArgs,
    /// Record the flight here (default: a new file in the logs folder under the user's data
    /// directory, `$XDG_DATA_HOME/groundstation/logs`).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not record the flight.
    #[arg(long)]
    pub no_record: bool,
    /// The live view.
    #[command(flatten)]
    pub live: super::LiveArgs,
    /// With `--foxglove`: let the live view's clients fly the vehicle with a Twist (Foxglove's
    /// Teleop panel, JSON), through the same input gate as the stick (stale after 200 ms, then
    /// a hover until the client re-centres). The console's own stick, moved, takes over.
    #[arg(long, requires = "foxglove")]
    pub foxglove_teleop: bool,
}

/// What the stick commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CommandArg {
    /// `V_in`, m/s.
    Velocity,
    /// `A_in`, fractions of the maximum tilt.
    Angle,
}

impl From<CommandArg> for CommandMode {
    fn from(c: CommandArg) -> Self {
        match c {
            CommandArg::Velocity => Self::Velocity,
            CommandArg::Angle => Self::Angle,
        }
    }
}

/// How unknown obstacle bins count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnknownSectorsArg {
    /// Fly into them.
    Free,
    /// Treat them as blocked.
    Blocked,
}

impl From<UnknownSectorsArg> for link::mavlink::report::UnknownSectors {
    fn from(u: UnknownSectorsArg) -> Self {
        match u {
            UnknownSectorsArg::Free => Self::Free,
            UnknownSectorsArg::Blocked => Self::Blocked,
        }
    }
}

/// What a collision does in the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnCollisionArg {
    /// The vehicle stops and drops until reset.
    Crash,
    /// It flies on through.
    Pass,
}

impl From<OnCollisionArg> for OnCollision {
    fn from(c: OnCollisionArg) -> Self {
        match c {
            OnCollisionArg::Crash => Self::Crash,
            OnCollisionArg::Pass => Self::Pass,
        }
    }
}

impl FlyArgs {
    /// Opens the console and prints its report when it closes.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        if self.mavlink.is_none()
            && (self.target.is_some() || self.tlog.is_some() || self.generic_as.is_some() || self.signing_key.is_some())
        {
            return Err(usage("--target, --tlog, --generic-as and --signing-key go with --mavlink"));
        }
        if self.mavlink.is_some() && self.command == CommandArg::Angle {
            return Err(usage(
                "--command angle is for the AR.Drone: a MAVLink vehicle flies velocity setpoints (an attitude \
                 setpoint needs a thrust the console cannot know for PX4)",
            ));
        }
        if self.mavlink.is_none() && self.video_rtp.is_some() {
            return Err(usage("--video-rtp goes with --mavlink (the AR.Drone's video comes over its own TCP port)"));
        }
        let video = match (&self.mavlink, self.ardrone, self.video_rtp) {
            _ if self.no_video => None,
            (Some(_), _, Some(bind)) => Some(link::video::VideoSourceSpec::Rtp { bind, sender: self.video_from }),
            (None, Some(host), _) if self.sim.is_none() => {
                Some(link::video::VideoSourceSpec::Pave(std::net::SocketAddr::new(host, self.video_port)))
            }
            _ => None,
        };
        let (scene_path, vehicle) = match (&self.sim, self.ardrone, &self.mavlink) {
            (Some(_), _, _) if self.scene.is_some() || self.pose_port.is_some() => return Err(usage(
                "--scene and --pose-port go with --ardrone or --mavlink; the simulator takes its scene as --sim SCENE",
            )),
            (Some(path), _, _) => (path.as_deref(), Vehicle::Simulator),
            (None, Some(host), _) => {
                let mut config = link::ardrone::ClientConfig::for_drone(host);
                config.at_addr.set_port(self.at_port);
                config.navdata_addr.set_port(self.navdata_port);
                config.deadlines.land_after_s = self.land_after;
                config.pose_bind = self.pose_port.map(|p| std::net::SocketAddr::from(([0, 0, 0, 0], p)));
                config.pose_from = self.pose_from.unwrap_or(link::ardrone::client::PoseFrom::Loopback);
                (self.scene.as_deref(), Vehicle::ArDrone(Box::new(config)))
            }
            (None, None, Some(address)) => {
                if self.pose_port.is_some() {
                    return Err(usage("--pose-port goes with --ardrone: a MAVLink vehicle has its own estimator"));
                }
                let mut config = link::mavlink::MavlinkConfig::at(address.clone());
                config.gcs.system = self.sysid;
                config.session.target = self.target;
                config.session.generic_as = self.generic_as.map(Into::into);
                config.session.deadlines.land_after_s = self.land_after;
                config.session.unknown_sectors = self.unknown_sectors.into();
                config.tlog = self.tlog.clone();
                config.signing_key = self.signing_key;
                // Open ground unless a scene is named: the vehicle brings its own obstacle data.
                let scene_path = self.scene.as_deref().or(Some(std::path::Path::new(OPEN_GROUND)));
                (scene_path, Vehicle::Mavlink(Box::new(config)))
            }
            (None, None, None) => {
                return Err(usage("say which vehicle: --sim [SCENE], --ardrone [ADDR] or --mavlink [CONNECTION]"))
            }
        };
        let (scene, path) = match scene_path {
            Some(p) if p == std::path::Path::new(OPEN_GROUND) => {
                (Scene::parse("name = \"open ground\"\n", p)?, p.to_owned())
            }
            other => scene_or_playground(other)?,
        };
        let mut assist = scene.assist_config(&path)?;
        if let Some(m) = self.mode {
            assist.mode = m.into();
        }
        let script = self.script.as_deref().map(Scene::load_operator_script).transpose()?;
        let record = match (&self.record, self.no_record) {
            (_, true) => None,
            (Some(path), false) => Some(path.clone()),
            (None, false) => Some(crate::log::default_path(std::time::SystemTime::now())?),
        };
        let report = crate::console::run(ConsoleOptions {
            record,
            video,
            live: self.live.options(),
            live_teleop: self.foxglove_teleop,
            vehicle,
            mode: self.command.into(),
            on_collision: self.on_collision.into(),
            scene,
            assist,
            script,
            exit_after_s: self.window.exit_after,
            screenshot: self.window.screenshot.clone(),
            stats: self.window.stats(),
            width: self.window.width,
            height: self.window.height,
        })?;
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
        Ok(())
    }
}
