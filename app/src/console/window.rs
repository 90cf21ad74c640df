//! The console window: winit for the window and events, wgpu for the surface, egui-winit and
//! egui-wgpu for the panels, and the `render` crate drawing the 3-D view into a texture that
//! egui shows in the central panel (the same draw call the off-screen pictures use).
//!
//! Every frame: show the pilot reader's newest reading (the reader sends the stick to the
//! control loop from its own thread), take every telemetry message waiting, lay out the panels, draw the 3-D view at the central panel's
//! size, paint egui into the surface and present. With `--exit-after` the last frame is also
//! painted into an off-screen texture and saved for `--screenshot`.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use link::scene::Scene;
use link::sim::world::World;
use render::{RenderContext, Renderer, Target};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::PhysicalKey;
use winit::window::{Window, WindowId};

use super::input::pilot::PilotInput as _;
use super::input::{Pilot, PilotReader};
use super::protocol::{Telemetry, ToControl};
use super::ui::{viewport, ConsoleUi};
use super::{ConsoleOptions, ExitReport};

/// The 3-D view's render target and its egui texture.
struct ViewTarget {
    color: wgpu::Texture,
    depth: wgpu::Texture,
    id: egui::TextureId,
}

/// Window, surface and renderers.
struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: RenderContext,
    renderer: Renderer,
    egui_renderer: egui_wgpu::Renderer,
    egui_state: egui_winit::State,
    view: Option<ViewTarget>,
}

/// The running console.
pub struct ConsoleApp {
    options: ConsoleOptions,
    world: World,
    gpu: Option<Gpu>,
    egui_ctx: egui::Context,
    ui: ConsoleUi,
    pilot: PilotReader,
    to_control: SyncSender<ToControl>,
    telemetry: Receiver<Telemetry>,
    epoch: Instant,
    started: Instant,
    last_frame: Instant,
    redraw: super::redraw::Redraw,
    frames: u64,
    usage: Option<super::usage::UsageLog>,
    /// The first error, which ends the run.
    pub error: Option<anyhow::Error>,
    /// Set when the run ends normally.
    pub report: Option<ExitReport>,
}

impl ConsoleApp {
    /// A console around a running control loop.
    pub fn new(
        options: ConsoleOptions,
        pilot: Pilot,
        to_control: SyncSender<ToControl>,
        telemetry: Receiver<Telemetry>,
        epoch: Instant,
        video: Option<Arc<link::video::VideoFeed>>,
    ) -> anyhow::Result<Self> {
        let world = World::new(&options.scene.obstacle, options.scene.world.ground);
        let egui_ctx = egui::Context::default();
        super::fonts::install(&egui_ctx);
        let mut ui = ConsoleUi::new(options.assist.clone()).context("starting the map thread")?;
        // The AR.Drone's front camera (its nominal lens); other cameras are drawn with the same
        // model until their intrinsics are configurable.
        ui.video = video
            .map(|feed| super::ui::video::VideoPanel::new(feed, link::video::camera::CameraModel::ardrone_front()));
        let usage = match &options.stats {
            Some((path, every_s)) => Some(super::usage::UsageLog::create(path, *every_s)?),
            None => None,
        };
        Ok(Self {
            options,
            world,
            gpu: None,
            egui_ctx,
            ui,
            pilot: PilotReader::start(pilot, epoch, to_control.clone()).context("starting the pilot's reader")?,
            to_control,
            telemetry,
            epoch,
            started: Instant::now(),
            last_frame: Instant::now(),
            redraw: super::redraw::Redraw::new(None),
            frames: 0,
            usage,
            error: None,
            report: None,
        })
    }

    /// Takes the telemetry that came and the newest map; notes whether the picture changed.
    fn take_telemetry(&mut self) {
        while let Ok(t) = self.telemetry.try_recv() {
            if self.ui.absorb(t) {
                self.redraw.changed();
            }
        }
        if self.ui.map.poll() {
            self.redraw.changed();
        }
        if self.ui.video.as_ref().is_some_and(super::ui::video::VideoPanel::has_new_picture) {
            self.redraw.changed();
        }
    }

