//! The picture on the page, for both clients: the [`Renderer`] with what it takes to make
//! it again when the browser takes the GPU away (the canvas, the API, the track's meshes,
//! the cars' models), and the frame rate. A lost device is replaced while the race goes on.

use crate::camera::Camera;
use crate::loading::Picture;
use crate::mesh::CarModel;
use crate::render::{Api, CarPose, Renderer, material};
use crate::scenery::Scenery;
use std::cell::RefCell;
use std::rc::Rc;

/// A renderer being made (after the device was lost), for the next frame to take.
type Pending = Rc<RefCell<Option<Result<Renderer, String>>>>;

pub struct Display {
    renderer: Renderer,
    canvas: web_sys::HtmlCanvasElement,
    api: Api,
    scenery: Option<(Scenery, Vec<Option<Picture>>)>,
    cars: Vec<CarModel>,
    pending: Pending,
    making: bool,
    /// Renderers made again after a lost device.
    pub recoveries: u32,
    frames: u32,
    fps: f64,
    fps_since: f64,
}

impl Display {
    /// Draws on `canvas` through `api` (`auto`, `webgpu`, `webgl2`).
    pub async fn new(canvas: web_sys::HtmlCanvasElement, api: &str) -> Result<Display, String> {
        let api = Api::parse(api)?;
        let renderer = Renderer::new(canvas.clone(), api).await?;
        Ok(Display {
            renderer,
            canvas,
            api,
            scenery: None,
            cars: Vec::new(),
            pending: Default::default(),
            making: false,
            recoveries: 0,
            frames: 0,
            fps: 0.0,
            fps_since: 0.0,
        })
    }

    /// The track's meshes and materials, with its images decoded.
    pub fn set_track(&mut self, scenery: Scenery, pictures: Vec<Option<Picture>>) {
        show_track(&mut self.renderer, &scenery, &pictures);
        self.scenery = Some((scenery, pictures));
    }

    pub fn has_track(&self) -> bool {
        self.scenery.is_some()
    }

    /// Adds a car model; its index for [`CarPose::model`].
    pub fn add_car(&mut self, model: CarModel) -> usize {
        let k = self.renderer.add_car(&model);
        self.cars.push(model);
        k
    }

    /// One frame `dt` s after the last: counts it, and draws it unless the device is lost
    /// (then a new renderer is on its way, and the frame after it is ready draws again).
    pub fn draw(&mut self, camera: &Camera, poses: &[CarPose], dt: f64) -> Result<(), String> {
        self.frames += 1;
        self.fps_since += dt;
        if self.fps_since >= 0.5 {
            self.fps = f64::from(self.frames) / self.fps_since;
            self.frames = 0;
            self.fps_since = 0.0;
        }
        let made = self.pending.borrow_mut().take();
        if let Some(made) = made {
            let mut renderer = made.map_err(|e| format!("the GPU did not come back: {e}"))?;
            if let Some((scenery, pictures)) = &self.scenery {
                show_track(&mut renderer, scenery, pictures);
            }
            for model in &self.cars {
                renderer.add_car(model);
            }
            renderer.sun = self.renderer.sun;
            renderer.shadows = self.renderer.shadows;
            renderer.resize(self.canvas.width(), self.canvas.height());
            self.renderer = renderer;
            self.recoveries += 1;
            self.making = false;
        }
        if self.renderer.is_lost() {
            if !self.making {
                self.making = true;
                let (canvas, api, pending) = (self.canvas.clone(), self.api, self.pending.clone());
                wasm_bindgen_futures::spawn_local(async move {
                    let made = Renderer::new(canvas, api).await;
                    *pending.borrow_mut() = Some(made);
                });
            }
            return Ok(());
        }
        self.renderer.render(camera, poses)
    }

    /// Takes the GPU device away, as a driver reset would (for tests of the recovery).
    pub fn lose_device(&self) {
        self.renderer.device.destroy();
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        self.renderer.resize(width, height);
    }

    /// Width over height of the picture.
    pub fn aspect(&self) -> f32 {
        self.renderer.aspect()
    }

    pub fn sun(&self) -> glam::Vec3 {
        self.renderer.sun
    }

