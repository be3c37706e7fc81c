//! The participant's view pass (`shaders/impair.wgsl`), drawn only in a run of an experiment:
//! the scene goes into a ring of textures instead of the screen, and the picture shown is the
//! one `latency_frames` old, with the detection task's stimulus in it, blurred, its contrast
//! lowered and its visual field restricted, by degrees of visual angle for the screen the
//! experiment states (see [`crate::study::ParticipantView`]).

use super::{
    bytes_of, fullscreen, fullscreen_pipeline, sampler_entry, texture_entry, uniform_entry,
};
use crate::study::ParticipantView;

/// The stimulus's radius, degrees of visual angle (a red disc 1 degree across).
pub const STIMULUS_RADIUS_DEG: f32 = 0.5;
/// The visual field fades to black over this many degrees beyond its edge.
pub const FIELD_FADE_DEG: f32 = 5.0;

/// `Impair` in the shader.
#[repr(C)]
#[derive(Clone, Copy, Default, PartialEq)]
struct ImpairUniforms {
    size: [f32; 4],
    field: [f32; 4],
    stimulus: [f32; 4],
    extra: [f32; 4],
}

/// One texture of the ring, its bind group, and the stimulus as it stood when the scene was
/// drawn into it (so that a late picture shows its own moment's stimulus).
struct Slot {
    view: wgpu::TextureView,
    group: wgpu::BindGroup,
    stimulus: [f32; 4],
}

pub struct ImpairPass {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    buffer: wgpu::Buffer,
    format: wgpu::TextureFormat,
    ring: Vec<Slot>,
    /// The slot the next scene is drawn into.
    head: usize,
    size: (u32, u32),
    view: ParticipantView,
}

impl ImpairPass {
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        size: (u32, u32),
        view: ParticipantView,
    ) -> ImpairPass {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("impair layout"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::FRAGMENT),
                texture_entry(1),
                sampler_entry(2, wgpu::SamplerBindingType::Filtering),
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("impair.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../../shaders/impair.wgsl").into(),
            ),
        });
        let pipeline =
            fullscreen_pipeline(device, "impair pipeline", &layout, &module, "fs", format);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("impair sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("impair uniforms"),
            size: std::mem::size_of::<ImpairUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut pass = ImpairPass {
            pipeline,
            layout,
            sampler,
            buffer,
            format,
            ring: Vec::new(),
            head: 0,
            size,
            view,
        };
        pass.make_ring(device);
        pass
    }

    /// The ring for the current size and latency: `latency_frames + 1` textures, at most 9.
    fn make_ring(&mut self, device: &wgpu::Device) {
        let n = self.view.visual.latency_frames.min(8) as usize + 1;
        let (width, height) = self.size;
        self.ring = (0..n)
            .map(|_| {
                let view = device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some("participant's picture"),
                        size: wgpu::Extent3d {
                            width,
                            height,
                            depth_or_array_layers: 1,
                        },
                        mip_level_count: 1,
                        sample_count: 1,
                        dimension: wgpu::TextureDimension::D2,
                        format: self.format,
                        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                            | wgpu::TextureUsages::TEXTURE_BINDING,
                        view_formats: &[],
                    })
                    .create_view(&wgpu::TextureViewDescriptor::default());
                let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("impair group"),
                    layout: &self.layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: self.buffer.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: wgpu::BindingResource::TextureView(&view),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: wgpu::BindingResource::Sampler(&self.sampler),
                        },
                    ],
                });
                Slot {
                    view,
                    group,
                    stimulus: [0.0; 4],
                }
            })
            .collect();
        self.head = 0;
    }

    /// The view from now on; the ring is made again when its latency or the picture's size
    /// changes.
    pub fn set(&mut self, device: &wgpu::Device, view: ParticipantView, size: (u32, u32)) {
        let remake =
            size != self.size || view.visual.latency_frames != self.view.visual.latency_frames;
        self.view = view;
        self.size = size;
        if remake {
            self.make_ring(device);
        }
    }

    pub fn view(&self) -> ParticipantView {
        self.view
    }

    /// The texture to draw this frame's scene into; the stimulus now is kept with it.
    pub fn target(&mut self) -> wgpu::TextureView {
        let (width, _) = self.size;
        let w = width as f32;
        let v = &self.view;
        let stimulus = v.stimulus.map_or([0.0; 4], |s| {
            [
                s.x * w,
                self.size.1 as f32 / 2.0,
                v.px_at(STIMULUS_RADIUS_DEG, w),
                1.0,
            ]
        });
        let slot = &mut self.ring[self.head];
        slot.stimulus = stimulus;
        slot.view.clone()
    }

    /// Shows the picture `latency_frames` old on `target`, impaired; the ring turns on.
    pub fn draw(
        &mut self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
    ) {
        let n = self.ring.len();
        let shown = &self.ring[(self.head + 1) % n];
        let (width, height) = self.size;
        let v = &self.view;
        let contrast = if v.visual.contrast > 0.0 {
            v.visual.contrast.min(1.0)
        } else {
            1.0
        };
        let sigma_deg = v.visual.blur_arcmin / 60.0;
        let uniforms = ImpairUniforms {
            size: [
                width as f32,
                height as f32,
                v.screen_width_cm,
                v.viewing_distance_cm,
            ],
            field: [
                v.visual.field_deg.max(0.0),
                FIELD_FADE_DEG,
                v.px_at(sigma_deg, width as f32),
                contrast,
            ],
            stimulus: shown.stimulus,
            extra: [if self.format.is_srgb() { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0],
        };
        queue.write_buffer(&self.buffer, 0, bytes_of(&uniforms));
        fullscreen(
            encoder,
            "participant's view",
            target,
            &self.pipeline,
            &shown.group,
        );
        self.head = (self.head + 1) % n;
    }
}
