//! The page's handle on an online game (`OnlineClient` in `app.js`): the [`Online`] state
//! machine, which the page feeds the socket's frames and drains of the frames to send, and
//! the [`Display`] drawing its cars: the player's own predicted, the others interpolated.

use crate::camera::Camera;
use crate::display::Display;
use crate::game::builtin_car;
use crate::loading::LoadedTrack;
use crate::mesh::car_model;
use crate::online::{Online, Want};
use crate::render::CarPose;
use sim_core::input::DriverInput;
use sim_core::vehicle::Vehicle;
use std::collections::BTreeMap;
use wasm_bindgen::prelude::*;

#[wasm_bindgen]
pub struct OnlineClient {
    online: Online,
    display: Display,
    camera: Camera,
    input: DriverInput,
    /// Renderer model per blueprint, and the grid the models were made for.
    models: BTreeMap<String, (usize, f32)>,
    spins: BTreeMap<u32, f32>,
    last_ms: Option<f64>,
    /// What a correction moved the player's car by, still to be eased out of the picture, m.
    smoothing: glam::DVec3,
}

/// Corrections up to this far are eased out of the picture, m; farther ones snap.
pub const SMOOTH_LIMIT: f64 = 2.0;
/// How fast an eased correction fades, 1/s (raising it shows more of the jump).
pub const SMOOTH_RATE: f64 = 10.0;

crate::display::page_controls!(OnlineClient);

#[wasm_bindgen]
impl OnlineClient {
    /// `kind` is `create` (then `arg` is the track and `laps` its laps), `join` or
    /// `spectate` (then `arg` is the room code). It draws on `canvas` through `gpu`
    /// (`auto`, `webgpu` or `webgl2`).
    pub async fn connect(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        name: String,
        car: String,
        kind: String,
        arg: String,
        laps: u8,
    ) -> Result<OnlineClient, JsError> {
        let want = match kind.as_str() {
            "create" => Want::Create {
                track: arg,
                laps,
                max_players: 16,
            },
            "join" => Want::Join(arg.to_uppercase()),
            "spectate" => Want::Spectate(arg.to_uppercase()),
            other => {
                return Err(JsError::new(&format!(
                    "no such way to play online: {other}"
                )));
            }
        };
        let display = Display::new(canvas, &gpu)
            .await
            .map_err(|e| JsError::new(&e))?;
        Ok(OnlineClient {
            online: Online::new(&name, &car, want),
            display,
            camera: Camera::new(),
            input: DriverInput::default(),
            models: BTreeMap::new(),
            spins: BTreeMap::new(),
            last_ms: None,
            smoothing: glam::DVec3::ZERO,
        })
    }

