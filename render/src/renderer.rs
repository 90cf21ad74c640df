//! [`Renderer`]: every primitive, and the order a frame is drawn in. The caller fills a
//! [`SceneFrame`] and a [`Camera`]; [`Renderer::draw`] uploads what the frame needs and records
//! one render pass into any colour view with a matching depth view: opaque lines, points,
//! voxels and meshes first, then translucent obstacles (back to front) and the SEPF shells,
//! then the vehicle and arrows over them, and last the flat overlay (text, panels).

use nalgebra::{Matrix4, Point3, Translation3, UnitQuaternion, Vector3};

use crate::camera::Camera;
use crate::frame::FrameUniforms;
use crate::lines::{LineBatch, LineRenderer};
use crate::mesh::{MeshBatch, MeshKind, MeshRenderer};
use crate::points::PointRenderer;
use crate::scene::{Arrow, Rgba, SceneFrame, SolidShape, Vehicle};
use crate::shells::ShellRenderer;
use crate::text::{TextBatch, TextRenderer};
use crate::voxels::VoxelRenderer;
use crate::RenderContext;

/// All primitives' pipelines.
pub struct Renderer {
    lines: LineRenderer,
    points: PointRenderer,
    voxels: VoxelRenderer,
    meshes: MeshRenderer,
    shells: ShellRenderer,
    text: TextRenderer,
}

/// The targets of one draw.
pub struct Target<'a> {
    /// Colour view (format `ctx.color_format`).
    pub color: &'a wgpu::TextureView,
    /// Depth view (format `ctx.depth_format`, same size).
    pub depth: &'a wgpu::TextureView,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

fn scale(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    Matrix4::new_nonuniform_scaling(&Vector3::new(x, y, z))
}

/// Rotation taking +z to `dir`.
fn z_to(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), dir)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

/// The thinnest an arrow's shaft is drawn, in pixels of radius (so at least 4 pixels across).
pub const ARROW_MIN_SHAFT_PX: f64 = 2.0;
/// The smallest an arrow's head is drawn: radius and length in pixels.
pub const ARROW_MIN_HEAD_PX: [f64; 2] = [5.0, 12.0];
/// The smallest the vehicle is drawn, in pixels of radius.
pub const VEHICLE_MIN_RADIUS_PX: f64 = 16.0;
/// The dark edge around an arrow, in pixels.
pub const ARROW_OUTLINE_PX: f64 = 1.5;
/// The edge's colour.
const OUTLINE: Rgba = [0.02, 0.02, 0.03, 1.0];

/// The world size of one pixel at `point` for `camera` in a target `height_px` tall.
pub fn pixel_size_m(camera: &Camera, height_px: f64, point: &Point3<f64>) -> f64 {
    (point - camera.eye).norm() * 2.0 * (camera.fov_y_rad / 2.0).tan() / height_px.max(1.0)
}

/// Adds an arrow: a shaft and a cone head; length = |vector| metres. Its thickness and head
/// have a floor in pixels (`pixel_m`: the world size of a pixel at its origin), so an arrow
/// reads at any distance. Zero-length or non-finite arrows draw nothing.
pub fn add_arrow(batch: &mut MeshBatch, arrow: &Arrow, pixel_m: f64) {
    let length = arrow.vector.norm();
    if !(length.is_finite() && length > 1e-4 && arrow.origin.iter().all(|v| v.is_finite())) {
        return;
    }
    let pixel_m = if pixel_m.is_finite() { pixel_m.max(0.0) } else { 0.0 };
    let width = if arrow.width.is_finite() && arrow.width > 0.0 { arrow.width } else { 1.0 };
    let dir = arrow.vector / length;
    let rotation = z_to(&dir).to_homogeneous();
    // The head keeps its floor but never takes more than 60% of a short arrow.
    let head = (0.3 * length).min(0.25).max(ARROW_MIN_HEAD_PX[1] * pixel_m).min(0.6 * length);
    let head_radius = 0.07f64.max(ARROW_MIN_HEAD_PX[0] * pixel_m) * width;
    let shaft_radius = 0.025f64.max(ARROW_MIN_SHAFT_PX * pixel_m) * width;
    let shaft = length - head;
    let at = |p: Point3<f64>| Translation3::from(p.coords).to_homogeneous();
    let edge = ARROW_OUTLINE_PX * pixel_m;
    let shaft_at = at(arrow.origin + dir * (shaft / 2.0)) * rotation;
    batch.push(MeshKind::Cylinder, &(shaft_at * scale(shaft_radius, shaft_radius, shaft / 2.0)), arrow.color);
    let head_at = at(arrow.origin + dir * shaft) * rotation;
    batch.push(MeshKind::Cone, &(head_at * scale(head_radius, head_radius, head)), arrow.color);
    if edge > 0.0 {
        let (r, e) = (shaft_radius + edge, shaft / 2.0 + edge);
        batch.push_outline(MeshKind::Cylinder, &(shaft_at * scale(r, r, e)), OUTLINE);
        // The head's hull starts a little behind its base and ends a little past its tip.
        let back = at(arrow.origin + dir * (shaft - edge)) * rotation;
        let (r, l) = (head_radius + 2.0 * edge, head + 3.0 * edge);
        batch.push_outline(MeshKind::Cone, &(back * scale(r, r, l)), OUTLINE);
    }
}

