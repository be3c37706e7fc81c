//! The picture on the page, for both clients: the [`Renderer`] with what it takes to make
//! it again when the browser takes the GPU away (the canvas, the API, the track's meshes,
//! the cars' models, the sun and shadows), and the frame rate.
//!
//! The race never waits for the picture: [`Display::draw`] cannot fail. A lost device (or a
//! frame that cannot be drawn) drops the renderer; new ones are tried, each with a new
//! instance and adapter, after waits that grow from [`RETRY_FIRST_DELAY_MS`] by
//! [`RETRY_FACTOR`] up to [`RETRY_MAX_DELAY_MS`]. After [`WEBGPU_TRIES`] WebGPU failures in
//! a row it draws with WebGL2 instead, on a fresh canvas (a canvas keeps the first kind of
//! context it gave out). [`Display::describe`] says where it stands, in words for the page.

use crate::camera::Camera;
use crate::loading::Picture;
use crate::mesh::{CarModel, Place};
use crate::render::{Api, CarPose, Renderer, material};
use crate::scenery::Scenery;
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::{JsCast, JsValue};

/// Wait before the first try at a new renderer after a loss, ms. Raising it gives a driver
/// longer to come back before it is asked again (right after a loss Chromium may answer
/// with no adapter at all), and leaves the screen without a picture longer.
pub const RETRY_FIRST_DELAY_MS: f64 = 250.0;
/// What each failed try multiplies the wait before the next by (1: the same wait every
/// time). Raising it backs off faster from a device that keeps failing.
pub const RETRY_FACTOR: f64 = 2.0;
/// Longest wait between tries, ms: a device that never comes back is still asked again
/// this often. Raising it costs less work on a dead GPU and gives a slower comeback.
pub const RETRY_MAX_DELAY_MS: f64 = 10_000.0;
/// WebGPU renderers in a row that fail (cannot be made, or lose their device within
/// [`STABLE_MS`]) before WebGL2 is tried instead. Raising it gives WebGPU more chances
/// and leaves the screen without a picture longer when WebGPU is broken for good.
pub const WEBGPU_TRIES: u32 = 3;
/// A renderer that has drawn this long without losing its device has recovered, ms: a
/// later loss starts over at the first wait and counts WebGPU's failures from zero.
/// Raising it treats devices that fail after a while as failing for good sooner.
pub const STABLE_MS: f64 = 5_000.0;
/// How long the page says that it draws with WebGL2 now, ms, once it does.
pub const NOTICE_MS: f64 = 6_000.0;

/// The wait before try `attempt` (1 the first) of an episode, ms.
pub fn retry_delay_ms(attempt: u32) -> f64 {
    let doublings = attempt.saturating_sub(1).min(64) as i32;
    (RETRY_FIRST_DELAY_MS * RETRY_FACTOR.powi(doublings)).min(RETRY_MAX_DELAY_MS)
}

/// A renderer being made, for the next frame to take: the API it was tried with and what
/// came of it.
type Pending = Rc<RefCell<Option<(Api, Result<Renderer, String>)>>>;

/// Where the picture stands.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// A renderer draws every frame.
    Drawing,
    /// No renderer: the next try starts at page time `at_ms` (`Date.now()`).
    Waiting { at_ms: f64 },
    /// No renderer: one is being made.
    Making,
}

pub struct Display {
    /// `None` while there is no working one (waiting for, or making, the next).
    renderer: Option<Renderer>,
    /// The canvas drawn on; replaced by a fresh one for WebGL2 (see [`fresh_canvas`]).
    canvas: web_sys::HtmlCanvasElement,
    /// What the next renderer is made with: `WebGpu` or `WebGl2`, never `Auto`.
    api: Api,
    /// WebGPU was given up for WebGL2, and WebGL2 has drawn since.
    fell_back: bool,
    fallback_drawn: bool,
    phase: Phase,
    /// Tries made in this episode of losses (0: none since the picture was last stable).
    attempt: u32,
    /// WebGPU and WebGL2 renderers that failed in a row in this episode.
    webgpu_failures: u32,
    webgl2_failures: u32,
    /// Why the last renderer went or the last try failed.
    last_error: Option<String>,
    /// Page time the renderer in use was made, ms.
    made_at_ms: f64,
    /// Page time until which the page says it draws with WebGL2 now, ms.
    notice_until_ms: f64,
    scenery: Option<(Scenery, Vec<Option<Picture>>)>,
    cars: Vec<CarModel>,
    /// The sun (unit vector towards it) and shadows on or off, kept here so that a new
    /// renderer gets them.
    sun: glam::Vec3,
    shadows: bool,
    /// The track's scenery (terrain, buildings, props) drawn or left out.
    show_scenery: bool,
    /// The participant's view over the picture (a run of an experiment), kept here too.
    view: Option<crate::study::ParticipantView>,
    pending: Pending,
    /// Renderers made again after a lost device.
    pub recoveries: u32,
    /// Frames drawn, all renderers together.
    drawn_frames: u64,
    frames: u32,
    fps: f64,
    fps_since: f64,
}