    /// A frame from the server.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) -> Result<(), JsError> {
        let before = self.own_position(now_ms);
        self.online
            .receive(bytes, now_ms)
            .map_err(|e| JsError::new(&e))?;
        // A reconciliation moved the car: draw it where it was and ease it over, unless the
        // jump is too large to hide.
        if let (Some(a), Some(b)) = (before, self.own_position(now_ms)) {
            let jump = a - b + self.smoothing;
            self.smoothing = if jump.length() <= SMOOTH_LIMIT {
                jump
            } else {
                glam::DVec3::ZERO
            };
        }
        Ok(())
    }

    /// The frames to send now, oldest first.
    pub fn take_outgoing(&mut self) -> Vec<js_sys::Uint8Array> {
        self.online
            .take_outgoing()
            .iter()
            .map(|f| js_sys::Uint8Array::from(f.as_slice()))
            .collect()
    }

    /// The track the lobby names, once; the page then calls [`OnlineClient::set_track`].
    pub fn wanted_track(&self) -> Option<String> {
        (!self.display.has_track())
            .then(|| self.online.track_name().map(str::to_string))
            .flatten()
    }

    /// The lobby's track, from [`crate::loading::load_track`].
    pub fn set_track(&mut self, track: LoadedTrack) -> Result<(), JsError> {
        if Some(track.name.as_str()) != self.online.track_name() {
            return Err(JsError::new(&format!(
                "the room races on {:?}, not {}",
                self.online.track_name(),
                track.name
            )));
        }
        self.display.set_track(track.scenery, track.pictures);
        self.online.set_track(track.track);
        Ok(())
    }

    pub fn start(&mut self) {
        self.online.start();
    }

    pub fn closed(&mut self, reason: String) {
        self.online.closed(&reason);
    }

    /// One animation frame: predict, then draw.
    pub fn frame(&mut self, now_ms: f64) -> Result<(), JsError> {
        let dt = self
            .last_ms
            .map_or(0.0, |t| ((now_ms - t) / 1000.0).clamp(0.0, 0.25));
        self.last_ms = Some(now_ms);
        if self.online.step(now_ms, self.input) {
            self.input.shift = 0;
        }
        let poses = self.online.poses(now_ms);
        let grid = self.online.grid();
        let mut draw = Vec::with_capacity(poses.len());
        let you = self.online.you();
        let followed = you.or_else(|| grid.first().map(|(id, _)| *id));
        for (id, pose) in &poses {
            let blueprint = grid
                .iter()
                .find(|(c, _)| c == id)
                .map_or("p917", |(_, b)| b.as_str());
            let paint = if Some(*id) == you {
                [0.8, 0.08, 0.05]
            } else {
                [0.1, 0.25, 0.7]
            };
            let (model, radius) = self.model(blueprint, paint)?;
            let spin = self.spins.entry(*id).or_insert(0.0);
            // Rolling: the wheels turn with the car's speed.
            let speed = self.online.speed(*id).unwrap_or(0.0);
            *spin = (*spin + speed / radius * dt as f32).rem_euclid(std::f32::consts::TAU);
            let mut position = pose.position.to_world();
            if Some(*id) == you {
                position += self.smoothing;
            }
            if Some(*id) == followed {
                self.camera.follow(position, pose.rotation, dt);
            }
            draw.push(CarPose {
                model,
                position,
                rotation: pose.rotation,
                wheels: vec![(0.0, *spin); 4],
            });
        }
        if self.display.has_track() {
            self.display
                .draw(&self.camera, &draw, dt)
                .map_err(|e| JsError::new(&e))?;
        }
        Ok(())
    }

    /// The game as JSON: `{mode: "online", phase, room, track, players, you, host, tick,
    /// predicted_tick, cars: [{id, name, speed_kmh, rpm, gear, lap, position}], message,
    /// corrections, worst_correction_m, results, fps, gpu, gpu_recoveries, camera}`.
    pub fn state(&self, now_ms: f64) -> String {
        let mut v = serde_json::to_value(self.online.state(now_ms)).expect("plain data");
        self.display.describe(&mut v);
        v["camera"] = serde_json::json!(self.camera.mode.name());
        v.to_string()
    }
}

impl OnlineClient {
    fn own_position(&self, now_ms: f64) -> Option<glam::DVec3> {
        let you = self.online.you()?;
        self.online
            .poses(now_ms)
            .into_iter()
            .find(|(id, _)| *id == you)
            .map(|(_, p)| p.position.to_world())
    }

    /// The renderer's model of `blueprint` (made once, from a car spawned in a scratch
    /// vehicle), and its wheel radius.
    fn model(&mut self, blueprint: &str, paint: [f32; 3]) -> Result<(usize, f32), JsError> {
        let key = format!("{blueprint}/{paint:?}");
        if let Some(m) = self.models.get(&key) {
            return Ok(*m);
        }
        let assembly = builtin_car(blueprint).map_err(|e| JsError::new(&e))?;
        let vehicle = Vehicle::of_assembly(&assembly);
        let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
        let model = (self.display.add_car(car_model(&vehicle, paint)), radius);
        self.models.insert(key, model);
        Ok(model)
    }
}
