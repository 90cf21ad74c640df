//! Text and flat panels drawn over the picture in pixels (a legend, labels), after everything
//! else and without depth, so nothing in the 3-D view covers them.
//!
//! The glyphs come from DejaVu Sans (`assets/fonts/`, built in), rasterised once by `fontdue`
//! at [`ATLAS_PX`] into one single-channel atlas with a small white block for solid panels.
//! Each [`Overlay`] item becomes screen-space quads: a glyph's coverage times its colour's alpha
//! is blended over the picture, and text is scaled from the atlas size with linear filtering
//! (crisp from about 10 px to the atlas size). A vertex is a pixel position, an atlas
//! coordinate and a packed RGBA8 colour: 20 bytes.

use std::collections::HashMap;
use std::sync::OnceLock;

use bytemuck::{Pod, Zeroable};

use crate::pipeline::{self, Blending, PipelineSpec};
use crate::scene::{rgba8, Overlay, Rgba};
use crate::RenderContext;

/// The font, DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVuSans-LICENSE.txt`): the
/// console's egui text uses the same file.
pub const DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Line height the glyphs are rasterised at, pixels.
pub const ATLAS_PX: f32 = 32.0;

/// Characters in the atlas besides printable ASCII; any other is drawn as `?`.
const EXTRA_CHARS: &str = "²³°·μ≠≤≥–→";

/// Width of the atlas, pixels (its height follows from the glyphs).
const ATLAS_WIDTH: usize = 512;

/// One glyph's place in the atlas and its metrics at [`ATLAS_PX`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Glyph {
    /// Top-left corner in the atlas, pixels.
    at: [usize; 2],
    /// Bitmap size, pixels.
    size: [usize; 2],
    /// Left bearing and the bitmap's bottom above the baseline, pixels.
    offset: [f32; 2],
    /// Pen advance, pixels.
    advance: f32,
}

/// The rasterised glyphs: what the GPU samples, and the metrics for laying text out.
#[derive(Debug)]
pub struct Atlas {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
    glyphs: HashMap<char, Glyph>,
    /// Baseline below the line's top, for a line [`ATLAS_PX`] tall.
    ascent: f32,
}

/// The white block's top-left corner and size: solid panels sample its middle.
const WHITE: [usize; 2] = [0, 0];
const WHITE_SIZE: usize = 4;

impl Atlas {
    fn build() -> Self {
        // The built-in font is a fixed, known file: it parses.
        let font = fontdue::Font::from_bytes(DEJAVU_SANS, fontdue::FontSettings::default())
            .unwrap_or_else(|e| unreachable!("the built-in DejaVu Sans parses: {e}"));
        let metrics = font.horizontal_line_metrics(ATLAS_PX);
        let (ascent, descent) = metrics.map_or((ATLAS_PX * 0.76, ATLAS_PX * -0.24), |m| (m.ascent, m.descent));
        let line = ascent - descent;
        // Rasterise at the size that makes one line ATLAS_PX tall.
        let px = ATLAS_PX * ATLAS_PX / line;
        let chars: Vec<char> = (' '..='~').chain(EXTRA_CHARS.chars()).collect();
        let mut bitmaps = Vec::with_capacity(chars.len());
        for &c in &chars {
            bitmaps.push((c, font.rasterize(c, px)));
        }
        // Shelf packing, one pixel apart so linear filtering never bleeds between glyphs.
        let (mut x, mut y, mut shelf) = (WHITE_SIZE + 1, 0usize, WHITE_SIZE);
        let mut glyphs = HashMap::with_capacity(chars.len());
        let mut places = Vec::with_capacity(chars.len());
        for (c, (m, _)) in &bitmaps {
            if x + m.width + 1 > ATLAS_WIDTH {
                (x, y, shelf) = (0, y + shelf + 1, 0);
            }
            let glyph = Glyph {
                at: [x, y],
                size: [m.width, m.height],
                offset: [m.xmin as f32, m.ymin as f32],
                advance: m.advance_width,
            };
            glyphs.insert(*c, glyph);
            places.push(glyph);
            x += m.width + 1;
            shelf = shelf.max(m.height);
        }
        let height = (y + shelf + 1).next_power_of_two();
        let mut pixels = vec![0u8; ATLAS_WIDTH * height];
        for row in 0..WHITE_SIZE {
            let start = (WHITE[1] + row) * ATLAS_WIDTH + WHITE[0];
            pixels[start..start + WHITE_SIZE].fill(255);
        }
        for ((_, (_, bitmap)), g) in bitmaps.iter().zip(&places) {
            for row in 0..g.size[1] {
                let src = &bitmap[row * g.size[0]..(row + 1) * g.size[0]];
                let start = (g.at[1] + row) * ATLAS_WIDTH + g.at[0];
                pixels[start..start + g.size[0]].copy_from_slice(src);
            }
        }
        Self { width: ATLAS_WIDTH, height, pixels, glyphs, ascent: ascent * ATLAS_PX / line }
    }

