//! The page's handle on the game (`new Client(...)` in `app.js`): a local race simulated
//! here at 120 Hz on the page's clock, drawn by the [`Renderer`] every animation frame, and
//! its state as JSON for the HUD and `window.hempster`.

use crate::camera::Camera;
use crate::display::Display;
use crate::game::LocalGame;
use crate::loading::LoadedTrack;
use crate::mesh::{car_model, wheel_poses};
use crate::render::CarPose;
use sim_core::input::DriverInput;
use sim_core::tick::TICK_HZ;
use wasm_bindgen::prelude::*;

/// Longest stretch of simulation one frame may catch up, s: a tab in the background does
/// not come back to a minute of ticks at once.
const MAX_CATCH_UP: f64 = 0.25;

#[wasm_bindgen]
pub struct Client {
    game: LocalGame,
    display: Display,
    camera: Camera,
    /// Per car: its model index in the renderer.
    models: Vec<usize>,
    input: DriverInput,
    /// Page time of the last frame, ms, and simulation time owed, s.
    last_ms: Option<f64>,
    owed: f64,
    /// The simulation holds still (automation: the same picture frame after frame).
    paused: bool,
    /// The player's body box (centre, half extents) and the ground's height, body frame.
    footprint: (glam::Vec3, glam::Vec3, f32),
}

crate::display::page_controls!(Client);

