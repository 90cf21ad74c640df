//! The point cloud: hundreds of thousands of points a frame, each 16 bytes in a storage
//! buffer; the vertex shader builds a screen-facing quad per point from the vertex index, so a
//! whole cloud is one draw call. Size in pixels or metres; colour flat, by height (a turbo
//! colormap) or by age with a decay time, so the last scans fade out.

use bytemuck::{Pod, Zeroable};

use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::{Point, PointColoring, PointSize, Rgba};
use crate::RenderContext;

/// The style uniform (group 1, binding 0).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
struct Style {
    color: [f32; 4],
    background: [f32; 4],
    params: [f32; 4],
    mode: [u32; 4],
}

const _: () = assert!(std::mem::size_of::<Style>() == 64);

/// The point pipeline.
pub struct PointRenderer {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
}

/// A cloud uploaded for one frame.
pub struct PreparedPoints {
    bind_group: wgpu::BindGroup,
    count: u32,
    _buffers: [wgpu::Buffer; 2],
}

impl PointRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/points.wgsl");

    /// Builds the pipeline.
    pub fn new(ctx: &RenderContext) -> Self {
        let entry = |binding, ty| pipeline::buffer_entry(binding, wgpu::ShaderStages::VERTEX_FRAGMENT, ty);
        let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("points"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
            ],
        });
        let module = ctx.shader("points", Self::WGSL);
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "points",
                module: &module,
                buffers: &[],
                groups: &[&layout],
                topology: wgpu::PrimitiveTopology::TriangleList,
                blending: Blending::Opaque,
                cull: None,
            },
        );
        Self { pipeline, layout }
    }

    /// Uploads a cloud; `None` when it is empty.
    pub fn prepare(
        &self,
        ctx: &RenderContext,
        points: &[Point],
        coloring: PointColoring,
        size: PointSize,
        background: Rgba,
    ) -> Option<PreparedPoints> {
        let storage = pipeline::buffer(ctx, "points", bytemuck::cast_slice(points), wgpu::BufferUsages::STORAGE)?;
        let (mode, color, range) = match coloring {
            PointColoring::Flat(c) => (0, c, [0.0, 1.0, 1.0]),
            PointColoring::Height { z_min_m, z_max_m } => (1, [1.0; 4], [z_min_m, z_max_m, 1.0]),
            PointColoring::Age { color, decay_s } => (2, color, [0.0, 1.0, decay_s]),
        };
        let (size_value, metres) = match size {
            PointSize::Pixels(px) => (px.max(0.0), 0),
            PointSize::Metres(m) => (m.max(0.0), 1),
        };
        let style =
            Style { color, background, params: [range[0], range[1], range[2], size_value], mode: [mode, metres, 0, 0] };
        let uniform = pipeline::buffer(ctx, "point style", bytemuck::bytes_of(&style), wgpu::BufferUsages::UNIFORM)?;
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("points"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: storage.as_entire_binding() },
            ],
        });
        Some(PreparedPoints { bind_group, count: points.len() as u32, _buffers: [uniform, storage] })
    }

    /// Draws an uploaded cloud in one call.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &PreparedPoints) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(1, &prepared.bind_group, &[]);
        pass.draw(0..prepared.count * 6, 0..1);
    }
}