/// Page time, ms (wall clock: a tab in the background holds the tries back, as its
/// frames stop).
fn now_ms() -> f64 {
    js_sys::Date::now()
}

impl Display {
    /// Draws on `canvas` through `api` (`auto`, `webgpu`, `webgl2`).
    pub async fn new(canvas: web_sys::HtmlCanvasElement, api: &str) -> Result<Display, String> {
        let renderer = Renderer::new(canvas.clone(), Api::parse(api)?).await?;
        let api = if renderer.api == "webgpu" {
            Api::WebGpu
        } else {
            Api::WebGl2
        };
        Ok(Display {
            sun: renderer.sun,
            shadows: renderer.shadows,
            show_scenery: renderer.scenery,
            view: None,
            renderer: Some(renderer),
            canvas,
            api,
            fell_back: false,
            fallback_drawn: false,
            phase: Phase::Drawing,
            attempt: 0,
            webgpu_failures: 0,
            webgl2_failures: 0,
            last_error: None,
            made_at_ms: now_ms(),
            notice_until_ms: 0.0,
            scenery: None,
            cars: Vec::new(),
            pending: Default::default(),
            recoveries: 0,
            drawn_frames: 0,
            frames: 0,
            fps: 0.0,
            fps_since: 0.0,
        })
    }

    /// The renderer, unless it is gone or its device lost (then nothing is uploaded to it:
    /// the next one gets everything).
    fn working(&mut self) -> Option<&mut Renderer> {
        self.renderer.as_mut().filter(|r| !r.is_lost())
    }

    /// The track's meshes and materials, with its images decoded.
    pub fn set_track(&mut self, scenery: Scenery, pictures: Vec<Option<Picture>>) {
        if let Some(renderer) = self.working() {
            show_track(renderer, &scenery, &pictures);
        }
        self.scenery = Some((scenery, pictures));
    }

    pub fn has_track(&self) -> bool {
        self.scenery.is_some()
    }

    /// Adds a car model; its index for [`CarPose::model`] (every renderer gets the models
    /// in this order, so the index holds for the next one too).
    pub fn add_car(&mut self, model: CarModel) -> usize {
        if let Some(renderer) = self.working() {
            renderer.add_car(&model);
        }
        self.cars.push(model);
        self.cars.len() - 1
    }

    /// Car model `k` is `model` from now on (a new paint).
    pub fn set_car(&mut self, k: usize, model: CarModel) {
        if k >= self.cars.len() {
            return;
        }
        if let Some(renderer) = self.working() {
            renderer.set_car(k, &model);
        }
        self.cars[k] = model;
    }

    /// One frame `dt` s after the last: counts it, and draws it if there is a renderer.
    /// Without one (the device lost) it tries for a new one when the next try is due; it
    /// never fails, so that the race goes on without a picture.
    pub fn draw(
        &mut self,
        camera: &Camera,
        poses: &[CarPose],
        marks: &[crate::skid::MarkVertex],
        puffs: &[crate::smoke::PuffVertex],
        dt: f64,
    ) {
        self.frames += 1;
        self.fps_since += dt;
        if self.fps_since >= 0.5 {
            self.fps = f64::from(self.frames) / self.fps_since;
            self.frames = 0;
            self.fps_since = 0.0;
        }
        let now = now_ms();
        let made = self.pending.borrow_mut().take();
        match made {
            Some((_, Ok(renderer))) => self.install(renderer, now),
            Some((api, Err(e))) => self.failed(api, e, now),
            None => {}
        }
        if let Some(renderer) = self.renderer.take_if(|r| r.is_lost()) {
            self.lost(&renderer, "the device was lost".into(), now);
        }
        if self.phase == Phase::Drawing && self.attempt > 0 && now - self.made_at_ms >= STABLE_MS {
            // Drawn long enough: the next loss is a new episode.
            self.attempt = 0;
            self.webgpu_failures = 0;
            self.webgl2_failures = 0;
        }
        if let Phase::Waiting { at_ms } = self.phase
            && now >= at_ms
        {
            self.try_again(now);
        }
        let Some(renderer) = self.renderer.as_mut() else {
            return;
        };
        renderer.sun = self.sun;
        renderer.shadows = self.shadows;
        renderer.scenery = self.show_scenery;
        renderer.set_view(self.view);
        let drawn = renderer.render(camera, poses, marks, puffs);
        match (drawn, self.renderer.take()) {
            (Ok(()), renderer) => {
                self.renderer = renderer;
                self.drawn_frames += 1;
            }
            (Err(e), Some(renderer)) => {
                self.lost(&renderer, format!("a frame could not be drawn: {e}"), now);
            }
            (Err(_), None) => {}
        }
    }