    /// How old the pictures were when drawn, for the exit report.
    pub fn video_age_summary(&self) -> crate::flight::stats::PeriodSummary {
        self.ui.video.as_ref().map(super::ui::video::VideoPanel::age_summary).unwrap_or_default()
    }

    /// Whether `--exit-after` has passed.
    fn exit_due(&self) -> bool {
        self.options.exit_after_s.is_some_and(|s| self.started.elapsed().as_secs_f64() >= s)
    }

    fn scene(&self) -> &Scene {
        &self.options.scene
    }

    fn start_gpu(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<Gpu> {
        let attributes = Window::default_attributes()
            .with_title(format!("groundstation: {}", self.scene().name))
            .with_inner_size(winit::dpi::PhysicalSize::new(self.options.width, self.options.height));
        let window = Arc::new(event_loop.create_window(attributes).context("opening the window")?);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance.create_surface(window.clone()).context("creating the window surface")?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .context("no graphics adapter for the window")?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("console"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .context("opening the graphics device")?;
        let caps = surface.get_capabilities(&adapter);
        let format = egui_wgpu::preferred_framebuffer_format(&caps.formats).context("surface formats")?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&device, &config);
        let info = adapter.get_info();
        tracing::info!("window on {} ({:?}), surface {format:?}", info.name, info.backend);
        self.ui.renderer = renderer_name(&info);
        let egui_renderer = egui_wgpu::Renderer::new(&device, format, egui_wgpu::RendererOptions::default());
        let ctx = RenderContext::new(device, queue, render::OFFSCREEN_FORMAT, adapter.get_info());
        let renderer = Renderer::new(&ctx);
        let egui_state = egui_winit::State::new(
            self.egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.device.limits().max_texture_dimension_2d as usize),
        );
        Ok(Gpu { window, surface, config, ctx, renderer, egui_renderer, egui_state, view: None })
    }

