//! Instanced unit meshes: the scene's obstacles (translucent), the vehicle model and the
//! arrows (opaque). Each instance carries its model matrix, normal matrix and colour; each mesh
//! kind is one draw call per blending mode. Outlines are enlarged instances drawn with their
//! front faces culled (an inverted hull): only the rim around the real mesh shows, a dark edge
//! that keeps an arrow readable against anything behind it, a shell of its own colour included.

use bytemuck::{Pod, Zeroable};
use nalgebra::{Matrix4, Point3};

use crate::geometry::{self, MeshVertex};
use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::Rgba;
use crate::RenderContext;

/// The unit shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshKind {
    /// `[-1, 1]^3`.
    Cube = 0,
    /// Radius 1.
    Sphere = 1,
    /// Radius 1, z in [-1, 1].
    Cylinder = 2,
    /// Base radius 1 at z = 0, apex at z = 1.
    Cone = 3,
}

const KINDS: usize = 4;

/// One instance. 128 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MeshInstance {
    model: [[f32; 4]; 4],
    normal: [[f32; 4]; 3],
    color: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<MeshInstance>() == 128);

impl MeshInstance {
    /// An instance with `world_from_unit` (any invertible affine map) and a colour.
    pub fn new(world_from_unit: &Matrix4<f64>, color: Rgba) -> Option<Self> {
        let linear = world_from_unit.fixed_view::<3, 3>(0, 0).into_owned();
        let normal = linear.try_inverse()?.transpose();
        if !world_from_unit.iter().all(|v| v.is_finite()) {
            return None;
        }
        let m = world_from_unit.cast::<f32>();
        let n = normal.cast::<f32>();
        Some(Self { model: m.into(), normal: [0, 1, 2].map(|c| [n[(0, c)], n[(1, c)], n[(2, c)], 0.0]), color })
    }

    /// Where the instance sits, for sorting translucent ones.
    fn origin(&self) -> Point3<f64> {
        Point3::new(self.model[3][0] as f64, self.model[3][1] as f64, self.model[3][2] as f64)
    }
}

/// Instances collected for one frame.
#[derive(Debug, Default, Clone)]
pub struct MeshBatch {
    opaque: [Vec<MeshInstance>; KINDS],
    outlines: [Vec<MeshInstance>; KINDS],
    translucent: Vec<(MeshKind, MeshInstance)>,
}

impl MeshBatch {
    /// Adds an instance; translucent when its alpha is below 1. Singular or non-finite
    /// transforms are dropped.
    pub fn push(&mut self, kind: MeshKind, world_from_unit: &Matrix4<f64>, color: Rgba) {
        let Some(instance) = MeshInstance::new(world_from_unit, color) else { return };
        if color[3] < 1.0 {
            self.translucent.push((kind, instance));
        } else {
            self.opaque[kind as usize].push(instance);
        }
    }

