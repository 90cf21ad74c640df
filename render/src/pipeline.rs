//! The one way pipelines are built here, so every primitive agrees on formats, depth and
//! blending: opaque primitives write depth; translucent ones test it without writing.

use crate::RenderContext;

/// How a primitive's fragments combine with what is already drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blending {
    /// Replace, and write depth.
    Opaque,
    /// Premultiplied-free alpha blending, depth tested but not written.
    Translucent,
}

/// Everything that differs between primitives' pipelines.
pub struct PipelineSpec<'a> {
    /// Debug label.
    pub label: &'a str,
    /// Compiled WGSL (with the frame declaration).
    pub module: &'a wgpu::ShaderModule,
    /// Vertex buffer layouts.
    pub buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    /// Extra bind group layouts after group 0.
    pub groups: &'a [&'a wgpu::BindGroupLayout],
    /// Primitive topology.
    pub topology: wgpu::PrimitiveTopology,
    /// Blending and depth writes.
    pub blending: Blending,
    /// Back-face culling.
    pub cull: Option<wgpu::Face>,
}

/// Builds a pipeline with entry points `vs_main` and `fs_main`.
pub fn build(ctx: &RenderContext, spec: &PipelineSpec<'_>) -> wgpu::RenderPipeline {
    let layout = ctx.pipeline_layout(spec.label, spec.groups);
    let blend = match spec.blending {
        Blending::Opaque => None,
        Blending::Translucent => Some(wgpu::BlendState::ALPHA_BLENDING),
    };
    ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(spec.label),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: spec.module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: spec.buffers,
        },
        primitive: wgpu::PrimitiveState { topology: spec.topology, cull_mode: spec.cull, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: ctx.depth_format,
            depth_write_enabled: Some(spec.blending == Blending::Opaque),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        // Deterministic pictures: no MSAA, no alpha-to-coverage.
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: spec.module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: ctx.color_format,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A vertex buffer, or `None` when there is nothing to upload (wgpu rejects empty buffers).
pub fn buffer(ctx: &RenderContext, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> Option<wgpu::Buffer> {
    use wgpu::util::DeviceExt;
    (!bytes.is_empty()).then(|| {
        ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents: bytes, usage })
    })
}

/// A buffer binding (no dynamic offset, any size) for a bind group layout.
pub fn buffer_entry(
    binding: u32,
    visibility: wgpu::ShaderStages,
    ty: wgpu::BufferBindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    }
}
