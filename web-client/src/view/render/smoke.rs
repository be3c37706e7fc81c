//! The smoke pass (`shaders/smoke.wgsl`): the puffs of [`crate::smoke::Smoke`] blended over
//! the scene after the skid marks, tested against its depth (a car hides the smoke behind
//! it) without writing it.

use super::{DEPTH_FORMAT, bytes_of, slice_bytes, uniform_entry};
use crate::smoke::{MAX_PUFFS, PuffVertex};
use glam::Mat4;

pub struct SmokePass {
    pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
}

/// `Smoke` in smoke.wgsl.
#[repr(C)]
#[derive(Clone, Copy)]
struct SmokeUniforms {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
}

const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<PuffVertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x2, 2 => Float32x4],
};

impl SmokePass {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> SmokePass {
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("smoke uniforms"),
            size: std::mem::size_of::<SmokeUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vertices = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("smoke vertices"),
            size: (MAX_PUFFS * 6 * std::mem::size_of::<PuffVertex>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("smoke layout"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT)],
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("smoke group"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("smoke.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../../shaders/smoke.wgsl").into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("smoke pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("smoke"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[Some(VERTEX_LAYOUT)],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                // Reversed depth: nearer is greater.
                depth_compare: Some(wgpu::CompareFunction::GreaterEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        SmokePass {
            pipeline,
            uniform,
            group,
            vertices,
        }
    }

    /// Draws `puffs` (camera-relative) seen through `view_proj` over `target`, lit by
    /// `light` (a white puff's colour), against `depth`; the number of puffs drawn.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        (view_proj, light): (Mat4, [f32; 3]),
        puffs: &[PuffVertex],
    ) -> usize {
        let puffs = &puffs[..puffs.len().min(MAX_PUFFS * 6)];
        if puffs.is_empty() {
            return 0;
        }
        let u = SmokeUniforms {
            view_proj: view_proj.to_cols_array_2d(),
            light: [light[0], light[1], light[2], 1.0],
        };
        queue.write_buffer(&self.uniform, 0, bytes_of(&u));
        queue.write_buffer(&self.vertices, 0, slice_bytes(puffs));
        encoder.push_debug_group("smoke");
        {
            let mut pass = super::scene_pass(encoder, "smoke pass", target, depth, false);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.draw(0..puffs.len() as u32, 0..1);
        }
        encoder.pop_debug_group();
        puffs.len() / 6
    }
}
