//! Lines: the ground grid and axes, the flown path and wireframes, as one line list per frame.
//! A vertex is a position and a packed RGBA8 colour: 16 bytes.

use bytemuck::{Pod, Zeroable};
use nalgebra::Point3;

use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::{rgba8, Grid, Rgba};
use crate::RenderContext;

/// One line vertex.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LineVertex {
    /// World position.
    pub position: [f32; 3],
    /// RGBA8, unorm.
    pub color: [u8; 4],
}

const _: () = assert!(std::mem::size_of::<LineVertex>() == 16);

/// Segments collected for one frame.
#[derive(Debug, Default, Clone)]
pub struct LineBatch {
    vertices: Vec<LineVertex>,
}

impl LineBatch {
    /// Adds a segment; non-finite endpoints are dropped.
    pub fn segment(&mut self, a: Point3<f64>, b: Point3<f64>, color: Rgba) {
        if !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
            return;
        }
        let c = rgba8(color);
        for p in [a, b] {
            self.vertices.push(LineVertex { position: [p.x as f32, p.y as f32, p.z as f32], color: c });
        }
    }

    /// Adds a polyline.
    pub fn polyline(&mut self, points: &[Point3<f64>], color: Rgba) {
        for w in points.windows(2) {
            self.segment(w[0], w[1], color);
        }
    }

    /// Adds a ground grid with red x, green y and blue z axes at the origin.
    pub fn grid(&mut self, grid: &Grid) {
        let spacing = grid.spacing_m.max(1e-3);
        let n = (grid.half_extent_m / spacing).floor().clamp(0.0, 1000.0) as i32;
        let h = n as f64 * spacing;
        for i in -n..=n {
            let t = i as f64 * spacing;
            let c = if i % 5 == 0 { [0.16, 0.17, 0.2, 1.0] } else { [0.06, 0.065, 0.075, 1.0] };
            self.segment(Point3::new(t, -h, 0.0), Point3::new(t, h, 0.0), c);
            self.segment(Point3::new(-h, t, 0.0), Point3::new(h, t, 0.0), c);
        }
        let o = Point3::new(0.0, 0.0, 0.002);
        self.segment(o, Point3::new(1.0, 0.0, 0.002), [0.95, 0.2, 0.2, 1.0]);
        self.segment(o, Point3::new(0.0, 1.0, 0.002), [0.2, 0.9, 0.2, 1.0]);
        self.segment(o, Point3::new(0.0, 0.0, 1.0), [0.3, 0.4, 1.0, 1.0]);
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// True when there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }
}

/// The line pipeline.
pub struct LineRenderer {
    pipeline: wgpu::RenderPipeline,
}

impl LineRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/lines.wgsl");

    /// Builds the pipeline.
    pub fn new(ctx: &RenderContext) -> Self {
        let module = ctx.shader("lines", Self::WGSL);
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4];
        let layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "lines",
                module: &module,
                buffers: &[Some(layout)],
                groups: &[],
                topology: wgpu::PrimitiveTopology::LineList,
                blending: Blending::Opaque,
                cull: None,
            },
        );
        Self { pipeline }
    }

    /// Uploads a batch; `None` when it is empty.
    pub fn prepare(&self, ctx: &RenderContext, batch: &LineBatch) -> Option<(wgpu::Buffer, u32)> {
        let buffer = pipeline::buffer(ctx, "lines", bytemuck::cast_slice(&batch.vertices), wgpu::BufferUsages::VERTEX)?;
        Some((buffer, batch.vertices.len() as u32))
    }

    /// Draws an uploaded batch.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &(wgpu::Buffer, u32)) {
        pass.set_pipeline(&self.pipeline);
        pass.set_vertex_buffer(0, prepared.0.slice(..));
        pass.draw(0..prepared.1, 0..1);
    }
}