    /// Puts the sun in direction (`x`, `y`, `z`) (towards it, world axes, z up); a sun at
    /// or below the horizon is ignored.
    pub fn set_sun(&mut self, x: f32, y: f32, z: f32) {
        let sun = glam::Vec3::new(x, y, z);
        if sun.z > 0.0 {
            self.renderer.sun = sun.normalize();
        }
    }

    /// The sun of `hours` local solar time (on [`crate::sun::DAY`] at
    /// [`crate::sun::LATITUDE`]).
    pub fn set_time_of_day(&mut self, hours: f64) {
        self.renderer.sun = crate::sun::direction(hours, crate::sun::LATITUDE, crate::sun::DAY);
    }

    pub fn set_shadows(&mut self, on: bool) {
        self.renderer.shadows = on;
    }

    /// What `window.hempster.state()` adds for the picture: `fps`, `gpu` (`webgpu` or
    /// `webgl2`), `gpu_recoveries`, `textures` (the track's images on the GPU), `shadows` and `draws` (what
    /// the last frame drew after culling).
    pub fn describe(&self, v: &mut serde_json::Value) {
        let textures = self
            .scenery
            .as_ref()
            .map_or(0, |(_, p)| p.iter().flatten().count());
        v["textures"] = serde_json::json!(textures);
        v["shadows"] = serde_json::json!(self.renderer.shadows);
        v["draws"] = serde_json::json!(self.renderer.drawn);
        v["fps"] = serde_json::json!((self.fps * 10.0).round() / 10.0);
        v["gpu"] = serde_json::json!(self.renderer.api);
        v["gpu_recoveries"] = serde_json::json!(self.recoveries);
    }
}

fn show_track(renderer: &mut Renderer, scenery: &Scenery, pictures: &[Option<Picture>]) {
    let pictures: Vec<Option<material::Picture>> = pictures
        .iter()
        .map(|p| {
            p.as_ref().map(|(bitmap, srgb)| material::Picture {
                bitmap,
                srgb: *srgb,
            })
        })
        .collect();
    renderer.set_track(&scenery.meshes, &scenery.materials, &pictures);
}

/// The page's controls that both clients have (their `input`, `camera` and `display`
/// fields): one `#[wasm_bindgen] impl` block of them for `$client`.
macro_rules! page_controls {
    ($client:ident) => {
        #[wasm_bindgen::prelude::wasm_bindgen]
        impl $client {
            /// The controls from now on (steering -1..1, positive left; pedals 0..1;
            /// `shift` -1, 0 or +1 applies once, kept until a tick takes it).
            pub fn set_input(
                &mut self,
                steering: f32,
                throttle: f32,
                brake: f32,
                handbrake: f32,
                shift: i8,
            ) {
                let keep = if self.input.shift != 0 {
                    self.input.shift
                } else {
                    shift
                };
                self.input = sim_core::input::DriverInput {
                    steering,
                    throttle,
                    brake,
                    handbrake,
                    shift: keep,
                }
                .sanitized();
            }

            /// The next camera (chase, cockpit, free); its name.
            pub fn cycle_camera(&mut self) -> String {
                self.camera.cycle().name().to_string()
            }

            /// Moves the free camera (m) and turns it (rad).
            pub fn fly(&mut self, ahead: f64, right: f64, up: f64, yaw: f32, pitch: f32) {
                self.camera.fly(ahead, right, up, yaw, pitch);
            }

            pub fn resize(&mut self, width: u32, height: u32) {
                self.display.resize(width, height);
            }

            /// Takes the GPU device away, as a driver reset would (for tests of the
            /// recovery).
            pub fn lose_device(&mut self) {
                self.display.lose_device();
            }

            /// Puts the sun in direction (`x`, `y`, `z`) (towards it, world axes, z up).
            pub fn set_sun(&mut self, x: f32, y: f32, z: f32) {
                self.display.set_sun(x, y, z);
            }

            /// Puts the sun where it stands at `hours` (local solar time, 12 is noon).
            pub fn set_time_of_day(&mut self, hours: f64) {
                self.display.set_time_of_day(hours);
            }

            /// Sun shadows on or off.
            pub fn set_shadows(&mut self, on: bool) {
                self.display.set_shadows(on);
            }
        }
    };
}
pub(crate) use page_controls;