    /// A new renderer works: it gets the track, the cars and the canvas's size.
    fn install(&mut self, mut renderer: Renderer, now: f64) {
        if let Some((scenery, pictures)) = &self.scenery {
            show_track(&mut renderer, scenery, pictures);
        }
        for model in &self.cars {
            renderer.add_car(model);
        }
        // The page may have resized the canvas while this one was being made.
        renderer.resize(self.canvas.width(), self.canvas.height());
        web_sys::console::info_1(
            &format!(
                "GPU: drawing again with {} (try {})",
                renderer.api, self.attempt
            )
            .into(),
        );
        if self.fell_back && renderer.api == "webgl2" && !self.fallback_drawn {
            self.fallback_drawn = true;
            self.notice_until_ms = now + NOTICE_MS;
        }
        self.renderer = Some(renderer);
        self.recoveries += 1;
        self.made_at_ms = now;
        self.phase = Phase::Drawing;
    }

    /// `renderer` is useless (`why`): one made soon before counts as a failed try.
    fn lost(&mut self, renderer: &Renderer, why: String, now: f64) {
        web_sys::console::warn_1(&format!("GPU: no picture: {why}").into());
        if now - self.made_at_ms >= STABLE_MS {
            // It had worked for a while: a fresh start, as after one driver reset.
            self.attempt = 0;
            self.webgpu_failures = 0;
            self.webgl2_failures = 0;
        } else if renderer.api == "webgpu" {
            self.webgpu_failures += 1;
        } else {
            self.webgl2_failures += 1;
        }
        self.last_error = Some(why);
        self.schedule(now);
    }

    /// A try with `api` did not give a renderer (`why`).
    fn failed(&mut self, api: Api, why: String, now: f64) {
        web_sys::console::warn_1(&format!("GPU: try {} failed: {why}", self.attempt).into());
        if api == Api::WebGl2 {
            self.webgl2_failures += 1;
        } else {
            self.webgpu_failures += 1;
        }
        self.last_error = Some(why);
        self.schedule(now);
    }

    /// The next try, after the backoff; on WebGL2 once WebGPU has failed often enough.
    fn schedule(&mut self, now: f64) {
        self.attempt += 1;
        if self.api == Api::WebGpu && self.webgpu_failures >= WEBGPU_TRIES {
            self.api = Api::WebGl2;
            self.fell_back = true;
        }
        self.phase = Phase::Waiting {
            at_ms: now + retry_delay_ms(self.attempt),
        };
    }

    /// Starts try [`Display::attempt`]: a new renderer (and with it a new instance and
    /// adapter: the old instance may be gone) for the next frame to take.
    fn try_again(&mut self, now: f64) {
        web_sys::console::info_1(
            &format!("GPU: try {} with {}", self.attempt, api_name(self.api)).into(),
        );
        if self.api == Api::WebGl2 {
            // WebGL2 on a canvas that gave out a WebGPU context (or a lost WebGL2 one)
            // gets nothing: a fresh canvas in its place.
            match fresh_canvas(&self.canvas) {
                Ok(canvas) => self.canvas = canvas,
                Err(e) => return self.failed(self.api, e, now),
            }
        }
        self.phase = Phase::Making;
        let (canvas, api, pending) = (self.canvas.clone(), self.api, self.pending.clone());
        wasm_bindgen_futures::spawn_local(async move {
            let made = Renderer::new(canvas, api).await;
            *pending.borrow_mut() = Some((api, made));
        });
    }

