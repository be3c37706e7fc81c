//! The renderer (wgpu on WebGPU, or WebGL2 where the browser has no WebGPU): a shadow pass per cascade, the sky, the opaque forward pass
//! and the transparent one, the skid marks over them, and in a run of an experiment the participant's view over them,
//! each in its own file with its WGSL beside it in `shaders/`.
//! Every origin is made relative to the camera in `f64` before it becomes a `f32` matrix.

pub mod forward;
pub mod impair;
pub mod material;
pub mod mipmap;
pub mod shadow;
pub mod skid;
pub mod sky;

use crate::camera::{Camera, cascade, sphere_visible};
use crate::mesh::{CarModel, Lights, Mesh, Place, Vertex};
use glam::{DVec3, Mat4, Quat, Vec3};
use wgpu::util::DeviceExt;

/// Reversed depth: 1 near, 0 at infinity.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Where cascade 1 takes over from cascade 0, m from the camera, and their radii.
pub const CASCADE_SPLIT: f32 = 40.0;
pub const CASCADE_RADII: [f32; 2] = [45.0, 320.0];
/// Most draws a frame (track chunks, five parts a car, glass).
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

impl GpuMesh {
    /// Draws it in `pass` (its pipeline and bind groups already set).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_vertex_buffer(0, self.buffer.slice(..));
        pass.set_index_buffer(self.index.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.count, 0, 0..1);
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

/// One draw in the list: which mesh (a track chunk, or a car's part).
#[derive(Clone, Copy)]
pub enum MeshRef {
    Track(usize),
    Car(usize, usize),
}

/// One draw: its mesh, camera-relative matrix, tint and glow.
type Draw = (MeshRef, Mat4, [f32; 4], f32);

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
    materials: material::Materials,
    mipmaps: mipmap::MipmapPass,
    /// The participant's view (a run of an experiment); None draws straight to the screen.
    impair: Option<impair::ImpairPass>,
    track: Vec<GpuMesh>,
    cars: Vec<GpuCar>,
    /// The sun, unit vector towards it.
    pub sun: Vec3,
    /// Draw the sun's shadows (off: the maps stay cleared, everything is lit).
    pub shadows: bool,
    /// Set when the browser takes the device away (a driver reset, `destroy`): the
    /// renderer is then useless and a new one must be made.
    pub lost: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// `webgpu` or `webgl2`: what it draws with.
    pub api: &'static str,
    /// Draws the last frame's camera view took (after culling).
    pub drawn: usize,
    /// Triangles those draws held (after the cars' levels of detail).
    pub triangles: usize,
    /// Triangles of skid marks the last frame drew.
    pub marks_drawn: usize,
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
            materials,
            mipmaps,
            impair: None,
            track: Vec::new(),
            cars: Vec::new(),
            sun: Vec3::new(0.45, -0.55, 0.7).normalize(),
            shadows: true,
            lost,
            api: if webgpu { "webgpu" } else { "webgl2" },
            drawn: 0,
            triangles: 0,
        })
    }

    /// The scenery: its meshes, its materials and their images as the browser decoded
    /// them (in the scenery's order).
    pub fn set_track(
        &mut self,
        meshes: &[Mesh],
        materials: &[crate::scenery::Material],
        pictures: &[Option<material::Picture>],
    ) {
        self.materials.set(
            &self.device,
            &self.queue,
            &mut self.mipmaps,
            materials,
            pictures,
        );
        self.track = meshes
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

    /// Draws one frame from `camera`; the cars at `poses`, and the skid `marks`
    /// (camera-relative).
    pub fn render(
        &mut self,
        camera: &Camera,
        poses: &[CarPose],
        marks: &[crate::skid::MarkVertex],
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

        // The draw list: every track chunk, then each car's body, lights and wheels, then
        // every car's glass. Head and tail lights are on once the sun is low.
        let dusk = self.sun.z < 0.17;
        let mut draws: Vec<Draw> = Vec::new();
        for (k, m) in self.track.iter().enumerate() {
            draws.push((
                MeshRef::Track(k),
                Mat4::from_translation(camera.relative(m.origin)),
                [1.0; 4],
                0.0,
            ));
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
        // A draw's meshes, finest first (a track chunk has one).
        let meshes = |r: MeshRef| -> Option<&[GpuMesh]> {
            match r {
                MeshRef::Track(k) => self.track.get(k).map(std::slice::from_ref),
                MeshRef::Car(car, part) => self
                    .cars
                    .get(car)?
                    .parts
                    .get(part)
                    .map(|p| p.levels.as_slice()),
            }
        };
        // Each draw with its bounding sphere, camera-relative; the camera's view and each
        // cascade draw only those that reach into them, the view at the level of detail
        // its distance asks for, a cascade's shadows coarser.
        let all: Vec<(&[GpuMesh], u32, Vec3, bool)> = draws
            .iter()
            .enumerate()
            .filter_map(|(k, (r, m, _, _))| {
                let levels = meshes(*r)?;
                // An empty mesh draws nothing.
                let mesh = levels.first().filter(|m| m.count > 0)?;
                Some((
                    levels,
                    k as u32 * DRAW_STRIDE as u32,
                    m.transform_point3(mesh.centre),
                    k < opaque,
                ))
            })
            .collect();
        let pixels = self.config.height as f32 / (2.0 * (camera.fov_y / 2.0).tan());
        let seen = |clip: &Mat4, opaque: bool, least: usize| -> Vec<(&GpuMesh, u32)> {
            all.iter()
                .filter(|(levels, _, centre, o)| {
                    *o == opaque && sphere_visible(clip, *centre, levels[0].radius)
                })
                .filter_map(|(levels, offset, centre, _)| {
                    let level = crate::lod::level(centre.length(), pixels).max(least);
                    let mesh = &levels[level.min(levels.len() - 1)];
                    (mesh.count > 0).then_some((mesh, *offset))
                })
                .collect()
        };
        let (solid, glass) = (seen(&view_proj, true, 0), seen(&view_proj, false, 0));
        self.drawn = solid.len() + glass.len();
        self.triangles = solid
            .iter()
            .chain(&glass)
            .map(|(m, _)| m.count as usize / 3)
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