    /// One frame: input, telemetry, UI, 3-D view, present.
    fn frame(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let now_s = self.epoch.elapsed().as_secs_f64();
        let dt = self.last_frame.elapsed().as_secs_f64();
        self.last_frame = Instant::now();
        self.ui.fps = if self.ui.fps == 0.0 { 1.0 / dt.max(1e-3) } else { 0.9 * self.ui.fps + 0.1 / dt.max(1e-3) };
        // The stick and requests went to the control loop from the reader's thread; the window
        // only shows the newest reading and takes the assist toggle.
        self.pilot.set_screen_holds(self.ui.screen_holds);
        let pilot_frame = self.pilot.latest();
        for _ in 0..self.pilot.take_assist_toggles() {
            self.ui.assist_enabled = !self.ui.assist_enabled;
            self.tell(ToControl::AssistEnabled(self.ui.assist_enabled))?;
        }
        self.take_telemetry();
        if let Some(t) = &self.ui.telemetry {
            self.pilot.pilot().gamepad.rumble(t.intervention as f32);
        }
        let exiting = self.exit_due();

        let Some(gpu) = self.gpu.as_mut() else { return Ok(()) };
        let raw_input = gpu.egui_state.take_egui_input(&gpu.window);
        let mut messages = Vec::new();
        let mut view_rect = egui::Rect::NOTHING;
        let view_id = gpu.view.as_ref().map(|v| v.id);
        let mut full = self.egui_ctx.run_ui(raw_input, |ui| {
            messages = self.ui.panels(ui, &mut self.pilot.pilot(), &pilot_frame, now_s);
            let video_main = self.ui.video.as_ref().is_some_and(|v| v.main);
            // The newest scan, shared (not copied) with the panel's overlay.
            let newest = self.ui.history.scans.back().map(|(_, scan)| Arc::clone(scan));
            let returns: &[nalgebra::Point3<f64>] = newest.as_ref().map_or(&[], |scan| &scan.points);
            let draw_view = |ui: &mut egui::Ui, orbit: &mut viewport::Orbit| {
                let rect = ui.available_rect_before_wrap();
                let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
                orbit_input(ui, &response, orbit);
                if let Some(id) = view_id {
                    let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
                    ui.painter().image(id, rect, uv, egui::Color32::WHITE);
                }
                rect
            };
            egui::CentralPanel::no_frame().show(ui, |ui| {
                if let (true, Some(video)) = (video_main, self.ui.video.as_mut()) {
                    let rect = ui.available_rect_before_wrap();
                    ui.allocate_rect(rect, egui::Sense::hover());
                    video.paint(ui, rect, self.ui.telemetry.as_ref(), returns);
                } else {
                    view_rect = draw_view(ui, &mut self.ui.orbit);
                }
            });
            // The other one in a window of its own, resizable.
            if let Some(video) = self.ui.video.as_mut() {
                let title = if video_main { "3-D view" } else { "Front camera" };
                // Top right of the central view, clear of the legend at its top left.
                let screen = ui.ctx().content_rect();
                let at = egui::pos2((screen.max.x - 360.0 - 490.0).max(0.0), screen.min.y + 70.0);
                let window = egui::Window::new(title).default_size([480.0, 290.0]).default_pos(at).resizable(true);
                window.show(ui.ctx(), |ui| {
                    ui.set_min_size(egui::vec2(160.0, 90.0));
                    if video_main {
                        view_rect = draw_view(ui, &mut self.ui.orbit);
                    } else {
                        let rect = ui.available_rect_before_wrap();
                        ui.allocate_rect(rect, egui::Sense::hover());
                        video.paint(ui, rect, self.ui.telemetry.as_ref(), returns);
                    }
                });
            }
        });
        for m in messages {
            tell(&self.to_control, m)?;
        }
        gpu.egui_state.handle_platform_output(&gpu.window, full.platform_output);
        let egui_delay = full.viewport_output.get(&egui::ViewportId::ROOT).map_or(Duration::MAX, |v| v.repaint_delay);
        self.redraw.drawn(Instant::now(), egui_delay);
        let ppp = full.pixels_per_point;
        let paint_jobs = self.egui_ctx.tessellate(full.shapes, ppp);
        for (id, deltas) in &full.textures_delta.set {
            for delta in deltas {
                gpu.egui_renderer.update_texture(&gpu.ctx.device, &gpu.ctx.queue, *id, delta);
            }
        }
        // Freed after this frame is drawn; the delta must be emptied before anything can fail.
        let freed = std::mem::take(&mut full.textures_delta.free);
        full.textures_delta.clear();
        let view_px = [(view_rect.width() * ppp).round() as u32, (view_rect.height() * ppp).round() as u32];
        draw_view(gpu, &self.options.scene, &self.world, &self.ui, view_px, ppp);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [gpu.config.width, gpu.config.height],
            pixels_per_point: ppp,
        };
        present(gpu, &paint_jobs, &screen)?;
        if exiting {
            if let Some(path) = self.options.screenshot.clone() {
                let image = capture(gpu, &paint_jobs, &screen)?;
                image.save(&path).with_context(|| format!("writing the screenshot {}", path.display()))?;
            }
        }
        for id in &freed {
            gpu.egui_renderer.free_texture(id);
        }
        self.frames += 1;
        if let (Some(usage), Some(t)) = (&mut self.usage, &self.ui.telemetry) {
            usage.frame(self.frames, t.period, t.stick_age)?;
        }
        if exiting {
            self.finish(event_loop);
        }
        Ok(())
    }

    fn finish(&mut self, event_loop: &ActiveEventLoop) {
        let elapsed = self.started.elapsed().as_secs_f64();
        self.report = Some(ExitReport {
            frames: self.frames,
            fps: self.frames as f64 / elapsed.max(1e-9),
            screenshot: self.options.screenshot.as_ref().map(|p| p.display().to_string()),
            ..ExitReport::default()
        });
        // The driver may have stopped first; then there is no one to tell.
        self.to_control.send(ToControl::Quit).ok();
        event_loop.exit();
    }

    fn tell(&self, message: ToControl) -> anyhow::Result<()> {
        tell(&self.to_control, message)
    }
}

