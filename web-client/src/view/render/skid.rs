//! The skid pass (`shaders/skid.wgsl`): the marks of [`crate::skid::SkidMarks`] blended over
//! the scene after the forward pass, tested against its depth (a car hides the marks
//! behind it) without writing it.

use super::{DEPTH_FORMAT, bytes_of, slice_bytes, uniform_entry};
use crate::skid::{MAX_SEGMENTS, MarkVertex};
use glam::Mat4;

/// Rubber on the road: near black, at most this opaque. Raising the opacity darkens
/// the marks of a hard slide.
pub const MARK_COLOUR: [f32; 4] = [0.02, 0.02, 0.02, 0.75];

pub struct SkidPass {
    pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
}

/// `Skid` in skid.wgsl.
#[repr(C)]
#[derive(Clone, Copy)]
struct SkidUniforms {
    view_proj: [[f32; 4]; 4],
    colour: [f32; 4],
}

const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<MarkVertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32],
};

impl SkidPass {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> SkidPass {
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("skid uniforms"),
            size: std::mem::size_of::<SkidUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vertices = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("skid vertices"),
            size: (MAX_SEGMENTS * 6 * std::mem::size_of::<MarkVertex>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("skid layout"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT)],
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("skid group"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("skid.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../../shaders/skid.wgsl").into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("skid pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("skid marks"),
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
        SkidPass {
            pipeline,
            uniform,
            group,
            vertices,
        }
    }

    /// Draws `marks` (camera-relative) seen through `view_proj` over `target`; the number
    /// of triangles drawn.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        view_proj: Mat4,
        marks: &[MarkVertex],
    ) -> usize {
        let marks = &marks[..marks.len().min(MAX_SEGMENTS * 6)];
        if marks.is_empty() {
            return 0;
        }
        let u = SkidUniforms {
            view_proj: view_proj.to_cols_array_2d(),
            colour: MARK_COLOUR,
        };
        queue.write_buffer(&self.uniform, 0, bytes_of(&u));
        queue.write_buffer(&self.vertices, 0, slice_bytes(marks));
        encoder.push_debug_group("skid marks");
        {
            let mut pass = super::scene_pass(encoder, "skid pass", target, depth, false);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.draw(0..marks.len() as u32, 0..1);
        }
        encoder.pop_debug_group();
        marks.len() / 3
    }
}
