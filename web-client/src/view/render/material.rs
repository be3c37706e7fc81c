//! Materials on the GPU: each glTF metallic-roughness material of the scenery as a bind
//! group (its factors, and its base colour, metallic-roughness and normal textures, with
//! 1x1 stand-ins where it has none), and each car's materials (factors only: clear coat
//! and emission too). Textures come from images the browser decoded, with their mipmaps
//! made on the GPU.

use super::mipmap::{MipmapPass, levels};
use super::{bytes_of, sampler_entry, texture_entry, uniform_entry};
use crate::scenery::Material;
use wgpu::util::DeviceExt;

/// A material's uniforms (`MaterialUniforms` in forward.wgsl).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct MaterialUniforms {
    pub base_color: [f32; 4],
    /// x: metallic, y: roughness, z: normal scale, w: unused.
    pub params: [f32; 4],
    /// x: the clear coat's strength, y: its roughness.
    pub coat: [f32; 4],
    /// rgb: the light given off when on (1: as bright as white paint in full sun).
    pub emissive: [f32; 4],
}

/// Which bind group of [`Materials`] a mesh is drawn in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MaterialId {
    Scenery(usize),
    Car(usize),
}

/// A decoded image for a texture: what the browser made of the file's bytes.
pub struct Picture<'a> {
    pub bitmap: &'a web_sys::ImageBitmap,
    pub srgb: bool,
}

pub struct Materials {
    pub layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// White (colour and roughness multiply by 1) and flat (the normal straight out).
    white: wgpu::TextureView,
    flat: wgpu::TextureView,
    /// The scenery's materials, in its order.
    groups: Vec<wgpu::BindGroup>,
    /// Every car's materials, as [`Materials::add_car`] made them.
    cars: Vec<wgpu::BindGroup>,
}

impl Materials {
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Materials {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("material layout"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::FRAGMENT),
                texture_entry(1),
                texture_entry(2),
                texture_entry(3),
                sampler_entry(4, wgpu::SamplerBindingType::Filtering),
            ],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("material sampler"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let pixel = |label: &str, rgba: [u8; 4]| {
            device
                .create_texture_with_data(
                    queue,
                    &wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d {
                            width: 1,
                            height: 1,
                            depth_or_array_layers: 1,
                        },
                        mip_level_count: 1,
                        sample_count: 1,
                        dimension: wgpu::TextureDimension::D2,
                        format: wgpu::TextureFormat::Rgba8Unorm,
                        usage: wgpu::TextureUsages::TEXTURE_BINDING,
                        view_formats: &[],
                    },
                    wgpu::util::TextureDataOrder::LayerMajor,
                    &rgba,
                )
                .create_view(&Default::default())
        };
        Materials {
            layout,
            sampler,
            white: pixel("white texture", [255; 4]),
            flat: pixel("flat normal texture", [128, 128, 255, 255]),
            groups: Vec::new(),
            cars: Vec::new(),
        }
    }

    /// The bind group of `id`.
    pub fn get(&self, id: MaterialId) -> Option<&wgpu::BindGroup> {
        match id {
            MaterialId::Scenery(k) => self.groups.get(k),
            MaterialId::Car(k) => self.cars.get(k),
        }
    }

    /// A car's material `m` (its factors); its id.
    pub fn add_car(&mut self, device: &wgpu::Device, m: &sim_core::model::Material) -> MaterialId {
        let uniforms = MaterialUniforms {
            base_color: m.base_color,
            params: [m.metallic, m.roughness, 1.0, 0.0],
            coat: [m.clearcoat, m.clearcoat_roughness, 0.0, 0.0],
            emissive: [m.emissive[0], m.emissive[1], m.emissive[2], 0.0],
        };
        let group = self.group(device, &m.name, &uniforms, [None, None, None]);
        self.cars.push(group);
        MaterialId::Car(self.cars.len() - 1)
    }

    /// Replaces the scenery's materials: `pictures` are
    /// the scenery's images decoded, in order (`None` for one the browser could not read:
    /// its materials go without that texture).
    pub fn set(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        mipmaps: &mut MipmapPass,
        materials: &[Material],
        pictures: &[Option<Picture>],
    ) {
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("material textures"),
        });
        let views: Vec<Option<wgpu::TextureView>> = pictures
            .iter()
            .map(|p| {
                p.as_ref()
                    .map(|p| upload(device, queue, mipmaps, &mut encoder, p))
            })
            .collect();
        queue.submit([encoder.finish()]);
        self.groups.clear();
        for m in materials {
            let get = |i: Option<usize>| i.and_then(|i| views.get(i)?.as_ref());
            let uniforms = MaterialUniforms {
                base_color: m.base_color,
                params: [m.metallic, m.roughness, m.normal_scale, 0.0],
                coat: [0.0; 4],
                emissive: [0.0; 4],
            };
            let group = self.group(
                device,
                &m.name,
                &uniforms,
                [
                    get(m.base_color_texture),
                    get(m.metallic_roughness_texture),
                    get(m.normal_texture),
                ],
            );
            self.groups.push(group);
        }
    }

    fn group(
        &self,
        device: &wgpu::Device,
        name: &str,
        uniforms: &MaterialUniforms,
        [base, mr, normal]: [Option<&wgpu::TextureView>; 3],
    ) -> wgpu::BindGroup {
        let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("material uniforms"),
            contents: bytes_of(uniforms),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        fn texture(binding: u32, view: &wgpu::TextureView) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: wgpu::BindingResource::TextureView(view),
            }
        }
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&format!("material {name}")),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                },
                texture(1, base.unwrap_or(&self.white)),
                texture(2, mr.unwrap_or(&self.white)),
                texture(3, normal.unwrap_or(&self.flat)),
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        })
    }
}

/// The picture as a texture with its whole mip chain.
fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    mipmaps: &mut MipmapPass,
    encoder: &mut wgpu::CommandEncoder,
    picture: &Picture,
) -> wgpu::TextureView {
    let (width, height) = (
        picture.bitmap.width().max(1),
        picture.bitmap.height().max(1),
    );
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("material texture"),
        size,
        mip_level_count: levels(width, height),
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: if picture.srgb {
            wgpu::TextureFormat::Rgba8UnormSrgb
        } else {
            wgpu::TextureFormat::Rgba8Unorm
        },
        usage: wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_DST
            | wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    queue.copy_external_image_to_texture(
        &wgpu::CopyExternalImageSourceInfo {
            source: wgpu::ExternalImageSource::ImageBitmap(picture.bitmap.clone()),
            origin: wgpu::Origin2d::ZERO,
            flip_y: false,
        },
        wgpu::CopyExternalImageDestInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
            color_space: wgpu::PredefinedColorSpace::Srgb,
            premultiplied_alpha: false,
        },
        size,
    );
    mipmaps.generate(device, encoder, &texture);
    texture.create_view(&Default::default())
}
