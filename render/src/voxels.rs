//! Occupancy voxels: the occupied cells of the map as instanced cubes, 16 bytes an instance
//! (centre, edge), coloured by height, one draw call for up to millions of voxels.

use crate::geometry::{self, MeshVertex};
use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::Voxel;
use crate::RenderContext;

/// The voxel pipeline and its unit cube.
pub struct VoxelRenderer {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    cube: (wgpu::Buffer, u32),
}

/// Voxels uploaded for one frame.
pub struct PreparedVoxels {
    instances: wgpu::Buffer,
    count: u32,
    bind_group: wgpu::BindGroup,
    _range: wgpu::Buffer,
}

impl VoxelRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/voxels.wgsl");

    /// Builds the pipeline.
    pub fn new(ctx: &RenderContext) -> Self {
        let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("voxel range"),
            entries: &[pipeline::buffer_entry(0, wgpu::ShaderStages::VERTEX, wgpu::BufferBindingType::Uniform)],
        });
        let module = ctx.shader("voxels", Self::WGSL);
        let instance_attributes = wgpu::vertex_attr_array![2 => Float32x4];
        let buffers = [
            Some(MeshVertex::layout()),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Voxel>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &instance_attributes,
            }),
        ];
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "voxels",
                module: &module,
                buffers: &buffers,
                groups: &[&layout],
                topology: wgpu::PrimitiveTopology::TriangleList,
                blending: Blending::Opaque,
                cull: Some(wgpu::Face::Back),
            },
        );
        let cube = geometry::cube();
        let buffer = pipeline::buffer(ctx, "voxel cube", bytemuck::cast_slice(&cube), wgpu::BufferUsages::VERTEX)
            .expect("the cube is not empty");
        Self { pipeline, layout, cube: (buffer, cube.len() as u32) }
    }

    /// Uploads voxels; `None` when there are none.
    pub fn prepare(&self, ctx: &RenderContext, voxels: &[Voxel], z_range_m: (f32, f32)) -> Option<PreparedVoxels> {
        let instances = pipeline::buffer(ctx, "voxels", bytemuck::cast_slice(voxels), wgpu::BufferUsages::VERTEX)?;
        let range = [z_range_m.0, z_range_m.1, 0.0, 0.0];
        let uniform = pipeline::buffer(ctx, "voxel range", bytemuck::cast_slice(&range), wgpu::BufferUsages::UNIFORM)?;
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("voxel range"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() }],
        });
        Some(PreparedVoxels { instances, count: voxels.len() as u32, bind_group, _range: uniform })
    }

    /// Draws uploaded voxels in one call.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &PreparedVoxels) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(1, &prepared.bind_group, &[]);
        pass.set_vertex_buffer(0, self.cube.0.slice(..));
        pass.set_vertex_buffer(1, prepared.instances.slice(..));
        pass.draw(0..self.cube.1, 0..prepared.count);
    }
}
