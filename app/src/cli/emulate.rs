//! `groundstation emulate-ardrone`: our stand-in for an AR.Drone 2.0 on UDP, with fault
//! injection, for tests and demos (not a substitute for the real drone).

use std::io::Write;
use std::path::{Path, PathBuf};

use link::ardrone::emulator::{Emulator, EmulatorConfig};
use link::faults::{FaultHandle, Faults};
use link::Scene;

use super::parse;

/// `groundstation emulate-ardrone`.
#[derive(Debug, clap::Args)]
pub struct EmulateArgs {
    /// Address to bind; loopback unless you mean it.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: std::net::IpAddr,
    /// AT command port.
    #[arg(long, default_value_t = 5556)]
    pub at_port: u16,
    /// Navdata port.
    #[arg(long, default_value_t = 5554)]
    pub navdata_port: u16,
    /// The world the drone flies in (default: open ground).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// Stop after this many seconds and print what was received.
    #[arg(long, value_name = "SECONDS", value_parser = parse::positive_seconds)]
    pub exit_after: Option<f64>,
    /// Fault injection.
    #[command(flatten)]
    pub faults: FaultArgs,
}

impl EmulateArgs {
    /// Runs the emulator until `--exit-after` (or for ever).
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let scene = match &self.scene {
            Some(path) => Scene::load(path)?,
            None => Scene::parse("name = \"emulated AR.Drone\"\n", Path::new("(built in)"))?,
        };
        let faults = self.faults.faults();
        let config = EmulatorConfig {
            bind: self.bind,
            at_port: self.at_port,
            navdata_port: self.navdata_port,
            faults,
            seed: self.faults.seed,
        };
        let running = Emulator::spawn(&scene, config)?;
        writeln!(
            out,
            "emulating an AR.Drone 2.0: AT commands on udp {}, navdata on udp {}",
            running.at, running.navdata
        )?;
        out.flush()?;
        self.faults.serve(&running.faults, self.exit_after);
        let (stats, drone) = running.stop()?;
        if drone.min_obstacle_clearance_m().is_finite() {
            writeln!(out, "closest approach to an obstacle: {:.3} m", drone.min_obstacle_clearance_m())?;
        }
        writeln!(
            out,
            "{} commands taken, {} rejected, {} navdata packets sent; faults: {} dropped, {} duplicated, {} garbage",
            stats.commands, stats.rejected, stats.navdata_sent, stats.dropped, stats.duplicated, stats.garbage_sent
        )?;
        Ok(())
    }
}

/// The fault-injection flags both emulators take.
#[derive(Debug, Clone, clap::Args)]
pub struct FaultArgs {
    /// Fault injection: probability that a datagram (either way) is lost.
    #[arg(long, default_value_t = 0.0, value_name = "P", value_parser = parse::probability)]
    pub loss: f64,
    /// Fault injection: each datagram is delayed by up to this many milliseconds (reordering
    /// them).
    #[arg(long, default_value_t = 0.0, value_name = "MS", value_parser = parse::milliseconds)]
    pub jitter_ms: f64,
    /// Fault injection: probability that a datagram arrives twice.
    #[arg(long, default_value_t = 0.0, value_name = "P", value_parser = parse::probability)]
    pub duplicate: f64,
    /// Fault injection: probability that a garbage datagram follows each telemetry packet.
    #[arg(long, default_value_t = 0.0, value_name = "P", value_parser = parse::probability)]
    pub garbage: f64,
    /// Fault injection: the vehicle's telemetry goes silent this many seconds after the start
    /// (for `--blackout-for`).
    #[arg(long, value_name = "SECONDS", value_parser = parse::time_s, requires = "blackout_for")]
    pub blackout_at: Option<f64>,
    /// Fault injection: how long the blackout lasts.
    #[arg(long, value_name = "SECONDS", value_parser = parse::positive_seconds, requires = "blackout_at")]
    pub blackout_for: Option<f64>,
    /// Seed of the fault injection.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl FaultArgs {
    /// The faults from the start.
    pub fn faults(&self) -> Faults {
        Faults {
            loss: self.loss,
            jitter_s: self.jitter_ms / 1000.0,
            duplicate: self.duplicate,
            garbage: self.garbage,
            ..Faults::default()
        }
    }

    /// Waits out the emulator's run (`exit_after_s`, or for ever), starting the blackout when
    /// it is due.
    pub fn serve(&self, faults: &FaultHandle, exit_after_s: Option<f64>) {
        let started = std::time::Instant::now();
        if let (Some(at), Some(duration)) = (self.blackout_at, self.blackout_for) {
            if exit_after_s.is_none_or(|end| at < end) {
                std::thread::sleep(std::time::Duration::from_secs_f64(at));
                faults.blackout(std::time::Duration::from_secs_f64(duration));
            }
        }
        match exit_after_s {
            Some(s) => std::thread::sleep(std::time::Duration::from_secs_f64(s).saturating_sub(started.elapsed())),
            None => loop {
                std::thread::park();
            },
        }
    }
}
