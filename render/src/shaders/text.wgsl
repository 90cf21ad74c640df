// Text and panels over the picture: pixel-space quads sampling the glyph atlas's coverage.

struct VertexIn {
    @location(0) position_px: vec2<f32>,
    @location(1) uv: vec2<f32>,
    @location(2) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) color: vec4<f32>,
};

@group(1) @binding(0) var atlas: texture_2d<f32>;
@group(1) @binding(1) var atlas_sampler: sampler;

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    // Pixels from the top-left corner to clip space; depth 0 passes every depth test.
    let ndc = vec2<f32>(v.position_px.x * frame.viewport.z * 2.0 - 1.0, 1.0 - v.position_px.y * frame.viewport.w * 2.0);
    out.clip = vec4<f32>(ndc, 0.0, 1.0);
    out.uv = v.uv;
    out.color = v.color;
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    let coverage = textureSample(atlas, atlas_sampler, v.uv).r;
    return vec4<f32>(v.color.rgb, v.color.a * coverage);
}
