// Points: one quad per point generated from the vertex index (six vertices a point, no
// instancing), read from a storage buffer of vec4 (xyz position, w value).

struct Style {
    color: vec4<f32>,
    background: vec4<f32>,
    // x: z_min, y: z_max, z: decay seconds, w: size (pixels or metres)
    params: vec4<f32>,
    // x: 0 flat, 1 height, 2 age; y: 1 when size is in metres
    mode: vec4<u32>,
};

@group(1) @binding(0) var<uniform> style: Style;
@group(1) @binding(1) var<storage, read> points: array<vec4<f32>>;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
    @location(1) corner: vec2<f32>,
};

const CORNERS = array<vec2<f32>, 6>(
    vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
    vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
);

@vertex
fn vs_main(@builtin(vertex_index) vertex: u32) -> VertexOut {
    var out: VertexOut;
    let p = points[vertex / 6u];
    let corner = CORNERS[vertex % 6u];
    out.corner = corner;
    var clip = frame.clip_from_world * vec4<f32>(p.xyz, 1.0);
    var color = style.color;
    var keep = all(p == p);
    if style.mode.x == 1u {
        let t = (p.z - style.params.x) / max(style.params.y - style.params.x, 1e-6);
        color = vec4<f32>(turbo(t), 1.0);
    } else if style.mode.x == 2u {
        let age = frame.params.x - p.w;
        let fade = 1.0 - age / max(style.params.z, 1e-6);
        keep = keep && fade > 0.0 && age >= 0.0;
        color = vec4<f32>(mix(style.background.rgb, style.color.rgb, clamp(fade, 0.0, 1.0)), 1.0);
    }
    // Diameter in pixels: fixed, or metres through the projection's focal length (params.w).
    var size_px = style.params.w;
    if style.mode.y == 1u {
        size_px = style.params.w * frame.params.w * 0.5 * frame.viewport.y / max(clip.w, 1e-6);
    }
    clip = vec4<f32>(clip.xy + corner * size_px * frame.viewport.zw * clip.w, clip.zw);
    if !keep || clip.w <= 0.0 {
        // Outside the clip volume: the quad is dropped.
        clip = vec4<f32>(0.0, 0.0, -2.0, 1.0);
    }
    out.clip = clip;
    out.color = color;
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    if dot(v.corner, v.corner) > 1.0 {
        discard;
    }
    return v.color;
}