/// Sends the driver a message without waiting: one that finds the queue full is dropped (the
/// stick goes again next frame); a driver that is gone ends the window.
fn tell(to: &SyncSender<ToControl>, message: ToControl) -> anyhow::Result<()> {
    match to.try_send(message) {
        Ok(()) | Err(TrySendError::Full(_)) => Ok(()),
        Err(TrySendError::Disconnected(_)) => anyhow::bail!("the control loop has stopped"),
    }
}

/// The adapter as the status bar names it: "software: NAME" for a CPU rasterizer (lavapipe,
/// llvmpipe), which draws slowly and shares the control loop's cores.
fn renderer_name(info: &wgpu::AdapterInfo) -> String {
    match info.device_type {
        wgpu::DeviceType::Cpu => format!("software: {}", info.name),
        _ => info.name.clone(),
    }
}

/// Mouse control of the orbit camera over the 3-D view.
fn orbit_input(ui: &egui::Ui, response: &egui::Response, orbit: &mut viewport::Orbit) {
    if response.dragged() {
        let d = response.drag_delta();
        let pan = response.dragged_by(egui::PointerButton::Secondary) || ui.input(|i| i.modifiers.shift);
        orbit.drag(f64::from(d.x), f64::from(d.y), pan);
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            orbit.zoom(f64::from(scroll) / 50.0);
        }
    }
}

/// Draws the 3-D view into its texture, (re)creating it at `size` pixels (`ppp` per point).
fn draw_view(gpu: &mut Gpu, scene: &Scene, world: &World, ui: &ConsoleUi, size: [u32; 2], ppp: f32) {
    let Some(t) = &ui.telemetry else { return };
    let [w, h] = size.map(|s| s.max(1));
    let stale = gpu.view.as_ref().is_none_or(|v| v.color.width() != w || v.color.height() != h);
    if stale {
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
        let color = gpu.ctx.target_texture("view color", gpu.ctx.color_format, w, h, usage);
        let depth =
            gpu.ctx.target_texture("view depth", gpu.ctx.depth_format, w, h, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let view = color.create_view(&Default::default());
        let id = match &gpu.view {
            Some(old) => {
                gpu.egui_renderer.update_egui_texture_from_wgpu_texture(
                    &gpu.ctx.device,
                    &view,
                    wgpu::FilterMode::Linear,
                    old.id,
                );
                old.id
            }
            None => gpu.egui_renderer.register_native_texture(&gpu.ctx.device, &view, wgpu::FilterMode::Linear),
        };
        gpu.view = Some(ViewTarget { color, depth, id });
    }
    let Some(target) = &gpu.view else { return };
    let frame = viewport::scene_frame(scene, world, t, &ui.history, &ui.map.latest.cubes, &ui.view, ppp);
    let camera = viewport::camera(ui.view.camera, &ui.orbit, t.state.position_m, t.state.yaw_rad());
    let color = target.color.create_view(&Default::default());
    let depth = target.depth.create_view(&Default::default());
    gpu.renderer.draw(&gpu.ctx, &frame, &camera, &Target { color: &color, depth: &depth, width: w, height: h });
}

/// Paints egui into `view` (cleared first).
fn paint_egui(
    gpu: &mut Gpu,
    view: &wgpu::TextureView,
    jobs: &[egui::ClippedPrimitive],
    screen: &egui_wgpu::ScreenDescriptor,
) {
    let mut encoder = gpu.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("egui") });
    let extra = gpu.egui_renderer.update_buffers(&gpu.ctx.device, &gpu.ctx.queue, &mut encoder, jobs, screen);
    {
        let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("egui"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::BLACK), store: wgpu::StoreOp::Store },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        gpu.egui_renderer.render(&mut pass.forget_lifetime(), jobs, screen);
    }
    gpu.ctx.queue.submit(extra.into_iter().chain([encoder.finish()]));
}

