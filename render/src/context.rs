//! The GPU context every primitive draws with: device, queue, target formats, and the frame
//! uniforms in bind group 0. Built headless (any adapter, lavapipe included) for off-screen
//! pictures and tests, or around a device the window already owns.

use wgpu::util::DeviceExt;

use crate::frame::{FrameUniforms, PRELUDE_WGSL};
use crate::RenderError;

/// Device, queue, formats and the shared frame uniforms.
#[derive(Debug)]
pub struct RenderContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Colour target format.
    pub color_format: wgpu::TextureFormat,
    /// Depth buffer format.
    pub depth_format: wgpu::TextureFormat,
    /// Layout of bind group 0.
    pub frame_layout: wgpu::BindGroupLayout,
    /// Bind group 0.
    pub frame_bind_group: wgpu::BindGroup,
    /// What the adapter says it is.
    pub adapter_info: wgpu::AdapterInfo,
    frame_buffer: wgpu::Buffer,
}

/// Colour format of off-screen pictures.
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth format of every pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

impl RenderContext {
    /// A context on the first adapter the system offers, for off-screen rendering.
    pub fn headless() -> Result<Self, RenderError> {
        // Vulkan, Metal or DX12 first (lavapipe counts); GL only when none of those answers.
        let adapter = [wgpu::Backends::PRIMARY, wgpu::Backends::GL]
            .into_iter()
            .map(|backends| {
                let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
                desc.backends = backends;
                let instance = wgpu::Instance::new(desc);
                pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    ..Default::default()
                }))
            })
            .try_fold(String::new(), |errors, found| match found {
                Ok(adapter) => Err(adapter),
                Err(e) => Ok(format!("{errors}{e}; ")),
            });
        let adapter = match adapter {
            Err(adapter) => adapter,
            Ok(errors) => return Err(RenderError::NoAdapter(errors.trim_end_matches("; ").to_owned())),
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("groundstation"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Self::new(device, queue, OFFSCREEN_FORMAT, adapter.get_info()))
    }

    /// A context around an existing device drawing into `color_format` targets.
    pub fn new(
        device: wgpu::Device,
        queue: wgpu::Queue,
        color_format: wgpu::TextureFormat,
        adapter_info: wgpu::AdapterInfo,
    ) -> Self {
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[crate::pipeline::buffer_entry(
                0,
                wgpu::ShaderStages::VERTEX_FRAGMENT,
                wgpu::BufferBindingType::Uniform,
            )],
        });
        let frame_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("frame"),
            contents: bytemuck::bytes_of(&FrameUniforms::zeroed()),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: frame_buffer.as_entire_binding() }],
        });
        Self {
            device,
            queue,
            color_format,
            depth_format: DEPTH_FORMAT,
            frame_layout,
            frame_bind_group,
            adapter_info,
            frame_buffer,
        }
    }

    /// A single-sample 2-D texture of `width` x `height`, for render targets.
    pub fn target_texture(
        &self,
        label: &str,
        format: wgpu::TextureFormat,
        width: u32,
        height: u32,
        usage: wgpu::TextureUsages,
    ) -> wgpu::Texture {
        self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    }

    /// Uploads this frame's uniforms.
    pub fn write_frame(&self, uniforms: &FrameUniforms) {
        self.queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(uniforms));
    }

    /// Compiles a primitive's WGSL with the shared prelude (frame uniforms, helpers) in front.
    pub fn shader(&self, label: &str, source: &str) -> wgpu::ShaderModule {
        self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(format!("{PRELUDE_WGSL}\n{source}").into()),
        })
    }

    /// A pipeline layout with the frame group and then `extra` groups.
    pub fn pipeline_layout(&self, label: &str, extra: &[&wgpu::BindGroupLayout]) -> wgpu::PipelineLayout {
        let mut groups: Vec<Option<&wgpu::BindGroupLayout>> = vec![Some(&self.frame_layout)];
        groups.extend(extra.iter().map(|g| Some(*g)));
        self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &groups,
            immediate_size: 0,
        })
    }
}

use bytemuck::Zeroable;