    /// Takes the GPU device away, as a driver reset would (for tests of the recovery).
    pub fn lose_device(&self) {
        if let Some(renderer) = &self.renderer {
            renderer.device.destroy();
        }
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        if let Some(renderer) = self.working() {
            renderer.resize(width, height);
        }
    }

    /// Width over height of the picture.
    pub fn aspect(&self) -> f32 {
        self.renderer.as_ref().map_or_else(
            || self.canvas.width() as f32 / self.canvas.height().max(1) as f32,
            Renderer::aspect,
        )
    }

    pub fn sun(&self) -> glam::Vec3 {
        self.sun
    }

    /// Puts the sun in direction (`x`, `y`, `z`) (towards it, world axes, z up); a sun at
    /// or below the horizon is ignored.
    pub fn set_sun(&mut self, x: f32, y: f32, z: f32) {
        let sun = glam::Vec3::new(x, y, z);
        if sun.z > 0.0 {
            self.sun = sun.normalize();
        }
    }

    /// The sun of `hours` local solar time (on [`crate::sun::DAY`] at
    /// [`crate::sun::LATITUDE`]).
    pub fn set_time_of_day(&mut self, hours: f64) {
        self.sun = crate::sun::direction(hours, crate::sun::LATITUDE, crate::sun::DAY);
    }

    pub fn set_shadows(&mut self, on: bool) {
        self.shadows = on;
    }

    /// The track's scenery drawn (on) or only what the cars drive on (off: for a slow
    /// machine).
    pub fn set_scenery(&mut self, on: bool) {
        self.show_scenery = on;
    }

    /// Draws the participant's view (the condition's impairment and the detection task's
    /// stimulus) over the picture from the next frame on; None: the picture as it is.
    pub fn set_view(&mut self, view: Option<crate::study::ParticipantView>) {
        self.view = view;
    }

