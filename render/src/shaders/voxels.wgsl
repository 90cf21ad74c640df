// Occupancy voxels: instanced cubes (centre, edge) coloured by height with the turbo map.

struct Range {
    // x: z_min, y: z_max
    z: vec4<f32>,
};
@group(1) @binding(0) var<uniform> range: Range;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) voxel: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec3<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let world = v.voxel.xyz + v.position * (0.5 * v.voxel.w);
    // A NaN voxel's cube lies outside the clip volume. A `select`, not an `if`: lavapipe leaks
    // memory on every draw of a vertex shader that branches (see points.wgsl).
    let clip = frame.clip_from_world * vec4<f32>(world, 1.0);
    out.clip = select(vec4<f32>(0.0, 0.0, -2.0, 1.0), clip, all(v.voxel == v.voxel));
    let t = (v.voxel.z - range.z.x) / max(range.z.y - range.z.x, 1e-6);
    out.color = turbo(t) * (0.45 + 0.55 * abs(dot(v.normal, LIGHT)));
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(v.color, 1.0);
}