/// Adds the vehicle model: body, four rotor discs and a heading mark, sized by its radius, and
/// at least [`VEHICLE_MIN_RADIUS_PX`] on screen (`pixel_m`: the world size of a pixel there).
pub fn add_vehicle(batch: &mut MeshBatch, v: &Vehicle, pixel_m: f64) {
    let floor = if pixel_m.is_finite() { VEHICLE_MIN_RADIUS_PX * pixel_m.max(0.0) } else { 0.0 };
    let r = v.radius_m.max(floor);
    let world_from_body = (Translation3::from(v.position.coords) * v.attitude).to_homogeneous();
    batch.push(MeshKind::Sphere, &(world_from_body * scale(0.32 * r, 0.32 * r, 0.14 * r)), [0.78, 0.8, 0.84, 1.0]);
    for (x, y) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let hub = Translation3::new(0.5 * r * x, 0.5 * r * y, 0.06 * r).to_homogeneous();
        batch.push(
            MeshKind::Cylinder,
            &(world_from_body * hub * scale(0.3 * r, 0.3 * r, 0.015 * r)),
            [0.25, 0.27, 0.3, 1.0],
        );
    }
    let nose = Translation3::new(0.3 * r, 0.0, 0.0).to_homogeneous() * z_to(&Vector3::x()).to_homogeneous();
    batch.push(MeshKind::Cone, &(world_from_body * nose * scale(0.08 * r, 0.08 * r, 0.35 * r)), [1.0, 0.45, 0.05, 1.0]);
}

fn solid_transform(shape: &SolidShape) -> (MeshKind, Matrix4<f64>) {
    match *shape {
        SolidShape::Box { half_extents_m: h } => (MeshKind::Cube, scale(h.x, h.y, h.z)),
        SolidShape::Sphere { radius_m } => (MeshKind::Sphere, scale(radius_m, radius_m, radius_m)),
        SolidShape::Cylinder { radius_m, half_height_m } => {
            (MeshKind::Cylinder, scale(radius_m, radius_m, half_height_m))
        }
    }
}

impl Renderer {
    /// Builds every pipeline for `ctx`'s formats.
    pub fn new(ctx: &RenderContext) -> Self {
        Self {
            lines: LineRenderer::new(ctx),
            points: PointRenderer::new(ctx),
            voxels: VoxelRenderer::new(ctx),
            meshes: MeshRenderer::new(ctx),
            shells: ShellRenderer::new(ctx),
            text: TextRenderer::new(ctx),
        }
    }

    /// Records and submits one frame of `scene` seen by `camera` into `target`. A zero-size
    /// target draws nothing.
    pub fn draw(&self, ctx: &RenderContext, scene: &SceneFrame, camera: &Camera, target: &Target<'_>) {
        if target.width == 0 || target.height == 0 {
            return;
        }
        let (w, h) = (target.width as f64, target.height as f64);
        let clip_from_world = camera.clip_from_world(w / h);
        let focal = 1.0 / (camera.fov_y_rad / 2.0).tan();
        let m = clip_from_world.cast::<f32>();
        ctx.write_frame(&FrameUniforms {
            clip_from_world: m.into(),
            camera_position: [camera.eye.x as f32, camera.eye.y as f32, camera.eye.z as f32, 1.0],
            viewport: [w as f32, h as f32, 1.0 / w as f32, 1.0 / h as f32],
            params: [scene.time_s, 0.0, 0.0, focal as f32],
        });

        let mut lines = LineBatch::default();
        if let Some(grid) = &scene.grid {
            lines.grid(grid);
        }
        lines.polyline(&scene.path, [0.95, 0.95, 0.95, 1.0]);
        for s in &scene.segments {
            lines.segment(s.a, s.b, s.color);
        }
        let shells = self.shells.prepare(ctx, &scene.shells, scene.shell_wireframe, &mut lines);
        let mut meshes = MeshBatch::default();
        for solid in &scene.solids {
            let (kind, local) = solid_transform(&solid.shape);
            meshes.push(kind, &(solid.pose.to_homogeneous() * local), solid.color);
        }
        // The vehicle and the arrows go over the translucent obstacles and shells (drawn after
        // them, depth-tested against the opaque world only), so the shells never tint or hide
        // what the pilot most needs to see.
        let mut overlay = MeshBatch::default();
        if let Some(vehicle) = &scene.vehicle {
            add_vehicle(&mut overlay, vehicle, pixel_size_m(camera, h, &vehicle.position));
        }
        for arrow in &scene.arrows {
            add_arrow(&mut overlay, arrow, pixel_size_m(camera, h, &arrow.origin));
        }
        let lines = self.lines.prepare(ctx, &lines);
        let points = self.points.prepare(ctx, &scene.points, scene.point_coloring, scene.point_size, scene.background);
        let voxels = self.voxels.prepare(ctx, &scene.voxels, scene.voxel_z_range_m);
        let meshes = self.meshes.prepare(ctx, &meshes, &camera.eye);
        let overlay = self.meshes.prepare(ctx, &overlay, &camera.eye);
        let text = self.text.prepare(ctx, &TextBatch::of(&scene.overlay));

        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        {
            let [r, g, b, a] = scene.background.map(f64::from);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target.color,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: target.depth,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &ctx.frame_bind_group, &[]);
            if let Some(l) = &lines {
                self.lines.draw(&mut pass, l);
            }
            if let Some(p) = &points {
                self.points.draw(&mut pass, p);
            }
            if let Some(v) = &voxels {
                self.voxels.draw(&mut pass, v);
            }
            self.meshes.draw_opaque(&mut pass, &meshes);
            self.meshes.draw_translucent(&mut pass, &meshes);
            if let Some(s) = &shells {
                self.shells.draw(&mut pass, s);
            }
            self.meshes.draw_opaque(&mut pass, &overlay);
            self.meshes.draw_translucent(&mut pass, &overlay);
            if let Some(t) = &text {
                self.text.draw(&mut pass, t);
            }
        }
        ctx.queue.submit([encoder.finish()]);
    }
}
