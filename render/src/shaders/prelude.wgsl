// Prepended to every shader: the frame uniforms of bind group 0 (mirrors `FrameUniforms` in
// frame.rs) and helpers shared by the primitives.

struct Frame {
    clip_from_world: mat4x4<f32>,
    camera_position: vec4<f32>,
    viewport: vec4<f32>,
    params: vec4<f32>,
};
@group(0) @binding(0) var<uniform> frame: Frame;

// The one light of the scene, from above and behind the default views.
const LIGHT = vec3<f32>(0.40562, 0.30421, 0.86194);

// A compact approximation of the turbo colormap, t in [0, 1].
fn turbo(t: f32) -> vec3<f32> {
    let x = clamp(t, 0.0, 1.0);
    let r = 0.13572 + x * (4.6154 + x * (-42.6603 + x * (132.1311 + x * (-152.9424 + x * 59.2864))));
    let g = 0.09140 + x * (2.1942 + x * (4.8430 + x * (-14.1850 + x * (4.2773 + x * 2.8296))));
    let b = 0.10667 + x * (12.6419 + x * (-60.5820 + x * (110.3628 + x * (-89.9031 + x * 27.3482))));
    return clamp(vec3<f32>(r, g, b), vec3<f32>(0.0), vec3<f32>(1.0));
}
