//! `groundstation emulate-ardrone`: our stand-in for an AR.Drone 2.0 on UDP, with fault
//! injection, for tests and demos (not a substitute for the real drone).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use link::ardrone::emulator::{Emulator, EmulatorConfig};
use link::ardrone::video::{EmulatedCamera, EmulatorCamera};
use link::faults::{FaultHandle, Faults};
use link::video::camera::CameraModel;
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
    /// The front camera's video port (PaVE on TCP, the drone's 5555).
    #[arg(long, default_value_t = 5555)]
    pub video_port: u16,
    /// The front camera's pictures a second (rendered with the renderer, off-screen).
    #[arg(long, default_value_t = 15.0, value_name = "HZ", value_parser = parse::positive_rate)]
    pub video_rate: f64,
    /// No camera: serve no video.
    #[arg(long)]
    pub no_video: bool,
    /// Fault injection.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// The emulated front camera's pictures: the scene drawn by our renderer, off-screen, from the
/// camera's pose (a stand-in for the drone's lens, not a model of its optics beyond the
/// pinhole of `link::video::camera`).
pub(crate) struct RenderedCamera {
    context: render::RenderContext,
    renderer: render::Renderer,
    scene: Scene,
    world: link::sim::world::World,
}

impl RenderedCamera {
    /// A renderer of `scene`'s obstacles for a camera on the vehicle.
    pub(crate) fn new(scene: &Scene) -> anyhow::Result<Self> {
        let context = render::RenderContext::headless().context("the emulated camera's renderer")?;
        let renderer = render::Renderer::new(&context);
        let world = link::sim::world::World::new(&scene.obstacle, scene.world.ground);
        Ok(Self { context, renderer, scene: scene.clone(), world })
    }
}

impl link::video::camera::CameraPictures for RenderedCamera {
    fn picture(
        &mut self,
        model: &link::video::camera::CameraModel,
        world_from_body: &nalgebra::Isometry3<f64>,
        time_s: f64,
    ) -> Result<Vec<u8>, String> {
        let frame = crate::view::onboard_view(&self.scene, &self.world, time_s);
        let camera = crate::view::onboard_camera(model, &model.world_from_camera(world_from_body));
        render::render_to_image(&self.context, &self.renderer, &frame, &camera, model.width, model.height)
            .map(image::RgbaImage::into_raw)
            .map_err(|e| e.to_string())
    }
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
        let camera = match self.no_video {
            true => None,
            false => Some(EmulatorCamera {
                port: self.video_port,
                camera: EmulatedCamera {
                    rate_hz: self.video_rate,
                    model: CameraModel::ardrone_front(),
                    pictures: Box::new(RenderedCamera::new(&scene)?),
                },
            }),
        };
        let running = Emulator::spawn_with_camera(&scene, config, camera)?;
        writeln!(
            out,
            "emulating an AR.Drone 2.0: AT commands on udp {}, navdata on udp {}{}",
            running.at,
            running.navdata,
            running.video.map_or(String::new(), |v| format!(", video (PaVE) on tcp {v}"))
        )?;
        out.flush()?;
        self.faults.serve(&running.faults, self.exit_after);
        let (stats, drone, camera) = running.stop_with_camera()?;
        if let Some(c) = camera {
            writeln!(out, "{}", camera_line(&c))?;
        }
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

/// The emulated camera's line in an emulator's closing report.
pub(crate) fn camera_line(c: &link::video::emulated::CameraStats) -> String {
    let p = crate::flight::stats::percentile_of;
    format!(
        "camera: {} frames to {} clients ({} skipped by slow ones); render p50 {:.1} ms p99 {:.1} ms, \
         encode p50 {:.1} ms p99 {:.1} ms{}",
        c.frames,
        c.clients,
        c.skipped,
        p(&c.render_ms, 0.5),
        p(&c.render_ms, 0.99),
        p(&c.encode_ms, 0.5),
        p(&c.encode_ms, 0.99),
        c.last_problem.as_ref().map_or(String::new(), |p| format!("; last problem: {p}"))
    )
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
