//! The uniforms every primitive reads from bind group 0: the camera and the viewport.

use bytemuck::{Pod, Zeroable};

/// Per-frame uniforms, shared by every pipeline (group 0, binding 0).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct FrameUniforms {
    /// `clip_from_world`, column-major.
    pub clip_from_world: [[f32; 4]; 4],
    /// Camera position in world, w = 1.
    pub camera_position: [f32; 4],
    /// Viewport width, height in pixels, and their reciprocals.
    pub viewport: [f32; 4],
    /// x: time in seconds (for fading by age), y: point size in pixels, z: 1 when point size
    /// is in metres, w: unused.
    pub params: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 112);

/// The WGSL every shader is compiled with in front: the frame uniforms (mirroring
/// [`FrameUniforms`]) and shared helpers.
pub const PRELUDE_WGSL: &str = include_str!("shaders/prelude.wgsl");