/// Paints into the window and presents; reconfigures on a lost or outdated surface.
fn present(gpu: &mut Gpu, jobs: &[egui::ClippedPrimitive], screen: &egui_wgpu::ScreenDescriptor) -> anyhow::Result<()> {
    let frame = match gpu.surface.get_current_texture() {
        wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
        wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
            gpu.surface.configure(&gpu.ctx.device, &gpu.config);
            return Ok(());
        }
        wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return Ok(()),
        wgpu::CurrentSurfaceTexture::Validation => anyhow::bail!("the window surface failed validation"),
    };
    let view = frame.texture.create_view(&Default::default());
    paint_egui(gpu, &view, jobs, screen);
    gpu.window.pre_present_notify();
    gpu.ctx.queue.present(frame);
    // Frees what finished submissions held (per-frame buffers, bind groups, command buffers):
    // wgpu only reclaims them when the device is polled, and nothing else polls it.
    if let Err(e) = gpu.ctx.device.poll(wgpu::PollType::Poll) {
        tracing::warn!("polling the graphics device: {e}");
    }
    Ok(())
}

/// The whole window's picture, painted again into an off-screen texture and read back.
fn capture(
    gpu: &mut Gpu,
    jobs: &[egui::ClippedPrimitive],
    screen: &egui_wgpu::ScreenDescriptor,
) -> anyhow::Result<image::RgbaImage> {
    let [w, h] = screen.size_in_pixels;
    let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
    let texture = gpu.ctx.target_texture("screenshot", gpu.config.format, w, h, usage);
    let view = texture.create_view(&Default::default());
    paint_egui(gpu, &view, jobs, screen);
    Ok(render::read_texture(&gpu.ctx, &texture, w, h)?)
}

impl ApplicationHandler for ConsoleApp {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        match self.start_gpu(event_loop) {
            Ok(gpu) => {
                let refresh_hz = gpu.window.current_monitor().and_then(|m| m.refresh_rate_millihertz());
                self.redraw = super::redraw::Redraw::new(refresh_hz.map(|mhz| f64::from(mhz) / 1000.0));
                gpu.window.request_redraw();
                self.gpu = Some(gpu);
            }
            Err(e) => {
                self.error = Some(e);
                // The driver may have stopped first; then there is no one to tell.
                self.to_control.send(ToControl::Quit).ok();
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if let Some(gpu) = &mut self.gpu {
            let response = gpu.egui_state.on_window_event(&gpu.window, &event);
            if response.repaint {
                self.redraw.changed();
            }
            if let WindowEvent::KeyboardInput { event: key, .. } = &event {
                // Flying keys go to the pilot unless a text field has the keyboard.
                if let PhysicalKey::Code(code) = key.physical_key {
                    if !(response.consumed && self.egui_ctx.egui_wants_keyboard_input()) {
                        self.pilot.pilot().keyboard.key(code, key.state == ElementState::Pressed);
                    }
                }
            }
        }
        match event {
            WindowEvent::CloseRequested => self.finish(event_loop),
            WindowEvent::Focused(f) => self.pilot.pilot().keyboard.focus(f),
            WindowEvent::Resized(size) => {
                self.redraw.changed();
                if let Some(gpu) = &mut self.gpu {
                    gpu.config.width = size.width.max(1);
                    gpu.config.height = size.height.max(1);
                    gpu.surface.configure(&gpu.ctx.device, &gpu.config);
                }
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame(event_loop) {
                    self.error = Some(e);
                    self.finish(event_loop);
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        use super::redraw::Redraw;
        self.take_telemetry();
        let now = Instant::now();
        // `--exit-after` ends the run on time, whatever the frame schedule.
        let exit_due = self.exit_due();
        let due = self.redraw.due();
        match &self.gpu {
            Some(gpu) if now >= due || exit_due => {
                gpu.window.request_redraw();
                event_loop.set_control_flow(ControlFlow::Wait);
            }
            _ => event_loop.set_control_flow(ControlFlow::WaitUntil(due.min(now + Redraw::POLL))),
        }
    }
}

/// Runs the window until it closes or `--exit-after` passes. The window's thread (and the
/// renderer's threads it starts: a software renderer's workers) runs in the background
/// ([`link::background`]): the control loop and the pilot's reader, started before, win the CPU.
pub fn run(app: &mut ConsoleApp) -> anyhow::Result<()> {
    crate::flight::run_in_background("the window");
    let event_loop = EventLoop::new().context("starting the window system (is there a display? try xvfb-run)")?;
    event_loop.run_app(app).context("running the window")?;
    Ok(())
}