#[wasm_bindgen]
impl Client {
    /// A local race on `track` (from [`crate::loading::load_track`]): the player in `car` behind
    /// `ai` autopilots, `laps` laps, drawn on `canvas` through `gpu` (`auto`, `webgpu` or
    /// `webgl2`).
    pub async fn local(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        track: LoadedTrack,
        car: String,
        ai: u32,
        laps: u32,
    ) -> Result<Client, JsError> {
        let LoadedTrack {
            track,
            scenery,
            pictures,
            ..
        } = track;
        let game = LocalGame::new(&track, &car, ai, laps).map_err(|e| JsError::new(&e))?;
        let mut display = Display::new(canvas, &gpu)
            .await
            .map_err(|e| JsError::new(&e))?;
        display.set_track(scenery, pictures);
        let world = game.grid().world();
        let mut models = Vec::new();
        let mut footprint = (glam::Vec3::ZERO, glam::Vec3::ONE, 0.0);
        for (k, car) in game.grid().cars().iter().enumerate() {
            let vehicle = world.vehicle(car.id).expect("spawned");
            let paint = if k == game.player() {
                [0.8, 0.08, 0.05]
            } else if k % 2 == 0 {
                [0.9, 0.9, 0.92]
            } else {
                [0.1, 0.25, 0.7]
            };
            let model = car_model(vehicle, paint);
            if k == game.player() {
                let (mut lo, mut hi) = (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN));
                for v in &model.body {
                    lo = lo.min(glam::Vec3::from_array(v.position));
                    hi = hi.max(glam::Vec3::from_array(v.position));
                }
                let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
                let ground = model.hubs.iter().map(|h| h.z).fold(f32::MAX, f32::min) - radius;
                footprint = ((lo + hi) / 2.0, (hi - lo) / 2.0, ground);
            }
            models.push(display.add_car(model));
        }
        let mut client = Client {
            game,
            display,
            camera: Camera::new(),
            models,
            input: DriverInput::default(),
            last_ms: None,
            owed: 0.0,
            paused: false,
            footprint,
        };
        client.follow(1.0);
        Ok(client)
    }

    /// One animation frame at page time `now_ms`: the ticks owed, then a picture.
    pub fn frame(&mut self, now_ms: f64) -> Result<(), JsError> {
        let dt = self
            .last_ms
            .map_or(0.0, |t| ((now_ms - t) / 1000.0).clamp(0.0, MAX_CATCH_UP));
        self.last_ms = Some(now_ms);
        self.owed += dt;
        let tick = 1.0 / f64::from(TICK_HZ);
        if self.paused {
            self.owed = 0.0;
        }
        while self.owed >= tick {
            self.game.step(self.input);
            self.input.shift = 0;
            self.owed -= tick;
        }
        self.follow(dt);
        let poses = self.poses();
        // Never an error: without a picture (a lost GPU) the race goes on.
        self.display.draw(&self.camera, &poses, dt);
        Ok(())
    }

    /// Hands the player's car to an autopilot (`on`) or back.
    pub fn set_autopilot(&mut self, on: bool) {
        self.game.set_autopilot(on);
    }

    /// Holds the simulation still (or lets it go on); the picture keeps being drawn.
    pub fn pause(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Where on the canvas (fractions of its width and height from the top left) three
    /// points of the player's surroundings are: `shadow`, on the ground just beyond the
    /// car's footprint away from the sun (inside its shadow), `lit`, on the ground 1.5 m
    /// beside the car on the sun's side, and `car`, the body's centre. JSON.
    pub fn probe(&self) -> String {
        let id = self.game.grid().cars()[self.game.player()].id;
        let world = self.game.grid().world();
        let (Some(position), Some(frame)) = (world.world_position(id), world.body_frame(id)) else {
            return "{}".into();
        };
        let (centre, half, ground) = self.footprint;
        let rot = frame.rotation;
        let sun = self.display.sun();
        let away = (-glam::Vec3::new(sun.x, sun.y, 0.0)).normalize_or(glam::Vec3::X);
        let d = rot.inverse() * away;
        let extent = d.x.abs() * half.x + d.y.abs() * half.y;
        let shadow = glam::Vec3::new(
            centre.x + d.x * (extent + 0.3),
            centre.y + d.y * (extent + 0.3),
            ground,
        );
        let side = if (rot * glam::Vec3::X).dot(sun) > 0.0 {
            1.0
        } else {
            -1.0
        };
        let lit = glam::Vec3::new(centre.x + side * (half.x + 1.5), centre.y, ground);
        let aspect = self.display.aspect();
        let view_proj = self.camera.view_proj(aspect);
        let screen = |p: glam::Vec3| {
            let world_p = position + (rot * p).as_dvec3();
            let q = view_proj.project_point3(self.camera.relative(world_p));
            [f64::from(q.x + 1.0) / 2.0, f64::from(1.0 - q.y) / 2.0]
        };
        serde_json::json!({
            "shadow": screen(shadow),
            "lit": screen(lit),
            "car": screen(centre),
        })
        .to_string()
    }

    /// The game as JSON: `{mode, tick, phase, countdown_s, laps, player, lap_time_s,
    /// best_lap_s, cars: [{id, name, speed_kmh, rpm, gear, lap, rank, position}], fps,
    /// gpu, gpu_recoveries, gpu_status, gpu_message, camera, input}` (the picture's fields:
    /// [`Display::describe`]).
    pub fn state(&self) -> String {
        let mut v = serde_json::to_value(self.game.state()).expect("plain data");
        self.display.describe(&mut v);
        v["camera"] = serde_json::json!(self.camera.mode.name());
        v["input"] = serde_json::json!({
            "steering": self.input.steering, "throttle": self.input.throttle,
            "brake": self.input.brake, "handbrake": self.input.handbrake,
        });
        v.to_string()
    }
}

impl Client {
    fn follow(&mut self, dt: f64) {
        let id = self.game.grid().cars()[self.game.player()].id;
        let world = self.game.grid().world();
        if let (Some(p), Some(f)) = (world.world_position(id), world.body_frame(id)) {
            self.camera.follow(p, f.rotation, dt);
        }
    }

    fn poses(&self) -> Vec<CarPose> {
        let world = self.game.grid().world();
        self.game
            .grid()
            .cars()
            .iter()
            .zip(&self.models)
            .filter_map(|(car, &model)| {
                let id = car.id;
                Some(CarPose {
                    model,
                    position: world.world_position(id)?,
                    rotation: world.body_frame(id)?.rotation,
                    wheels: wheel_poses(world.vehicle(id)?),
                })
            })
            .collect()
    }
}
