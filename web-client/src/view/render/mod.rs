//! The renderer (wgpu on WebGPU, or WebGL2 where the browser has no WebGPU): a shadow pass per cascade, the sky, the opaque forward pass
//! and the transparent one, the skid marks and the tyre smoke over them, and in a run of an experiment the participant's view over them,
//! each in its own file with its WGSL beside it in `shaders/`.
//! Every origin is made relative to the camera in `f64` before it becomes a `f32` matrix.

pub mod forward;
pub mod impair;
pub mod material;
pub mod mipmap;
pub mod overlay;
pub mod shadow;
pub mod skid;
pub mod sky;
pub mod smoke;

use crate::camera::{Camera, cascade, sphere_visible};
use crate::mesh::{CarModel, Lights, Place, Vertex};
use glam::{DVec3, Mat4, Quat, Vec3};
use wgpu::util::DeviceExt;

/// Reversed depth: 1 near, 0 at infinity.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Where cascade 1 takes over from cascade 0, m from the camera, and their radii.
pub const CASCADE_SPLIT: f32 = 40.0;
pub const CASCADE_RADII: [f32; 2] = [45.0, 320.0];
/// Most draws a frame (track chunks and prop cells near the view, five parts a car,
/// glass).
pub const MAX_DRAWS: usize = 1024;
/// Dynamic uniform stride: WebGPU's minimum alignment.
pub const DRAW_STRIDE: u64 = 256;

/// The per-frame uniforms (`Frame` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct FrameUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub inv_view_proj: [[f32; 4]; 4],
    pub light_view_proj: [[[f32; 4]; 4]; 2],
    pub sun: [f32; 4],
    pub params: [f32; 4],
}

/// One draw's uniforms (`Model` in the shaders).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct DrawUniforms {
    pub model: [[f32; 4]; 4],
    pub tint: [f32; 4],
    /// x: how much of its material's emission the draw gives off (a light on: 1).
    pub glow: [f32; 4],
}

fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // Plain `repr(C)` data of f32s.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

fn slice_bytes<T: Copy>(v: &[T]) -> &[u8] {
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// A vertex buffer and its index buffer, its material's bind group in
/// [`material::Materials`], and a sphere round its vertices (centre relative to `origin`,
/// m) for culling.
pub struct GpuMesh {
    pub origin: DVec3,
    pub material: material::MaterialId,
    pub buffer: wgpu::Buffer,
    pub index: wgpu::Buffer,
    /// Indices: three a triangle.
    pub count: u32,
    pub centre: Vec3,
    pub radius: f32,
}

/// One draw as the passes see it: a mesh, its uniforms' offset in the draw buffer, and
/// the transforms it is repeated with (one identity for a single copy).
#[derive(Clone)]
pub struct Item<'a> {
    pub mesh: &'a GpuMesh,
    pub offset: u32,
    pub instances: &'a wgpu::Buffer,
    pub range: std::ops::Range<u32>,
    /// Ground (scenery's terrain): shaded matte, more cheaply.
    pub ground: bool,
}

impl Item<'_> {
    /// Draws it in `pass` (its pipeline and bind groups already set).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_vertex_buffer(0, self.mesh.buffer.slice(..));
        pass.set_vertex_buffer(1, self.instances.slice(..));
        pass.set_index_buffer(self.mesh.index.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.mesh.count, 0, self.range.clone());
    }
}

/// `vertices` (three a triangle) on the GPU, indexed ([`crate::mesh::indexed`]).
pub fn upload(
    device: &wgpu::Device,
    label: &str,
    origin: DVec3,
    material: material::MaterialId,
    vertices: &[Vertex],
) -> GpuMesh {
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for v in vertices {
        lo = lo.min(Vec3::from_array(v.position));
        hi = hi.max(Vec3::from_array(v.position));
    }
    let (centre, radius) = if vertices.is_empty() {
        (Vec3::ZERO, 0.0)
    } else {
        ((lo + hi) / 2.0, (hi - lo).length() / 2.0)
    };
    let (unique, indices) = crate::mesh::indexed(vertices);
    let buffer = |contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage,
        })
    };
    GpuMesh {
        origin,
        material,
        centre,
        radius,
        buffer: buffer(slice_bytes(&unique), wgpu::BufferUsages::VERTEX),
        index: buffer(slice_bytes(&indices), wgpu::BufferUsages::INDEX),
        count: indices.len() as u32,
    }
}

pub const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<Vertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![
        0 => Float32x3, 1 => Float32x3, 2 => Float32x4, 3 => Float32x2, 4 => Float32x4
    ],
};

