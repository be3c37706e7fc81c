//! The sky pass (`shaders/sky.wgsl`): the single-scattering atmosphere rendered into a
//! table by direction when the sun moves (a 256 x 128 HDR texture), then drawn behind the
//! scene from the table every frame. Marching every pixel every frame cost SwiftShader a
//! quarter of a second a frame at 960 x 540.

use super::{
    fullscreen, fullscreen_pipeline, sampler_entry, texture_entry, uniform_entry, with_common,
};

/// The table's size, texels (azimuth, elevation).
pub const TABLE: (u32, u32) = (256, 128);

pub struct SkyPass {
    /// The table, and its sampler: the forward pass reads it for reflections.
    pub table: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
    lut: wgpu::RenderPipeline,
    draw: wgpu::RenderPipeline,
    frame_group: wgpu::BindGroup,
    draw_group: wgpu::BindGroup,
    /// The sun the table was made for.
    made_for: Option<[f32; 4]>,
}

impl SkyPass {
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        frame: &wgpu::Buffer,
    ) -> SkyPass {
        let table_format = wgpu::TextureFormat::Rgba16Float;
        let table = device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("sky table"),
                size: wgpu::Extent3d {
                    width: TABLE.0,
                    height: TABLE.1,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: table_format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor::default());
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("sky sampler"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let uniform = uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT);
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sky table layout"),
            entries: &[uniform],
        });
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sky layout"),
            entries: &[
                uniform,
                texture_entry(1),
                sampler_entry(2, wgpu::SamplerBindingType::Filtering),
            ],
        });
        let frame_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sky table group"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame.as_entire_binding(),
            }],
        });
        let draw_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sky group"),
            layout: &draw_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&table),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sky.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                with_common(include_str!("../../../../shaders/sky.wgsl")).into(),
            ),
        });
        let pipeline = |label: &str,
                        layout: &wgpu::BindGroupLayout,
                        entry: &str,
                        target: wgpu::TextureFormat| {
            fullscreen_pipeline(device, label, layout, &module, entry, target)
        };
        SkyPass {
            lut: pipeline("sky table pipeline", &frame_layout, "lut", table_format),
            draw: pipeline("sky pipeline", &draw_layout, "fs", format),
            table,
            sampler,
            frame_group,
            draw_group,
            made_for: None,
        }
    }

    /// Remakes the table when the sun (direction and intensity) is not the one it was made
    /// for; the frame uniforms must already hold it.
    pub fn update(&mut self, encoder: &mut wgpu::CommandEncoder, sun: [f32; 4]) {
        if self.made_for == Some(sun) {
            return;
        }
        self.made_for = Some(sun);
        fullscreen(
            encoder,
            "sky table",
            &self.table,
            &self.lut,
            &self.frame_group,
        );
    }

    pub fn draw(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        fullscreen(encoder, "sky", target, &self.draw, &self.draw_group);
    }
}