    /// `ok`, `recovering` (no picture, trying for one), `webgl2-fallback` (drawing with
    /// WebGL2 after WebGPU kept failing) or `failed` (no picture, WebGL2 failed too:
    /// still trying, at longer and longer waits).
    pub fn status(&self) -> &'static str {
        match self.phase {
            Phase::Drawing if self.fell_back => "webgl2-fallback",
            Phase::Drawing => "ok",
            _ if self.api == Api::WebGl2 && self.webgl2_failures > 0 => "failed",
            _ => "recovering",
        }
    }

    /// What the page tells the player about the picture; empty when there is nothing to
    /// say (drawing as usual).
    pub fn message(&self) -> String {
        let n = self.attempt;
        match self.status() {
            "ok" => String::new(),
            "webgl2-fallback" if now_ms() < self.notice_until_ms => {
                "Drawing with WebGL2 now: WebGPU kept failing on this machine.".into()
            }
            "webgl2-fallback" => String::new(),
            "failed" => format!(
                "No picture: the graphics device will not start yet. Still trying (try {n}); \
                 the race goes on."
            ),
            _ if self.fell_back && !self.fallback_drawn => {
                format!("WebGPU keeps failing: switching to WebGL2 (try {n})…")
            }
            _ => format!("The graphics device was lost: restarting it (try {n})…"),
        }
    }

    /// What `window.hempster.state()` adds for the picture: `fps`, `gpu` (`webgpu` or
    /// `webgl2`: what draws, or what the next try uses), `gpu_recoveries`, `gpu_status`
    /// (see [`Display::status`]), `gpu_message` (for the player, empty when all is well),
    /// `gpu_try` (tries in this episode of losses), `gpu_retry_in_ms` (until the next try,
    /// null unless waiting for it), `gpu_error` (why the last renderer went or try failed),
    /// `gpu_frames` (frames drawn), `textures` (the track's images on the GPU), `shadows`
    /// and `draws`, `triangles` and `instances` (what the last frame drew after culling and
    /// the levels of detail; instances: copies of the scenery's props), `props` (the
    /// scenery's instanced props and how many copies each has).
    pub fn describe(&self, v: &mut serde_json::Value) {
        let textures = self
            .scenery
            .as_ref()
            .map_or(0, |(_, p)| p.iter().flatten().count());
        v["textures"] = serde_json::json!(textures);
        v["shadows"] = serde_json::json!(self.shadows);
        v["scenery"] = serde_json::json!(self.show_scenery);
        v["draws"] = serde_json::json!(self.renderer.as_ref().map_or(0, |r| r.drawn));
        v["triangles"] = serde_json::json!(self.renderer.as_ref().map_or(0, |r| r.triangles));
        v["instances"] = serde_json::json!(self.renderer.as_ref().map_or(0, |r| r.instances));
        if let Some((scenery, _)) = &self.scenery {
            v["props"] = scenery
                .props
                .iter()
                .map(|p| {
                    let copies: usize = p.cells.iter().map(|c| c.instances.len()).sum();
                    (p.name.clone(), serde_json::json!(copies))
                })
                .collect::<serde_json::Map<_, _>>()
                .into();
        }
        v["smoke_drawn"] = serde_json::json!(self.renderer.as_ref().map_or(0, |r| r.puffs_drawn));
        v["skid_triangles"] =
            serde_json::json!(self.renderer.as_ref().map_or(0, |r| r.marks_drawn));
        v["fps"] = serde_json::json!((self.fps * 10.0).round() / 10.0);
        v["gpu"] = serde_json::json!(self.renderer.as_ref().map_or(api_name(self.api), |r| r.api));
        v["gpu_recoveries"] = serde_json::json!(self.recoveries);
        v["gpu_status"] = serde_json::json!(self.status());
        v["gpu_message"] = serde_json::json!(self.message());
        v["gpu_try"] = serde_json::json!(self.attempt);
        v["gpu_retry_in_ms"] = match self.phase {
            Phase::Waiting { at_ms } => serde_json::json!((at_ms - now_ms()).max(0.0).round()),
            _ => serde_json::Value::Null,
        };
        v["gpu_error"] = serde_json::json!(self.last_error);
        v["gpu_frames"] = serde_json::json!(self.drawn_frames);
        v["gpu_srgb"] = serde_json::json!(self.renderer.as_ref().map(|r| r.srgb()));
        v["models"] = self
            .cars
            .iter()
            .map(|m| {
                let count = |f: fn(&Place) -> bool| m.parts.iter().filter(|p| f(&p.place)).count();
                let mut wheels: Vec<usize> = m
                    .parts
                    .iter()
                    .filter_map(|p| match p.place {
                        Place::Wheel(k) => Some(k),
                        _ => None,
                    })
                    .collect();
                wheels.dedup();
                serde_json::json!({
                    "file": m.file,
                    "wheels": wheels.len(),
                    "lights": count(|p| matches!(p, Place::Light(_))),
                    "glass": count(|p| *p == Place::Glass),
                    "parts": m.parts.len(),
                    "triangles": m.parts.iter().map(|p| p.vertices.len() / 3).sum::<usize>(),
                    // The paint's base colour (linear), where the model has a `Paint`.
                    "paint": m
                        .materials
                        .iter()
                        .find(|x| x.name == sim_core::model::PAINT)
                        .map(|x| [x.base_color[0], x.base_color[1], x.base_color[2]]),
                })
            })
            .collect();
    }
}

fn api_name(api: Api) -> &'static str {
    if api == Api::WebGl2 {
        "webgl2"
    } else {
        "webgpu"
    }
}

/// A new `<canvas>` in `old`'s place in the page: `cloneNode` copies its attributes (id,
/// class, style, and its pixel size, which the page keeps in `width` and `height`), and
/// the page sizes whichever canvas has the id from then on.
fn fresh_canvas(old: &web_sys::HtmlCanvasElement) -> Result<web_sys::HtmlCanvasElement, String> {
    // Through Reflect: the crate's web-sys features have no `Node` or `Element`.
    let call = |name: &str, arg: &JsValue| -> Result<JsValue, String> {
        let f: js_sys::Function = js_sys::Reflect::get(old, &name.into())
            .ok()
            .and_then(|f| f.dyn_into().ok())
            .ok_or_else(|| format!("the canvas has no {name}"))?;
        f.call1(old, arg)
            .map_err(|e| format!("{name} of the canvas failed: {e:?}"))
    };
    let new: web_sys::HtmlCanvasElement = call("cloneNode", &JsValue::FALSE)?
        .dyn_into()
        .map_err(|_| "the canvas's copy is no canvas".to_string())?;
    call("replaceWith", &new)?;
    new.set_width(old.width());
    new.set_height(old.height());
    Ok(new)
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
    renderer.set_track(scenery, &pictures);
}
