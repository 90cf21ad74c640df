//! SEPF shells: each SEPF's four halves tessellated on the CPU from the assist's geometry
//! (semi-axes, exponent, frame), drawn translucent with depth testing and no depth writes,
//! outer shells first, then the inner (forbidden) ones, which are more opaque and warmer so the
//! region the vehicle must keep clear stands out. Optional wireframe outlines go to the lines.

use bytemuck::{Pod, Zeroable};
use nalgebra::{Point3, Vector3};

use crate::geometry;
use crate::lines::LineBatch;
use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::{HalfShell, Rgba, ShellGeometry, ShellKind};
use crate::RenderContext;

/// A shell vertex. 40 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
struct ShellVertex {
    position: [f32; 3],
    normal: [f32; 3],
    color: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<ShellVertex>() == 40);

const SLICES: usize = 32;
const STACKS: usize = 12;

/// Colours by role: outer light and faint, inner saturated and denser.
pub fn shell_colors(kind: ShellKind) -> (Rgba, Rgba) {
    match kind {
        ShellKind::Command => ([1.0, 0.55, 0.55, 0.12], [0.95, 0.15, 0.1, 0.35]),
        ShellKind::Motion => ([0.55, 0.7, 1.0, 0.12], [0.2, 0.35, 1.0, 0.35]),
        ShellKind::Moving => ([1.0, 0.8, 0.4, 0.12], [1.0, 0.55, 0.0, 0.35]),
    }
}

fn finite_shell(s: &ShellGeometry) -> bool {
    s.center.iter().chain(s.world_from_local.iter()).all(|v| v.is_finite())
}

fn half(out: &mut Vec<ShellVertex>, s: &ShellGeometry, h: &HalfShell, front: bool, color: Rgba) {
    for m in geometry::super_ellipsoid_half(h.a_m, h.b_m, h.c_m, h.n, front, SLICES, STACKS) {
        let p = s.center
            + s.world_from_local * Vector3::new(m.position[0] as f64, m.position[1] as f64, m.position[2] as f64);
        let n = s.world_from_local * Vector3::new(m.normal[0] as f64, m.normal[1] as f64, m.normal[2] as f64);
        out.push(ShellVertex {
            position: [p.x as f32, p.y as f32, p.z as f32],
            normal: [n.x as f32, n.y as f32, n.z as f32],
            color,
        });
    }
}

/// Outline of one half: its rim and four meridians.
fn outline(lines: &mut LineBatch, s: &ShellGeometry, h: &HalfShell, front: bool, color: Rgba) {
    if ![h.a_m, h.b_m, h.c_m, h.n].iter().all(|x| x.is_finite() && *x > 0.0) {
        return;
    }
    let sign = if front { 1.0 } else { -1.0 };
    let world = |u: Vector3<f64>| -> Point3<f64> {
        s.center + s.world_from_local * geometry::super_ellipsoid_point(h.a_m, h.b_m, h.c_m, h.n, &u)
    };
    let tau = std::f64::consts::TAU;
    let rim: Vec<Point3<f64>> =
        (0..=48).map(|i| tau * i as f64 / 48.0).map(|t| world(Vector3::new(0.0, t.cos(), t.sin()))).collect();
    lines.polyline(&rim, color);
    for k in 0..4 {
        let t = tau * k as f64 / 4.0;
        let meridian: Vec<Point3<f64>> = (0..=STACKS)
            .map(|j| std::f64::consts::FRAC_PI_2 * j as f64 / STACKS as f64)
            .map(|phi| world(Vector3::new(sign * phi.cos(), phi.sin() * t.cos(), phi.sin() * t.sin())))
            .collect();
        lines.polyline(&meridian, color);
    }
}

/// The shell pipeline.
pub struct ShellRenderer {
    pipeline: wgpu::RenderPipeline,
}

impl ShellRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/shells.wgsl");

    /// Builds the pipeline.
    pub fn new(ctx: &RenderContext) -> Self {
        let module = ctx.shader("shells", Self::WGSL);
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<ShellVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "shells",
                module: &module,
                buffers: &[Some(layout)],
                groups: &[],
                topology: wgpu::PrimitiveTopology::TriangleList,
                blending: Blending::Translucent,
                cull: None,
            },
        );
        Self { pipeline }
    }

    /// Tessellates and uploads the shells (outer first, then inner); adds outlines to `lines`
    /// when `wireframe`. Shells with non-finite frames are skipped.
    pub fn prepare(
        &self,
        ctx: &RenderContext,
        shells: &[ShellGeometry],
        wireframe: bool,
        lines: &mut LineBatch,
    ) -> Option<(wgpu::Buffer, u32)> {
        let mut vertices = Vec::new();
        let shells: Vec<&ShellGeometry> = shells.iter().filter(|s| finite_shell(s)).collect();
        for s in &shells {
            let (outer, _) = shell_colors(s.kind);
            half(&mut vertices, s, &s.outer_front, true, outer);
            half(&mut vertices, s, &s.outer_back, false, outer);
        }
        for s in &shells {
            let (outer, inner) = shell_colors(s.kind);
            half(&mut vertices, s, &s.inner_front, true, inner);
            half(&mut vertices, s, &s.inner_back, false, inner);
            if wireframe {
                let (o, i) = ([outer[0], outer[1], outer[2], 1.0], [inner[0], inner[1], inner[2], 1.0]);
                outline(lines, s, &s.outer_front, true, o);
                outline(lines, s, &s.outer_back, false, o);
                outline(lines, s, &s.inner_front, true, i);
                outline(lines, s, &s.inner_back, false, i);
            }
        }
        let buffer = pipeline::buffer(ctx, "shells", bytemuck::cast_slice(&vertices), wgpu::BufferUsages::VERTEX)?;
        Some((buffer, vertices.len() as u32))
    }

    /// Draws uploaded shells.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &(wgpu::Buffer, u32)) {
        pass.set_pipeline(&self.pipeline);
        pass.set_vertex_buffer(0, prepared.0.slice(..));
        pass.draw(0..prepared.1, 0..1);
    }
}