    /// The glyph drawn for `c`.
    fn glyph(&self, c: char) -> Option<&Glyph> {
        self.glyphs.get(&c).or_else(|| self.glyphs.get(&'?'))
    }

    /// The atlas's size in pixels.
    pub fn size(&self) -> [usize; 2] {
        [self.width, self.height]
    }

    /// Coverage of one atlas pixel, 0 to 255.
    pub fn coverage(&self, x: usize, y: usize) -> u8 {
        self.pixels.get(y * self.width + x).copied().unwrap_or(0)
    }
}

/// The atlas, built on first use.
pub fn atlas() -> &'static Atlas {
    static ATLAS: OnceLock<Atlas> = OnceLock::new();
    ATLAS.get_or_init(Atlas::build)
}

/// The width of `text` drawn `height_px` tall, pixels: for laying out panels around it.
pub fn text_width_px(text: &str, height_px: f32) -> f32 {
    let atlas = atlas();
    let scale = height_px / ATLAS_PX;
    text.chars().filter_map(|c| atlas.glyph(c)).map(|g| g.advance * scale).sum()
}

/// One overlay vertex.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct TextVertex {
    /// Pixels from the target's top-left corner.
    pub position_px: [f32; 2],
    /// Atlas coordinate, 0 to 1.
    pub uv: [f32; 2],
    /// RGBA8, unorm.
    pub color: [u8; 4],
}

const _: () = assert!(std::mem::size_of::<TextVertex>() == 20);

/// Overlay quads collected for one frame, two triangles each.
#[derive(Debug, Default, Clone)]
pub struct TextBatch {
    vertices: Vec<TextVertex>,
}

impl TextBatch {
    /// The quads of `items`, in order (later items over earlier ones).
    pub fn of(items: &[Overlay]) -> Self {
        let mut batch = Self::default();
        for item in items {
            match item {
                Overlay::Panel { min_px, size_px, color } => batch.panel(*min_px, *size_px, *color),
                Overlay::Text { at_px, text, height_px, color } => batch.text(*at_px, text, *height_px, *color),
            }
        }
        batch
    }

    fn quad(&mut self, min: [f32; 2], max: [f32; 2], uv_min: [f32; 2], uv_max: [f32; 2], color: Rgba) {
        if !(min.iter().chain(&max).all(|v| v.is_finite()) && max[0] > min[0] && max[1] > min[1]) {
            return;
        }
        let c = rgba8(color);
        let v = |x: usize, y: usize| TextVertex {
            position_px: [[min[0], max[0]][x], [min[1], max[1]][y]],
            uv: [[uv_min[0], uv_max[0]][x], [uv_min[1], uv_max[1]][y]],
            color: c,
        };
        self.vertices.extend([v(0, 0), v(1, 0), v(1, 1), v(0, 0), v(1, 1), v(0, 1)]);
    }

    /// A solid rectangle.
    pub fn panel(&mut self, min_px: [f32; 2], size_px: [f32; 2], color: Rgba) {
        let atlas = atlas();
        let centre = [
            (WHITE[0] as f32 + 0.5 * WHITE_SIZE as f32) / atlas.width as f32,
            (WHITE[1] as f32 + 0.5 * WHITE_SIZE as f32) / atlas.height as f32,
        ];
        let max = [min_px[0] + size_px[0], min_px[1] + size_px[1]];
        self.quad(min_px, max, centre, centre, color);
    }

