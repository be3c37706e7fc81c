//! What the skid and smoke passes share: a pipeline that blends triangles from a vertex
//! buffer rewritten each frame over the scene, tested against its depth (a car hides what
//! lies behind it) without writing it, with one uniform buffer for its shader.

use super::{DEPTH_FORMAT, uniform_entry};

pub struct Overlay {
    pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    label: &'static str,
}

impl Overlay {
    /// An overlay named `label` drawn by `wgsl` (entry points `vs` and `fs`, its uniform
    /// at group 0 binding 0, `uniform_size` bytes) from up to `max_bytes` of vertices laid
    /// out as `layout`, into a target of `format`.
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        label: &'static str,
        wgsl: &str,
        uniform_size: usize,
        (layout, max_bytes): (wgpu::VertexBufferLayout<'_>, usize),
    ) -> Overlay {
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: uniform_size as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let vertices = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: max_bytes as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT)],
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &group_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[Some(layout)],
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
        Overlay {
            pipeline,
            uniform,
            group,
            vertices,
            label,
        }
    }

    /// Draws `count` vertices (`vertices`, at most the buffer's size) with `uniform` over
    /// `target` against `depth`, in a debug group of its label.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        (target, depth): (&wgpu::TextureView, &wgpu::TextureView),
        uniform: &[u8],
        (vertices, count): (&[u8], u32),
    ) {
        queue.write_buffer(&self.uniform, 0, uniform);
        queue.write_buffer(&self.vertices, 0, vertices);
        encoder.push_debug_group(self.label);
        {
            let mut pass = super::scene_pass(encoder, self.label, target, depth, false);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.draw(0..count, 0..1);
        }
        encoder.pop_debug_group();
    }
}
