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

fn turbo(t: f32) -> vec3<f32> {
    let x = clamp(t, 0.0, 1.0);
    let r = 0.13572 + x * (4.6154 + x * (-42.6603 + x * (132.1311 + x * (-152.9424 + x * 59.2864))));
    let g = 0.09140 + x * (2.1942 + x * (4.8430 + x * (-14.1850 + x * (4.2773 + x * 2.8296))));
    let b = 0.10667 + x * (12.6419 + x * (-60.5820 + x * (110.3628 + x * (-89.9031 + x * 27.3482))));
    return clamp(vec3<f32>(r, g, b), vec3<f32>(0.0), vec3<f32>(1.0));
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let world = v.voxel.xyz + v.position * (0.5 * v.voxel.w);
    out.clip = frame.clip_from_world * vec4<f32>(world, 1.0);
    if !all(v.voxel == v.voxel) {
        out.clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    let t = (v.voxel.z - range.z.x) / max(range.z.y - range.z.x, 1e-6);
    let light = normalize(vec3<f32>(0.4, 0.3, 0.85));
    out.color = turbo(t) * (0.45 + 0.55 * abs(dot(v.normal, light)));
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(v.color, 1.0);
}
