// Points: one instance per point (a vec4 vertex attribute: xyz position, w value), its
// screen-facing quad's six corners from the vertex index.

struct Style {
    color: vec4<f32>,
    background: vec4<f32>,
    // x: z_min, y: z_max, z: decay seconds, w: size (pixels or metres)
    params: vec4<f32>,
    // x: 0 flat, 1 height, 2 age; y: 1 when size is in metres
    mode: vec4<u32>,
};

@group(1) @binding(0) var<uniform> style: Style;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
    @location(1) corner: vec2<f32>,
};

// The quad's corners, triangles (0, 1, 2) and (0, 2, 3) of the square (-1,-1) (1,-1) (1,1)
// (-1,1), by arithmetic on the vertex index: a dynamically indexed constant array becomes a
// local array, which lavapipe's vertex shaders leak memory for on every draw (measured).
fn corner_of(k: u32) -> vec2<f32> {
    let right = k == 1u || k == 2u || k == 4u;
    let top = k == 2u || k == 4u || k == 5u;
    return vec2<f32>(select(-1.0, 1.0, right), select(-1.0, 1.0, top));
}

// Branch-free on purpose: on lavapipe a vertex shader with an `if` on a uniform leaked about
// 150-330 kB of the process's memory every draw (measured: flat with `select`, growing with
// `if`), so every choice below is a `select`.
@vertex
fn vs_main(@builtin(vertex_index) vertex: u32, @location(0) p: vec4<f32>) -> VertexOut {
    var out: VertexOut;
    let corner = corner_of(vertex % 6u);
    out.corner = corner;
    let clip = frame.clip_from_world * vec4<f32>(p.xyz, 1.0);
    // Height: the turbo colormap over [z_min, z_max].
    let t = (p.z - style.params.x) / max(style.params.y - style.params.x, 1e-6);
    let by_height = vec4<f32>(turbo(t), 1.0);
    // Age: fading from the colour to the background over the decay time.
    let age = frame.params.x - p.w;
    let fade = 1.0 - age / max(style.params.z, 1e-6);
    let by_age = vec4<f32>(mix(style.background.rgb, style.color.rgb, clamp(fade, 0.0, 1.0)), 1.0);
    let mode = style.mode.x;
    out.color = select(select(style.color, by_height, mode == 1u), by_age, mode == 2u);
    let aged_out = mode == 2u && !(fade > 0.0 && age >= 0.0);
    let keep = all(p == p) && !aged_out && clip.w > 0.0;
    // Diameter in pixels: fixed, or metres through the projection's focal length (params.w).
    let metres_px = style.params.w * frame.params.w * 0.5 * frame.viewport.y / max(clip.w, 1e-6);
    let size_px = select(style.params.w, metres_px, style.mode.y == 1u);
    let placed = vec4<f32>(clip.xy + corner * size_px * frame.viewport.zw * clip.w, clip.zw);
    // A dropped point's quad lies outside the clip volume.
    out.clip = select(vec4<f32>(0.0, 0.0, -2.0, 1.0), placed, keep);
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    if dot(v.corner, v.corner) > 1.0 {
        discard;
    }
    return v.color;
}