    /// Adds an outline: `world_from_unit` should enlarge the outlined instance by the edge's
    /// width; only its rim shows (see the module's doc).
    pub fn push_outline(&mut self, kind: MeshKind, world_from_unit: &Matrix4<f64>, color: Rgba) {
        if let Some(instance) = MeshInstance::new(world_from_unit, color) {
            self.outlines[kind as usize].push(instance);
        }
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.opaque.iter().chain(&self.outlines).map(Vec::len).sum::<usize>() + self.translucent.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Uploaded instances: opaque per kind, then translucent runs in back-to-front order.
pub struct PreparedMeshes {
    opaque: Vec<(MeshKind, wgpu::Buffer, u32)>,
    outlines: Vec<(MeshKind, wgpu::Buffer, u32)>,
    translucent: Vec<(MeshKind, wgpu::Buffer, u32)>,
}

/// The mesh pipelines and unit meshes.
pub struct MeshRenderer {
    opaque: wgpu::RenderPipeline,
    outline: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    meshes: Vec<(wgpu::Buffer, u32)>,
}

impl MeshRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/mesh.wgsl");

    /// Builds the pipelines and uploads the unit meshes.
    pub fn new(ctx: &RenderContext) -> Self {
        let module = ctx.shader("mesh", Self::WGSL);
        let instance_attributes = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
            6 => Float32x4, 7 => Float32x4, 8 => Float32x4, 9 => Float32x4
        ];
        let buffers = [
            Some(MeshVertex::layout()),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<MeshInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &instance_attributes,
            }),
        ];
        let build = |label, blending, cull| {
            pipeline::build(
                ctx,
                &PipelineSpec {
                    label,
                    module: &module,
                    buffers: &buffers,
                    groups: &[],
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    blending,
                    cull,
                },
            )
        };
        let meshes = [geometry::cube(), geometry::sphere(24, 16), geometry::cylinder(24), geometry::cone(24)]
            .iter()
            .map(|m| {
                let buffer = pipeline::buffer(ctx, "unit mesh", bytemuck::cast_slice(m), wgpu::BufferUsages::VERTEX)
                    .expect("unit meshes are not empty");
                (buffer, m.len() as u32)
            })
            .collect();
        Self {
            opaque: build("mesh opaque", Blending::Opaque, Some(wgpu::Face::Back)),
            outline: build("mesh outline", Blending::Opaque, Some(wgpu::Face::Front)),
            translucent: build("mesh translucent", Blending::Translucent, None),
            meshes,
        }
    }

    /// Uploads a batch, sorting translucent instances back to front from `eye`.
    pub fn prepare(&self, ctx: &RenderContext, batch: &MeshBatch, eye: &Point3<f64>) -> PreparedMeshes {
        let upload = |instances: &[MeshInstance]| {
            pipeline::buffer(ctx, "mesh instances", bytemuck::cast_slice(instances), wgpu::BufferUsages::VERTEX)
                .map(|b| (b, instances.len() as u32))
        };
        let opaque = (0..KINDS).filter_map(|k| upload(&batch.opaque[k]).map(|(b, n)| (kind_of(k), b, n))).collect();
        let outlines = (0..KINDS).filter_map(|k| upload(&batch.outlines[k]).map(|(b, n)| (kind_of(k), b, n))).collect();
        let mut sorted = batch.translucent.clone();
        sorted.sort_by(|a, b| (b.1.origin() - eye).norm().total_cmp(&(a.1.origin() - eye).norm()));
        // Consecutive instances of one kind share a draw call; order across kinds is kept.
        let mut translucent = Vec::new();
        let mut start = 0;
        while start < sorted.len() {
            let kind = sorted[start].0;
            let end = sorted[start..].iter().position(|(k, _)| *k != kind).map_or(sorted.len(), |p| start + p);
            let run: Vec<MeshInstance> = sorted[start..end].iter().map(|(_, i)| *i).collect();
            if let Some((b, n)) = upload(&run) {
                translucent.push((kind, b, n));
            }
            start = end;
        }
        PreparedMeshes { opaque, outlines, translucent }
    }

    /// Draws the opaque instances and the outlines.
    pub fn draw_opaque(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &PreparedMeshes) {
        self.draw(pass, &self.opaque, &prepared.opaque);
        self.draw(pass, &self.outline, &prepared.outlines);
    }

    /// Draws the translucent instances.
    pub fn draw_translucent(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &PreparedMeshes) {
        self.draw(pass, &self.translucent, &prepared.translucent);
    }

    fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        runs: &[(MeshKind, wgpu::Buffer, u32)],
    ) {
        if runs.is_empty() {
            return;
        }
        pass.set_pipeline(pipeline);
        for (kind, instances, count) in runs {
            let (mesh, vertices) = &self.meshes[*kind as usize];
            pass.set_vertex_buffer(0, mesh.slice(..));
            pass.set_vertex_buffer(1, instances.slice(..));
            pass.draw(0..*vertices, 0..*count);
        }
    }
}

fn kind_of(k: usize) -> MeshKind {
    match k {
        0 => MeshKind::Cube,
        1 => MeshKind::Sphere,
        2 => MeshKind::Cylinder,
        _ => MeshKind::Cone,
    }
}