/// Per instance, its transform's four columns (`Mat4`, relative to its draw's origin).
pub const INSTANCE_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 64,
    step_mode: wgpu::VertexStepMode::Instance,
    attributes: &wgpu::vertex_attr_array![
        5 => Float32x4, 6 => Float32x4, 7 => Float32x4, 8 => Float32x4
    ],
};

/// An instanced prop on the GPU: per material, its levels finest first (a level without
/// that material has an empty mesh), the coverage each level needs, every copy's
/// transform (relative to `origin`, cell by cell) and its cells.
pub struct GpuProp {
    pub origin: DVec3,
    pub parts: Vec<Vec<GpuMesh>>,
    pub coverage: Vec<f32>,
    pub instances: wgpu::Buffer,
    pub cells: Vec<GpuCell>,
    /// A sphere round every copy (centre relative to `origin`).
    pub centre: Vec3,
    pub radius: f32,
}

/// One cell of a prop's copies: where they lie in its buffer, a sphere round them all
/// (centre relative to the prop's origin) and the tallest one's height, m. Neighbouring
/// cells drawn at the same level are drawn together.
pub struct GpuCell {
    pub range: std::ops::Range<u32>,
    pub centre: Vec3,
    pub radius: f32,
    pub height: f32,
}

/// A car's GPU meshes: each part's, where it goes, and (glass) its opacity.
pub struct GpuCar {
    pub parts: Vec<GpuPart>,
}

/// One part of a car: its meshes from the model's own to the coarsest
/// ([`crate::lod`]; a light has only its own), where it goes and its opacity.
pub struct GpuPart {
    pub levels: Vec<GpuMesh>,
    pub place: Place,
    pub alpha: f32,
}

/// What one frame shows: each car's pose and its wheels' travel, steer and spin.
pub struct CarPose {
    pub model: usize,
    pub position: DVec3,
    pub rotation: Quat,
    /// Per wheel: where its centre is (the suspension's travel), its steering and spin.
    pub wheels: Vec<crate::mesh::WheelPose>,
    /// 1 for a car; below, see-through (a ghost), drawn blended after every solid thing
    /// and casting no shadow.
    pub opacity: f32,
    /// Which of its lights are on.
    pub lights: Lights,
}

/// One draw in the list: which mesh (a track chunk, a car's part, or one material of a
/// prop's cell).
#[derive(Clone, Copy)]
pub enum MeshRef {
    Track(usize),
    Car(usize, usize),
    /// Prop, part (material): each of its cells that is seen.
    Prop(usize, usize),
}

/// One draw: its mesh, camera-relative matrix, tint and glow.
type Draw = (MeshRef, Mat4, [f32; 4], f32);

/// A draw as culling sees it: its levels of detail, its uniforms' offset, its bounding
/// sphere (camera-relative), whether it is opaque, and for a prop's copies, the prop.
struct Candidate<'a> {
    levels: &'a [GpuMesh],
    offset: u32,
    /// Where the draw's origin is, camera-relative.
    origin: Vec3,
    /// Drawn into the shadow maps.
    casts: bool,
    /// Its place in the opaque pass's order (lower first).
    rank: u8,
    centre: Vec3,
    radius: f32,
    opaque: bool,
    prop: Option<&'a GpuProp>,
}

pub struct Renderer {
    /// Kept: the browser invalidates a surface whose instance was collected.
    _instance: wgpu::Instance,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    depth: wgpu::TextureView,
    frame_buffer: wgpu::Buffer,
    draw_buffer: wgpu::Buffer,
    pub draw_layout: wgpu::BindGroupLayout,
    draw_group: wgpu::BindGroup,
    shadow: shadow::ShadowPass,
    sky: sky::SkyPass,
    forward: forward::ForwardPass,
    skid: skid::SkidPass,
    smoke: smoke::SmokePass,
    materials: material::Materials,
    mipmaps: mipmap::MipmapPass,
    /// The participant's view (a run of an experiment); None draws straight to the screen.
    impair: Option<impair::ImpairPass>,
    track: Vec<GpuMesh>,
    props: Vec<GpuProp>,
    /// One identity transform: the instances of every draw that is not a prop's.
    identity: wgpu::Buffer,
    cars: Vec<GpuCar>,
    /// The sun, unit vector towards it.
    pub sun: Vec3,
    /// Draw the sun's shadows (off: the maps stay cleared, everything is lit).
    pub shadows: bool,
    /// Draw the track's scenery (its meshes named `Scenery…` and its props); off, only
    /// what the cars drive on.
    pub scenery: bool,
    /// Which track chunks are scenery, and which cast shadows.
    scenic: Vec<bool>,
    casts_shadow: Vec<bool>,
    /// Set when the browser takes the device away (a driver reset, `destroy`): the
    /// renderer is then useless and a new one must be made.
    pub lost: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// `webgpu` or `webgl2`: what it draws with.
    pub api: &'static str,
    /// Draws the last frame's camera view took (after culling).
    pub drawn: usize,
    /// Triangles those draws held (after the cars' levels of detail).
    pub triangles: usize,
    /// Copies of props (trees, tyre stacks) the last frame's view drew.
    pub instances: usize,
    /// Triangles of skid marks the last frame drew.
    pub marks_drawn: usize,
    /// Puffs of smoke and dust the last frame drew.
    pub puffs_drawn: usize,
}