    /// One line of text with its top-left corner at `at_px`, `height_px` tall.
    pub fn text(&mut self, at_px: [f32; 2], text: &str, height_px: f32, color: Rgba) {
        let atlas = atlas();
        if !(height_px.is_finite() && height_px > 0.0) {
            return;
        }
        let scale = height_px / ATLAS_PX;
        let baseline = at_px[1] + atlas.ascent * scale;
        let mut pen = at_px[0];
        let (w, h) = (atlas.width as f32, atlas.height as f32);
        for c in text.chars() {
            let Some(g) = atlas.glyph(c) else { continue };
            let (gw, gh) = (g.size[0] as f32, g.size[1] as f32);
            let min = [pen + g.offset[0] * scale, baseline - (g.offset[1] + gh) * scale];
            let max = [min[0] + gw * scale, min[1] + gh * scale];
            let uv_min = [g.at[0] as f32 / w, g.at[1] as f32 / h];
            let uv_max = [(g.at[0] as f32 + gw) / w, (g.at[1] as f32 + gh) / h];
            self.quad(min, max, uv_min, uv_max, color);
            pen += g.advance * scale;
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// True when there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }
}

/// The overlay pipeline and the atlas on the GPU.
pub struct TextRenderer {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
}

impl TextRenderer {
    /// The WGSL source.
    pub const WGSL: &'static str = include_str!("shaders/text.wgsl");

    /// Builds the pipeline and uploads the atlas.
    pub fn new(ctx: &RenderContext) -> Self {
        let atlas = atlas();
        let size = wgpu::Extent3d { width: atlas.width as u32, height: atlas.height as u32, depth_or_array_layers: 1 };
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("text atlas"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &atlas.pixels,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(atlas.width as u32),
                rows_per_image: Some(atlas.height as u32),
            },
            size,
        );
        let view = texture.create_view(&Default::default());
        let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("text atlas"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let layout = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("text atlas"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("text atlas"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&view) },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&sampler) },
            ],
        });
        let module = ctx.shader("text", Self::WGSL);
        let attributes = wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Unorm8x4];
        let buffer = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<TextVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let pipeline = pipeline::build(
            ctx,
            &PipelineSpec {
                label: "text",
                module: &module,
                buffers: &[Some(buffer)],
                groups: &[&layout],
                topology: wgpu::PrimitiveTopology::TriangleList,
                blending: Blending::Translucent,
                cull: None,
            },
        );
        Self { pipeline, bind_group }
    }

    /// Uploads a batch; `None` when it is empty.
    pub fn prepare(&self, ctx: &RenderContext, batch: &TextBatch) -> Option<(wgpu::Buffer, u32)> {
        let buffer = pipeline::buffer(ctx, "text", bytemuck::cast_slice(&batch.vertices), wgpu::BufferUsages::VERTEX)?;
        Some((buffer, batch.vertices.len() as u32))
    }

    /// Draws an uploaded batch.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, prepared: &(wgpu::Buffer, u32)) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(1, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, prepared.0.slice(..));
        pass.draw(0..prepared.1, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_atlas_holds_every_character_with_ink_and_the_white_block() {
        let atlas = atlas();
        for c in ('!'..='~').chain(EXTRA_CHARS.chars()) {
            let g = atlas.glyphs[&c];
            let ink: u32 = (0..g.size[1])
                .flat_map(|y| (0..g.size[0]).map(move |x| (x, y)))
                .map(|(x, y)| u32::from(atlas.coverage(g.at[0] + x, g.at[1] + y)))
                .sum();
            assert!(ink > 0, "{c:?} has no ink");
        }
        assert_eq!(atlas.coverage(1, 1), 255);
        assert!(atlas.size()[1] <= 512, "{:?}", atlas.size());
    }

    #[test]
    fn text_is_laid_out_left_to_right_at_its_height() {
        let mut batch = TextBatch::default();
        batch.text([10.0, 20.0], "V_ref", 16.0, [1.0; 4]);
        assert_eq!(batch.len(), 5 * 6, "one quad per glyph");
        let xs: Vec<f32> = batch.vertices.chunks(6).map(|q| q[0].position_px[0]).collect();
        assert!(xs.windows(2).all(|w| w[1] > w[0]), "{xs:?}");
        let (top, bottom) = batch
            .vertices
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(v.position_px[1]), hi.max(v.position_px[1])));
        assert!(top >= 19.0 && bottom <= 37.0, "within the line: {top}..{bottom}");
        let width = text_width_px("V_ref", 16.0);
        assert!(width > 30.0 && width < 60.0, "{width}");
        assert!((text_width_px("V_ref", 32.0) - 2.0 * width).abs() < 1e-3, "width scales with height");
        assert!(
            TextBatch::of(&[Overlay::Text { at_px: [0.0; 2], text: " ".into(), height_px: 16.0, color: [1.0; 4] }])
                .is_empty(),
            "a space draws nothing"
        );
    }
}
