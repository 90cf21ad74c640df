//! Off-screen pictures: render a frame into a texture and read it back as an RGBA image.
//! Deterministic settings (no MSAA, no alpha-to-coverage), so CI can hold the pictures.

use crate::camera::Camera;
use crate::renderer::{Renderer, Target};
use crate::scene::SceneFrame;
use crate::{RenderContext, RenderError};

/// wgpu's row alignment for texture-to-buffer copies.
const ROW_ALIGN: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;

/// Renders `scene` from `camera` at `width` x `height` and returns the pixels (sRGB, RGBA8).
/// A zero-size request returns an empty image without touching the GPU.
pub fn render_to_image(
    ctx: &RenderContext,
    renderer: &Renderer,
    scene: &SceneFrame,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<image::RgbaImage, RenderError> {
    if width == 0 || height == 0 {
        return Ok(image::RgbaImage::new(width, height));
    }
    let texture = |label, format, usage| ctx.target_texture(label, format, width, height, usage);
    let color = texture(
        "offscreen color",
        ctx.color_format,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = texture("offscreen depth", ctx.depth_format, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let color_view = color.create_view(&Default::default());
    let depth_view = depth.create_view(&Default::default());
    renderer.draw(ctx, scene, camera, &Target { color: &color_view, depth: &depth_view, width, height });

    read_texture(ctx, &color, width, height)
}

/// Reads a `width` x `height` colour texture (with `COPY_SRC` usage) back as RGBA8, swapping
/// channels for BGRA formats, so a window's frame can be saved as well as an off-screen one.
pub fn read_texture(
    ctx: &RenderContext,
    texture: &wgpu::Texture,
    width: u32,
    height: u32,
) -> Result<image::RgbaImage, RenderError> {
    let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
    let mut pixels = Vec::with_capacity((width * height * 4) as usize);
    let row = width * 4;
    let padded = row.div_ceil(ROW_ALIGN) * ROW_ALIGN;
    let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: u64::from(padded) * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(height),
            },
        },
        size,
    );
    ctx.queue.submit([encoder.finish()]);
    let slice = readback.slice(..);
    // One answer comes back: a channel of one.
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    slice.map_async(wgpu::MapMode::Read, move |r| {
        // The receiver waits below; if it is gone the readback has already failed.
        tx.send(r).ok();
    });
    ctx.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
    rx.recv().map_err(|e| RenderError::Readback(e.to_string()))?.map_err(|e| RenderError::Readback(e.to_string()))?;
    let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
    for r in 0..height as usize {
        let start = r * padded as usize;
        pixels.extend_from_slice(&data[start..start + row as usize]);
    }
    drop(data);
    readback.unmap();
    if matches!(texture.format(), wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb) {
        for px in pixels.chunks_exact_mut(4) {
            px.swap(0, 2);
        }
    }
    image::RgbaImage::from_raw(width, height, pixels).ok_or_else(|| RenderError::Readback("short image".into()))
}