/// Which browser graphics API to draw with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Api {
    /// WebGPU where the browser gives an adapter, else WebGL2.
    Auto,
    WebGpu,
    WebGl2,
}

impl Api {
    /// `auto`, `webgpu` or `webgl2` (the page's `gpu=` parameter).
    pub fn parse(name: &str) -> Result<Api, String> {
        match name {
            "" | "auto" => Ok(Api::Auto),
            "webgpu" => Ok(Api::WebGpu),
            "webgl2" | "webgl" => Ok(Api::WebGl2),
            other => Err(format!(
                "no graphics API `{other}`: use auto, webgpu or webgl2"
            )),
        }
    }
}

impl Renderer {
    /// A renderer on `canvas` through `api`, with an instance and adapter of its own (a
    /// lost device's instance may be gone); an error says why there is none. A canvas
    /// keeps the first kind of context it gives out, so for `Auto` WebGPU is asked for an
    /// adapter before the canvas is touched, and WebGL2 is only tried without one.
    /// `WebGpu` asks its new instance only: right after a loss Chromium may answer a
    /// throwaway request with no adapter and the next one with one.
    pub async fn new(canvas: web_sys::HtmlCanvasElement, api: Api) -> Result<Renderer, String> {
        let (width, height) = (canvas.width().max(1), canvas.height().max(1));
        let webgpu = match api {
            Api::WebGl2 => false,
            Api::WebGpu => true,
            Api::Auto => wgpu::util::is_browser_webgpu_supported().await,
        };
        if api == Api::WebGpu && !has_navigator_gpu() {
            return Err("this browser has no WebGPU".into());
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: if webgpu {
                wgpu::Backends::BROWSER_WEBGPU
            } else {
                wgpu::Backends::GL
            },
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let name = if webgpu { "WebGPU" } else { "WebGL2" };
        let surface = instance
            .create_surface(wgpu::SurfaceTarget::Canvas(canvas))
            .map_err(|e| format!("no {name} canvas: {e}"))?;
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                compatible_surface: Some(&surface),
                ..Default::default()
            })
            .await
            .map_err(|e| format!("no {name} adapter: {e}"))?;
        // The sky's table is half-float; WebGL2 renders into it only with
        // EXT_color_buffer_float (nearly everywhere): say so rather than draw nothing.
        let hdr = adapter.get_texture_format_features(wgpu::TextureFormat::Rgba16Float);
        if !hdr
            .allowed_usages
            .contains(wgpu::TextureUsages::RENDER_ATTACHMENT)
        {
            return Err(format!(
                "this {name} adapter cannot draw into half-float textures (the sky needs them)"
            ));
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("hempster"),
                // WebGL2's limits on WebGPU too, so that both draw the same way.
                required_limits: wgpu::Limits::downlevel_webgl2_defaults()
                    .using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| format!("no {name} device: {e}"))?;
        // Validation errors would otherwise vanish: a broken pipeline just draws nothing.
        device.on_uncaptured_error(std::sync::Arc::new(|e| {
            web_sys::console::error_1(&format!("GPU: {e}").into());
        }));
        let lost = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            web_sys::console::warn_1(&format!("GPU device lost ({reason:?}): {message}").into());
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        let mut config = surface
            .get_default_config(&adapter, width, height)
            .ok_or("the canvas cannot show this adapter's output")?;
        config.present_mode = wgpu::PresentMode::Fifo;
        surface.configure(&device, &config);
        let depth = depth_view(&device, width, height);
        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniforms"),
            size: std::mem::size_of::<FrameUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let draw_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw uniforms"),
            size: DRAW_STRIDE * MAX_DRAWS as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw layout"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<DrawUniforms>() as u64
                    ),
                },
                count: None,
            }],
        });
        let draw_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("draw group"),
            layout: &draw_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &draw_buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<DrawUniforms>() as u64),
                }),
            }],
        });
        let shadow = shadow::ShadowPass::new(&device, &draw_layout);
        let sky = sky::SkyPass::new(&device, config.format, &frame_buffer);
        let materials = material::Materials::new(&device, &queue);
        let mipmaps = mipmap::MipmapPass::new(&device);
        let forward = forward::ForwardPass::new(
            &device,
            config.format,
            &frame_buffer,
            &shadow,
            &sky,
            &draw_layout,
            &materials,
        );
        let skid = skid::SkidPass::new(&device, config.format);
        let smoke = smoke::SmokePass::new(&device, config.format);
        let identity = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("identity instance"),
            contents: slice_bytes(&Mat4::IDENTITY.to_cols_array()),
            usage: wgpu::BufferUsages::VERTEX,
        });
        Ok(Renderer {
            _instance: instance,
            device,
            queue,
            surface,
            config,
            depth,
            frame_buffer,
            draw_buffer,
            draw_layout,
            draw_group,
            shadow,
            sky,
            forward,
            skid,
            marks_drawn: 0,
            smoke,
            puffs_drawn: 0,
            materials,
            mipmaps,
            impair: None,
            track: Vec::new(),
            props: Vec::new(),
            identity,
            cars: Vec::new(),
            sun: Vec3::new(0.45, -0.55, 0.7).normalize(),
            shadows: true,
            scenery: true,
            scenic: Vec::new(),
            casts_shadow: Vec::new(),
            lost,
            api: if webgpu { "webgpu" } else { "webgl2" },
            drawn: 0,
            triangles: 0,
            instances: 0,
        })
    }

    /// The scenery: its meshes and props, its materials and their images as the browser
    /// decoded them (in the scenery's order).
    pub fn set_track(
        &mut self,
        scenery: &crate::scenery::Scenery,
        pictures: &[Option<material::Picture>],
    ) {
        self.materials.set(
            &self.device,
            &self.queue,
            &mut self.mipmaps,
            &scenery.materials,
            pictures,
        );
        self.props = scenery.props.iter().map(|p| self.gpu_prop(p)).collect();
        self.scenic = scenery.meshes.iter().map(|m| m.scenic).collect();
        self.casts_shadow = scenery.meshes.iter().map(|m| m.casts_shadow).collect();
        self.track = scenery
            .meshes
            .iter()
            .map(|m| {
                upload(
                    &self.device,
                    "track chunk",
                    m.origin,
                    material::MaterialId::Scenery(m.material),
                    &m.vertices,
                )
            })
            .collect();
    }

    fn gpu_prop(&self, prop: &crate::scenery::Prop) -> GpuProp {
        let mut materials: Vec<usize> = prop.levels.iter().flatten().map(|m| m.material).collect();
        materials.sort_unstable();
        materials.dedup();
        let parts = materials
            .iter()
            .map(|&material| {
                prop.levels
                    .iter()
                    .map(|level| {
                        let vertices = level
                            .iter()
                            .find(|m| m.material == material)
                            .map_or(&[][..], |m| m.vertices.as_slice());
                        upload(
                            &self.device,
                            &prop.name,
                            DVec3::ZERO,
                            material::MaterialId::Scenery(material),
                            vertices,
                        )
                    })
                    .collect()
            })
            .collect();
        // The prop's own reach from its origin, the farthest any vertex of its finest level.
        let reach = prop
            .levels
            .first()
            .into_iter()
            .flatten()
            .flat_map(|m| m.vertices.iter())
            .map(|v| Vec3::from_array(v.position).length())
            .fold(0.0, f32::max);
        let origin = prop.cells.first().map_or(DVec3::ZERO, |c| c.origin);
        let mut all: Vec<Mat4> = Vec::new();
        let mut cells = Vec::new();
        let (mut lo_all, mut hi_all) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for c in &prop.cells {
            // Within a few kilometres of the origin f32 keeps them to a fraction of a mm.
            let shift = (c.origin - origin).as_vec3();
            let start = all.len() as u32;
            let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for m in &c.instances {
                let mut m = *m;
                m.w_axis += shift.extend(0.0);
                lo = lo.min(m.w_axis.truncate());
                hi = hi.max(m.w_axis.truncate());
                all.push(m);
            }
            let radius = (hi - lo).length() / 2.0 + reach * c.scale;
            lo_all = lo_all.min(lo - Vec3::splat(reach * c.scale));
            hi_all = hi_all.max(hi + Vec3::splat(reach * c.scale));
            cells.push(GpuCell {
                range: start..all.len() as u32,
                centre: (lo + hi) / 2.0,
                radius,
                height: prop.height * c.scale,
            });
        }
        let instances = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(&prop.name),
                // Never empty: a buffer of no bytes cannot be bound.
                contents: slice_bytes(if all.is_empty() {
                    &[Mat4::IDENTITY][..]
                } else {
                    &all
                }),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let (centre, radius) = if all.is_empty() {
            (Vec3::ZERO, 0.0)
        } else {
            ((lo_all + hi_all) / 2.0, (hi_all - lo_all).length() / 2.0)
        };
        GpuProp {
            origin,
            parts,
            coverage: prop.coverage.clone(),
            instances,
            cells,
            centre,
            radius,
        }
    }

    /// Adds a car model; returns its index for [`CarPose::model`].
    pub fn add_car(&mut self, model: &CarModel) -> usize {
        let car = self.gpu_car(model);
        self.cars.push(car);
        self.cars.len() - 1
    }

    /// Car model `k` is `model` from now on (a new paint).
    pub fn set_car(&mut self, k: usize, model: &CarModel) {
        let car = self.gpu_car(model);
        if let Some(old) = self.cars.get_mut(k) {
            *old = car;
        }
    }

    fn gpu_car(&mut self, model: &CarModel) -> GpuCar {
        let ids: Vec<material::MaterialId> = model
            .materials
            .iter()
            .map(|m| self.materials.add_car(&self.device, m))
            .collect();
        let parts = model
            .parts
            .iter()
            .filter(|p| !p.vertices.is_empty())
            .filter_map(|p| {
                let id = *ids.get(p.material)?;
                let label = match p.place {
                    Place::Body => "car body",
                    Place::Glass => "car glass",
                    Place::Wheel(_) => "wheel",
                    Place::Light(_) => "car light",
                };
                let alpha = model.materials[p.material].base_color[3];
                let levels = std::iter::once(p.vertices.clone())
                    .chain(crate::lod::coarser(p))
                    .map(|v| upload(&self.device, label, DVec3::ZERO, id, &v))
                    .collect();
                Some(GpuPart {
                    levels,
                    place: p.place,
                    alpha,
                })
            })
            .collect();
        GpuCar { parts }
    }

    pub fn is_lost(&self) -> bool {
        self.lost.load(std::sync::atomic::Ordering::SeqCst)
    }

    /// Width over height of the picture.
    pub fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    /// Whether the screen's format is sRGB: the picture's textures then hold linear colour,
    /// otherwise the passes write display-encoded colour.
    pub fn srgb(&self) -> bool {
        self.config.format.is_srgb()
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 || (width == self.config.width && height == self.config.height)
        {
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&self.device, &self.config);
        self.depth = depth_view(&self.device, width, height);
        if let Some(pass) = &mut self.impair {
            let view = pass.view();
            pass.set(&self.device, view, (width, height));
        }
    }

    /// Draws the participant's view over the scene from now on (None: the scene as it is).
    pub fn set_view(&mut self, view: Option<crate::study::ParticipantView>) {
        let size = (self.config.width, self.config.height);
        match (view, &mut self.impair) {
            (None, _) => self.impair = None,
            (Some(v), Some(pass)) => pass.set(&self.device, v, size),
            (Some(v), None) => {
                self.impair = Some(impair::ImpairPass::new(
                    &self.device,
                    self.config.format,
                    size,
                    v,
                ));
            }
        }
    }

    /// Draws one frame from `camera`; the cars at `poses`, the skid `marks` and the smoke's
    /// `puffs` (camera-relative).
    pub fn render(
        &mut self,
        camera: &Camera,
        poses: &[CarPose],
        marks: &[crate::skid::MarkVertex],
        puffs: &[crate::smoke::PuffVertex],
    ) -> Result<(), String> {
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.device, &self.config);
                return Ok(());
            }
            other => return Err(format!("no frame: {other:?}")),
        };
        let aspect = self.config.width as f32 / self.config.height as f32;
        let view_proj = camera.view_proj(aspect);
        let forward_flat = Vec3::new(camera.forward.x, camera.forward.y, 0.0).normalize_or(Vec3::Y);
        let cascades = [0, 1].map(|k| {
            let radius = CASCADE_RADII[k];
            // Centred ahead of the camera, where most of what it sees is.
            let centre = forward_flat * (radius * 0.6);
            cascade(self.sun, centre, radius, 600.0, shadow::SIZE)
        });
        let uniforms = FrameUniforms {
            view_proj: view_proj.to_cols_array_2d(),
            inv_view_proj: view_proj.inverse().to_cols_array_2d(),
            light_view_proj: cascades.map(|m| m.to_cols_array_2d()),
            sun: [self.sun.x, self.sun.y, self.sun.z, 20.0],
            params: [
                camera.eye.z.max(0.0) as f32,
                CASCADE_SPLIT,
                if self.config.format.is_srgb() {
                    0.0
                } else {
                    1.0
                },
                0.9,
            ],
        };
        self.queue
            .write_buffer(&self.frame_buffer, 0, bytes_of(&uniforms));

        // The draw list: every track chunk and every cell of a prop that reaches into the
        // view or a cascade, then each car's body, lights and wheels, then every car's
        // glass. Head and tail lights are on once the sun is low.
        let dusk = self.sun.z < 0.17;
        let clips = [view_proj, cascades[0], cascades[1]];
        let anywhere =
            |centre: Vec3, radius: f32| clips.iter().any(|c| sphere_visible(c, centre, radius));
        let mut draws: Vec<Draw> = Vec::new();
        let scenery = self.scenery;
        for (k, m) in self.track.iter().enumerate() {
            let at = camera.relative(m.origin);
            let shown = scenery || !self.scenic.get(k).copied().unwrap_or(false);
            if shown && m.count > 0 && anywhere(at + m.centre, m.radius) {
                draws.push((MeshRef::Track(k), Mat4::from_translation(at), [1.0; 4], 0.0));
            }
        }
        let props = if scenery { self.props.as_slice() } else { &[] };
        for (p, prop) in props.iter().enumerate() {
            let at = camera.relative(prop.origin);
            if !prop.cells.is_empty() && anywhere(at + prop.centre, prop.radius) {
                for part in 0..prop.parts.len() {
                    draws.push((
                        MeshRef::Prop(p, part),
                        Mat4::from_translation(at),
                        [1.0; 4],
                        0.0,
                    ));
                }
            }
        }
        // Solid cars, then (blended) see-through ones, then every car's glass.
        let car_draws = |draws: &mut Vec<Draw>, see_through: bool, glass: bool| {
            for pose in poses {
                let Some(car) = self.cars.get(pose.model) else {
                    continue;
                };
                if !glass && (pose.opacity < 1.0) != see_through {
                    continue;
                }
                let tint = if see_through {
                    [0.7, 0.85, 1.0, pose.opacity]
                } else {
                    [1.0; 4]
                };
                let body =
                    Mat4::from_rotation_translation(pose.rotation, camera.relative(pose.position));
                let lights = Lights {
                    head: pose.lights.head || dusk,
                    ..pose.lights
                };
                for (k, part) in car.parts.iter().enumerate() {
                    let (place, alpha) = (part.place, part.alpha);
                    let at = MeshRef::Car(pose.model, k);
                    match place {
                        Place::Glass if glass => {
                            let a = alpha * pose.opacity.min(1.0);
                            draws.push((at, body, [1.0, 1.0, 1.0, a], 0.0));
                        }
                        Place::Glass => {}
                        _ if glass => {}
                        Place::Body => draws.push((at, body, tint, 0.0)),
                        Place::Light(light) => {
                            let glow = if lights.on(light) { 1.0 } else { 0.0 };
                            draws.push((at, body, tint, glow));
                        }
                        Place::Wheel(w) => {
                            let Some(wheel) = pose.wheels.get(w) else {
                                continue;
                            };
                            let m = body
                                * Mat4::from_translation(wheel.hub)
                                * Mat4::from_rotation_z(wheel.steer)
                                * Mat4::from_rotation_x(-wheel.spin);
                            draws.push((at, m, tint, 0.0));
                        }
                    }
                }
            }
        };
        car_draws(&mut draws, false, false);
        let opaque = draws.len();
        car_draws(&mut draws, true, false);
        car_draws(&mut draws, false, true);
        draws.truncate(MAX_DRAWS);
        let mut staging = vec![0u8; draws.len() * DRAW_STRIDE as usize];
        for (k, (_, m, tint, glow)) in draws.iter().enumerate() {
            let u = DrawUniforms {
                model: m.to_cols_array_2d(),
                tint: *tint,
                glow: [*glow, 0.0, 0.0, 0.0],
            };
            let at = k * DRAW_STRIDE as usize;
            staging[at..at + std::mem::size_of::<DrawUniforms>()].copy_from_slice(bytes_of(&u));
        }
        self.queue.write_buffer(&self.draw_buffer, 0, &staging);
        // Each draw with its meshes (finest first: a track chunk has one), its bounding
        // sphere (camera-relative) and its copies; the camera's view and each cascade draw
        // only those that reach into them, the view at the level of detail its distance
        // asks for, a cascade's shadows coarser.
        let all: Vec<Candidate> = draws
            .iter()
            .enumerate()
            .filter_map(|(k, (r, m, _, _))| {
                let offset = k as u32 * DRAW_STRIDE as u32;
                // An empty mesh draws nothing.
                let sphere = |levels: &[GpuMesh]| {
                    let mesh = levels.first().filter(|m| m.count > 0)?;
                    Some((m.transform_point3(mesh.centre), mesh.radius))
                };
                let casts = match *r {
                    MeshRef::Track(t) => self.casts_shadow.get(t).copied().unwrap_or(true),
                    _ => true,
                };
                // Drawn near things first, so that what they hide is never shaded: the
                // cars, the props, the track, the ground under it all last.
                let rank = match *r {
                    MeshRef::Car(..) => 0,
                    MeshRef::Prop(..) => 1,
                    MeshRef::Track(_) if casts => 2,
                    MeshRef::Track(_) => 3,
                };
                let (levels, centre, radius, prop) = match *r {
                    MeshRef::Track(t) => {
                        let l = std::slice::from_ref(self.track.get(t)?);
                        let (c, r) = sphere(l)?;
                        (l, c, r, None)
                    }
                    MeshRef::Car(car, part) => {
                        let l = self.cars.get(car)?.parts.get(part)?.levels.as_slice();
                        let (c, r) = sphere(l)?;
                        (l, c, r, None)
                    }
                    MeshRef::Prop(p, part) => {
                        let prop = self.props.get(p)?;
                        let levels = prop.parts.get(part)?.as_slice();
                        (
                            levels,
                            m.transform_point3(prop.centre),
                            prop.radius,
                            Some(prop),
                        )
                    }
                };
                Some(Candidate {
                    levels,
                    offset,
                    origin: m.w_axis.truncate(),
                    casts,
                    rank,
                    centre,
                    radius,
                    opaque: k < opaque,
                    prop,
                })
            })
            .collect();
        // Opaque draws near first; see-through ones far first, so each blends over what
        // lies behind it.
        let mut all = all;
        let key = |c: &Candidate| {
            let d = c.centre.length();
            (c.rank, if c.opaque { d } else { -d })
        };
        all.sort_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let tan = 2.0 * (camera.fov_y / 2.0).tan();
        let pixels = self.config.height as f32 / tan;
        let seen = |clip: &Mat4, opaque: bool, least: usize| -> Vec<Item> {
            let mut items = Vec::new();
            for c in &all {
                // A cascade (`least` above 0) draws only what casts shadows.
                if c.opaque != opaque
                    || (least > 0 && !c.casts)
                    || !sphere_visible(clip, c.centre, c.radius)
                {
                    continue;
                }
                let mesh = |level: usize| &c.levels[level.min(c.levels.len() - 1)];
                let Some(prop) = c.prop else {
                    let mesh = mesh(crate::lod::level(c.centre.length(), pixels).max(least));
                    if mesh.count > 0 {
                        items.push(Item {
                            mesh,
                            offset: c.offset,
                            instances: &self.identity,
                            range: 0..1,
                            ground: c.rank == 3,
                        });
                    }
                    continue;
                };
                // Each cell seen, at the level the share of the picture's height its
                // nearest copy spans asks for (a cascade's coarser); runs of neighbours
                // at one level in one draw.
                let mut run: Option<(usize, std::ops::Range<u32>)> = None;
                let mut flush = |run: Option<(usize, std::ops::Range<u32>)>| {
                    if let Some((level, range)) = run {
                        let mesh = mesh(level);
                        if mesh.count > 0 {
                            items.push(Item {
                                mesh,
                                offset: c.offset,
                                instances: &prop.instances,
                                range,
                                ground: false,
                            });
                        }
                    }
                };
                for cell in &prop.cells {
                    let centre = c.origin + cell.centre;
                    let level = sphere_visible(clip, centre, cell.radius)
                        .then(|| {
                            let near = (centre.length() - cell.radius).max(1.0);
                            let share = cell.height / (near * tan);
                            prop.coverage.iter().position(|&need| share >= need)
                        })
                        .flatten()
                        .map(|level| level.max(least.min(1)));
                    run = match (run, level) {
                        (Some((l, r)), Some(level)) if l == level && r.end == cell.range.start => {
                            Some((l, r.start..cell.range.end))
                        }
                        (old, level) => {
                            flush(old);
                            level.map(|l| (l, cell.range.clone()))
                        }
                    };
                }
                flush(run);
            }
            items
        };
        let (solid, glass) = (seen(&view_proj, true, 0), seen(&view_proj, false, 0));
        self.drawn = solid.len() + glass.len();
        self.triangles = solid
            .iter()
            .chain(&glass)
            .map(|i| i.mesh.count as usize / 3 * i.range.len())
            .sum();
        self.instances = solid
            .iter()
            .filter(|i| !std::ptr::eq(i.instances, &self.identity))
            .map(|i| i.range.len())
            .sum();

        let view = frame
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        for (k, m) in cascades.iter().enumerate() {
            let casters = if self.shadows {
                seen(m, true, k + 1)
            } else {
                Vec::new()
            };
            self.shadow
                .draw(&self.queue, &mut encoder, k, *m, &self.draw_group, &casters);
        }
        self.sky.update(&mut encoder, uniforms.sun);
        // In a run of an experiment the scene goes into the participant's view's ring.
        let scene = self
            .impair
            .as_mut()
            .map_or_else(|| view.clone(), |p| p.target());
        self.sky.draw(&mut encoder, &scene);
        self.forward.draw(
            &mut encoder,
            &scene,
            &self.depth,
            &forward::DrawList {
                group: &self.draw_group,
                materials: &self.materials,
                opaque: &solid,
                transparent: &glass,
            },
        );
        self.marks_drawn = self.skid.draw(
            &self.queue,
            &mut encoder,
            &scene,
            &self.depth,
            view_proj,
            marks,
        );
        // Smoke in the light: full in a high sun, dimmer as it sets; encoded for a screen
        // that is not sRGB, as the other passes' colours are.
        let light = (0.35 + 0.9 * self.sun.z.max(0.0)).min(1.0);
        let light = if self.config.format.is_srgb() {
            light
        } else {
            light.powf(1.0 / 2.2)
        };
        self.puffs_drawn = self.smoke.draw(
            &self.queue,
            &mut encoder,
            &scene,
            &self.depth,
            (view_proj, [light; 3]),
            puffs,
        );
        if let Some(pass) = &mut self.impair {
            pass.draw(&self.queue, &mut encoder, &view);
        }
        self.queue.submit([encoder.finish()]);
        self.queue.present(frame);
        Ok(())
    }
}

