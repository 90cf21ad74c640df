//! The point cloud: hundreds of thousands of points a frame, each 16 bytes, one instance a
//! point; the vertex shader builds a screen-facing quad per instance from the vertex index, so
//! a whole cloud is one draw call. The buffers are kept from frame to frame. Size in pixels or metres; colour flat, by height (a turbo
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

/// The point pipeline, and the buffers a cloud is uploaded into.
pub struct PointRenderer {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    upload: std::sync::Mutex<Option<Upload>>,
}

/// The instance and style buffers, kept from frame to frame and grown (to the next power of
/// two) only when a cloud does not fit. (Measured on lavapipe: the earlier pipeline, with no
/// vertex buffer and the points in a storage buffer, grew the process by about 150-330 kB
/// every frame it drew, whatever the cloud's size, even with buffers reused.)
struct Upload {
    instances: wgpu::Buffer,
    style: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// A cloud uploaded for one frame.
pub struct PreparedPoints {
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    count: u32,
}

/// The smallest instance buffer: 4096 points.
const MIN_INSTANCE_BYTES: u64 = 4096 * 16;

impl PointRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/points.wgsl");

    /// Builds the pipeline.
    pub fn new(ctx: &RenderContext) -> Self {
        let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("points"),
            entries: &[pipeline::buffer_entry(
                0,
                wgpu::ShaderStages::VERTEX_FRAGMENT,
                wgpu::BufferBindingType::Uniform,
            )],
        });
        let module = ctx.shader("points", Self::WGSL);
        let attributes = wgpu::vertex_attr_array![0 => Float32x4];
        let buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Point>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &attributes,
        })];
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "points",
                module: &module,
                buffers: &buffers,
                groups: &[&layout],
                topology: wgpu::PrimitiveTopology::TriangleList,
                blending: Blending::Opaque,
                cull: None,
            },
        );
        Self { pipeline, layout, upload: std::sync::Mutex::new(None) }
    }

    fn upload(&self, ctx: &RenderContext, bytes: u64) -> Upload {
        let buffer = |label, size, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let instances = buffer("points", bytes.next_power_of_two().max(MIN_INSTANCE_BYTES), wgpu::BufferUsages::VERTEX);
        let style = buffer("point style", std::mem::size_of::<Style>() as u64, wgpu::BufferUsages::UNIFORM);
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("points"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: style.as_entire_binding() }],
        });
        Upload { instances, style, bind_group }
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
        if points.is_empty() {
            return None;
        }
        let bytes: &[u8] = bytemuck::cast_slice(points);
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
        // A poisoned lock only means a panic elsewhere mid-upload; the buffers are still whole.
        let mut upload = self.upload.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if upload.as_ref().is_none_or(|u| u.instances.size() < bytes.len() as u64) {
            *upload = Some(self.upload(ctx, bytes.len() as u64));
        }
        let u = upload.as_ref()?;
        // Written before the next submission's commands, so this frame's draw sees this cloud.
        ctx.queue.write_buffer(&u.instances, 0, bytes);
        ctx.queue.write_buffer(&u.style, 0, bytemuck::bytes_of(&style));
        let (bind_group, instances) = (u.bind_group.clone(), u.instances.clone());
        Some(PreparedPoints { bind_group, instances, count: points.len() as u32 })
    }

    /// Draws an uploaded cloud in one call.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &PreparedPoints) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(1, &prepared.bind_group, &[]);
        pass.set_vertex_buffer(0, prepared.instances.slice(..u64::from(prepared.count) * 16));
        pass.draw(0..6, 0..prepared.count);
    }
}
