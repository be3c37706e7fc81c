//! The forward pass (`shaders/forward.wgsl`): opaque draws with depth, then the
//! transparent ones (glass) blended over them without writing depth, each in its material
//! (metallic-roughness, lit by the sun through the shadow cascades and by the sky table).

use super::material::Materials;
use super::sky::SkyPass;
use super::{
    DEPTH_FORMAT, INSTANCE_LAYOUT, Item, VERTEX_LAYOUT, sampler_entry, shadow::ShadowPass,
    texture_entry, uniform_entry, with_common,
};

/// What a frame draws: the per-draw uniforms' group (each draw at its dynamic offset), the
/// materials, and the opaque and transparent draws, each a mesh and its offset.
pub struct DrawList<'a> {
    pub group: &'a wgpu::BindGroup,
    pub materials: &'a Materials,
    pub opaque: &'a [Item<'a>],
    pub transparent: &'a [Item<'a>],
}

pub struct ForwardPass {
    opaque: wgpu::RenderPipeline,
    /// The ground's cheaper shading (`fs_ground`).
    ground: wgpu::RenderPipeline,
    transparent: wgpu::RenderPipeline,
    group: wgpu::BindGroup,
}

impl ForwardPass {
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        frame: &wgpu::Buffer,
        shadow: &ShadowPass,
        sky: &SkyPass,
        draw_layout: &wgpu::BindGroupLayout,
        materials: &Materials,
    ) -> ForwardPass {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("forward layout"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2Array,
                        multisampled: false,
                    },
                    count: None,
                },
                sampler_entry(2, wgpu::SamplerBindingType::Comparison),
                texture_entry(3),
                sampler_entry(4, wgpu::SamplerBindingType::Filtering),
            ],
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("forward group"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&shadow.array),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&shadow.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&sky.table),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(&sky.sampler),
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("forward.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                with_common(include_str!("../../../../shaders/forward.wgsl")).into(),
            ),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("forward pipeline layout"),
            bind_group_layouts: &[Some(&layout), Some(draw_layout), Some(&materials.layout)],
            immediate_size: 0,
        });
        let pipeline = |label: &str, entry: &str, blend: Option<wgpu::BlendState>, write: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs"),
                    compilation_options: Default::default(),
                    buffers: &[Some(VERTEX_LAYOUT), Some(INSTANCE_LAYOUT)],
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: if write { Some(wgpu::Face::Back) } else { None },
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(write),
                    depth_compare: Some(wgpu::CompareFunction::Greater),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        ForwardPass {
            opaque: pipeline("forward opaque", "fs", None, true),
            ground: pipeline("forward ground", "fs_ground", None, true),
            transparent: pipeline(
                "forward transparent",
                "fs",
                Some(wgpu::BlendState::ALPHA_BLENDING),
                false,
            ),
            group,
        }
    }

    pub fn draw(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        list: &DrawList,
    ) {
        let DrawList {
            group: draw_group,
            materials,
            opaque,
            transparent,
        } = list;
        encoder.push_debug_group("forward");
        {
            let mut pass = super::scene_pass(encoder, "forward pass", target, depth, true);
            pass.set_bind_group(0, &self.group, &[]);
            for (pipeline, list) in [(&self.opaque, *opaque), (&self.transparent, *transparent)] {
                pass.set_pipeline(pipeline);
                let mut on_ground = false;
                for item in list {
                    if item.ground != on_ground {
                        on_ground = item.ground;
                        pass.set_pipeline(if on_ground { &self.ground } else { pipeline });
                    }
                    let Some(material) = materials.get(item.mesh.material) else {
                        continue;
                    };
                    pass.set_bind_group(1, *draw_group, &[item.offset]);
                    pass.set_bind_group(2, material, &[]);
                    item.draw(&mut pass);
                }
            }
        }
        encoder.pop_debug_group();
    }
}