/// Whether the page has `navigator.gpu` (without it wgpu would pick another backend).
fn has_navigator_gpu() -> bool {
    let get = |o: &wasm_bindgen::JsValue, k: &str| js_sys::Reflect::get(o, &k.into()).ok();
    get(&js_sys::global(), "navigator")
        .and_then(|n| get(&n, "gpu"))
        .is_some_and(|g| !g.is_undefined() && !g.is_null())
}

fn depth_view(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&wgpu::TextureViewDescriptor::default())
}

/// A uniform buffer at `binding`, seen by `visibility`.
pub fn uniform_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A filterable 2D float texture at `binding`, seen by the fragment stage.
pub fn texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

/// A sampler of `kind` at `binding`, seen by the fragment stage.
pub fn sampler_entry(binding: u32, kind: wgpu::SamplerBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(kind),
        count: None,
    }
}

/// One full-screen triangle of `pipeline` into `target`, cleared first, in a debug group.
pub fn fullscreen(
    encoder: &mut wgpu::CommandEncoder,
    label: &str,
    target: &wgpu::TextureView,
    pipeline: &wgpu::RenderPipeline,
    group: &wgpu::BindGroup,
) {
    encoder.push_debug_group(label);
    {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.draw(0..3, 0..1);
    }
    encoder.pop_debug_group();
}

/// A pipeline drawing one full-screen triangle (`vs` of `module`, no vertex buffers, no
/// depth) with fragment entry `entry` into `target`, bind group 0 laid out as `layout`.
pub fn fullscreen_pipeline(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    module: &wgpu::ShaderModule,
    entry: &str,
    target: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            targets: &[Some(target.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A pass drawing over what `target` holds, against `depth` (cleared to the far plane, or
/// kept from the pass before).
pub fn scene_pass<'a>(
    encoder: &'a mut wgpu::CommandEncoder,
    label: &str,
    target: &wgpu::TextureView,
    depth: &wgpu::TextureView,
    clear_depth: bool,
) -> wgpu::RenderPass<'a> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Load,
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(wgpu::Operations {
                // Reversed depth: 0 is the far plane.
                load: if clear_depth {
                    wgpu::LoadOp::Clear(0.0)
                } else {
                    wgpu::LoadOp::Load
                },
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

/// WGSL of a pass with the shared header in front.
pub fn with_common(pass: &str) -> String {
    format!(
        "{}\n{}",
        include_str!("../../../../shaders/common.wgsl"),
        pass
    )
}
