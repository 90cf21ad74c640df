//! `groundstation render SCENE|LOG --at T --out PNG`: the 3-D view of a flight at one time,
//! off-screen.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;
use link::Scene;

use super::{parse, usage};
use crate::headless::{fly, Flight, RunOptions};
use crate::log::reader::Log;
use crate::view::{self, CameraChoice};

/// `groundstation render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// The scene file, or a flight log (`.mcap`).
    pub scene: PathBuf,
    /// Simulated (or log) time of the picture, seconds.
    #[arg(long, default_value_t = 5.0, value_parser = parse::time_s)]
    pub at: f64,
    /// Output PNG.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Width in pixels.
    #[arg(long, default_value_t = 1280, value_parser = parse::pixels)]
    pub width: u32,
    /// Height in pixels.
    #[arg(long, default_value_t = 720, value_parser = parse::pixels)]
    pub height: u32,
    /// Camera.
    #[arg(long, value_enum, default_value = "orbit")]
    pub camera: CameraChoice,
    /// Also draw the occupancy map of every scan so far, at this resolution, metres.
    #[arg(long, value_name = "METRES", value_parser = parse::voxel_m)]
    pub map: Option<f64>,
    /// Of a log with video: leave the camera's picture out (by default it is set into the
    /// picture's top-right corner, decoded from the IDR before `--at`).
    #[arg(long)]
    pub no_video: bool,
}

impl RenderArgs {
    /// Writes the picture.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        if self.scene.extension().is_some_and(|e| e == "mcap") {
            return self.render_log(out);
        }
        let scene = Scene::load(&self.scene)?;
        let options = RunOptions { map_voxel_m: self.map, ..Default::default() };
        let flight = fly(&scene, &self.scene, &options, self.at)?;
        let image = picture(&scene, &flight, self.camera, self.width, self.height)?;
        image.save(&self.out).with_context(|| format!("{}: writing the picture", self.out.display()))?;
        let t = flight.sim.state().time_s;
        writeln!(out, "{}: {} at {t:.2} s, {}x{}", self.out.display(), scene.name, self.width, self.height)?;
        Ok(())
    }

    fn render_log(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let log = Log::open(&self.scene)?;
        let (start, end) = log.span_s();
        if self.at < start || self.at > end {
            return Err(usage(format!("--at {}: the log spans {start:.2} s to {end:.2} s", self.at)));
        }
        let radius_m = log.configs.first().map_or(0.35, |(_, c)| c.config.vehicle_radius_m);
        let frame = crate::log::picture::frame_at(&log, self.at, radius_m)?;
        let state = log.cycles[log.cycle_at(self.at)].state;
        let camera = view::camera(self.camera, state.position_m, state.yaw_rad());
        let ctx = render::RenderContext::headless()?;
        let renderer = render::Renderer::new(&ctx);
        let mut image = render::render_to_image(&ctx, &renderer, &frame, &camera, self.width, self.height)?;
        let video = if self.no_video { None } else { crate::log::picture::camera_at(&log, self.at)? };
        if let Some((_, picture)) = &video {
            crate::log::picture::inset(&mut image, picture)?;
        }
        image.save(&self.out).with_context(|| format!("{}: writing the picture", self.out.display()))?;
        writeln!(
            out,
            "{}: {} at {:.2} s, {}x{}{}",
            self.out.display(),
            self.scene.display(),
            state.time_s,
            self.width,
            self.height,
            video.map_or(String::new(), |(t, p)| format!(
                ", with the camera's {} x {} picture of {t:.2} s",
                p.width, p.height
            ))
        )?;
        Ok(())
    }
}

/// The 3-D view of a flight at its last cycle, off-screen.
pub fn picture(
    scene: &Scene,
    flight: &Flight,
    choice: CameraChoice,
    width: u32,
    height: u32,
) -> anyhow::Result<image::RgbaImage> {
    let ctx = render::RenderContext::headless()?;
    let renderer = render::Renderer::new(&ctx);
    let state = flight.sim.state();
    let camera = view::camera(choice, state.position_m, state.yaw_rad());
    let frame = view::scene_frame(&flight.picture(scene));
    Ok(render::render_to_image(&ctx, &renderer, &frame, &camera, width, height)?)
}
