//! The mipmap pass (`shaders/mipmap.wgsl`): fills a texture's smaller levels from its
//! first, each from the one above, so that tiled ground textures stay calm far off.

use super::{fullscreen_pipeline, sampler_entry, texture_entry};

/// Levels a full chain of a `width` x `height` texture has.
pub fn levels(width: u32, height: u32) -> u32 {
    32 - width.max(height).max(1).leading_zeros()
}

pub struct MipmapPass {
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    module: wgpu::ShaderModule,
    /// A pipeline per target format, made when first needed.
    pipelines: Vec<(wgpu::TextureFormat, wgpu::RenderPipeline)>,
}

impl MipmapPass {
    pub fn new(device: &wgpu::Device) -> MipmapPass {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("mipmap layout"),
            entries: &[
                texture_entry(0),
                sampler_entry(1, wgpu::SamplerBindingType::Filtering),
            ],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("mipmap sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mipmap.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../../shaders/mipmap.wgsl").into(),
            ),
        });
        MipmapPass {
            layout,
            sampler,
            module,
            pipelines: Vec::new(),
        }
    }

    /// Fills levels 1.. of `texture` from level 0.
    pub fn generate(
        &mut self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
    ) {
        let format = texture.format();
        if !self.pipelines.iter().any(|(f, _)| *f == format) {
            let pipeline = fullscreen_pipeline(
                device,
                "mipmap pipeline",
                &self.layout,
                &self.module,
                "fs",
                format,
            );
            self.pipelines.push((format, pipeline));
        }
        let pipeline = &self
            .pipelines
            .iter()
            .find(|(f, _)| *f == format)
            .expect("made")
            .1;
        let view = |level: u32| {
            texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some("mip level"),
                base_mip_level: level,
                mip_level_count: Some(1),
                ..Default::default()
            })
        };
        encoder.push_debug_group("mipmaps");
        for level in 1..texture.mip_level_count() {
            let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("mipmap group"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&view(level - 1)),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            super::fullscreen(encoder, "mip level", &view(level), pipeline, &group);
        }
        encoder.pop_debug_group();
    }
}
