//! The page's handle on an online game (`OnlineClient` in `app.js`): sim-core's
//! [`NetClient`], which the page feeds the socket's frames and drains of the frames to send, and
//! the [`Display`] drawing its cars: the player's own predicted, the others interpolated.

use crate::camera::Camera;
use crate::display::Display;
use crate::loading::LoadedTrack;
use crate::mesh::car_model;
use crate::online::{OnlineState, wheels};
use crate::render::CarPose;
use sim_core::blueprint::builtin_car;
use sim_core::client::{NetClient, Want};
use sim_core::input::DriverInput;
use sim_core::vehicle::Vehicle;
use std::collections::BTreeMap;
use wasm_bindgen::prelude::*;

#[wasm_bindgen]
pub struct OnlineClient {
    online: NetClient,
    display: Display,
    camera: Camera,
    input: DriverInput,
    /// Renderer model per blueprint and paint.
    models: BTreeMap<String, usize>,
    /// Each blueprint's vehicle (its wheels' geometry), made once.
    vehicles: BTreeMap<String, Vehicle>,
    spins: BTreeMap<u32, f32>,
    last_ms: Option<f64>,
}

crate::display::page_controls!(OnlineClient);

#[wasm_bindgen]
impl OnlineClient {
    /// `kind` is `create` (then `arg` is the track and `laps` its laps), `join` or
    /// `spectate` (then `arg` is the room code). It draws on `canvas` through `gpu`
    /// (`auto`, `webgpu` or `webgl2`). `session` is the token of this tab's earlier
    /// connection (as 16 hex digits, or empty), to take its car back after a reload.
    #[allow(clippy::too_many_arguments)]
    pub async fn connect(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        name: String,
        car: String,
        kind: String,
        arg: String,
        laps: u8,
        session: String,
    ) -> Result<OnlineClient, JsError> {
        let session = u64::from_str_radix(&session, 16).ok();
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
            online: NetClient::with_session(&name, &car, want, session),
            display,
            camera: Camera::new(),
            input: DriverInput::default(),
            models: BTreeMap::new(),
            vehicles: BTreeMap::new(),
            spins: BTreeMap::new(),
            last_ms: None,
        })
    }

    /// A frame from the server.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) -> Result<(), JsError> {
        self.online
            .receive(bytes, now_ms)
            .map_err(|e| JsError::new(&e))
    }

    /// The session token (16 hex digits; empty before the welcome), for the page to keep
    /// for this tab.
    pub fn session(&self) -> String {
        self.online
            .session()
            .map_or_else(String::new, |t| format!("{t:016x}"))
    }

    /// The room code (empty before a room), for the page's address.
    pub fn room(&self) -> String {
        self.online.room().unwrap_or_default().to_string()
    }

    /// The socket dropped; the page is opening another.
    pub fn disconnected(&mut self) {
        self.online.disconnected();
    }

    /// The new socket is open: hello again and back into the room.
    pub fn reconnected(&mut self) {
        self.online.reconnected();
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
        self.online
            .set_track(track.track)
            .map_err(|e| JsError::new(&e))?;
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
            let model = self.model(blueprint, paint)?;
            let vehicle = &self.vehicles[blueprint];
            let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
            let spin = self.spins.entry(*id).or_insert(0.0);
            // Rolling: the wheels turn with the car's speed.
            let speed = self.online.speed(*id).unwrap_or(0.0);
            *spin = (*spin + speed / radius * dt as f32).rem_euclid(std::f32::consts::TAU);
            let position = pose.position.to_world();
            if Some(*id) == followed {
                self.camera.follow(position, pose.rotation, dt);
            }
            draw.push(CarPose {
                model,
                position,
                rotation: pose.rotation,
                wheels: wheels(&self.online, *id, pose, vehicle, *spin),
            });
        }
        if self.display.has_track() {
            // Never an error: without a picture (a lost GPU) the game goes on.
            self.display.draw(&self.camera, &draw, dt);
        }
        Ok(())
    }

    /// The game as JSON: `{mode: "online", phase, room, track, players, you, host, tick,
    /// predicted_tick, cars: [{id, name, speed_kmh, rpm, gear, lap, position}], message,
    /// corrections, worst_correction_m, results, fps, gpu, gpu_recoveries, gpu_status,
    /// gpu_message, camera}` (the picture's fields: [`Display::describe`]).
    pub fn state(&self, now_ms: f64) -> String {
        let mut v =
            serde_json::to_value(OnlineState::of(&self.online, now_ms)).expect("plain data");
        self.display.describe(&mut v);
        v["camera"] = serde_json::json!(self.camera.mode.name());
        v.to_string()
    }
}

impl OnlineClient {
    /// The renderer's model of `blueprint` in `paint` (made once, from its vehicle, which
    /// is kept in `vehicles`).
    fn model(&mut self, blueprint: &str, paint: [f32; 3]) -> Result<usize, JsError> {
        let key = format!("{blueprint}/{paint:?}");
        if let Some(m) = self.models.get(&key) {
            return Ok(*m);
        }
        if !self.vehicles.contains_key(blueprint) {
            let assembly = builtin_car(blueprint).map_err(|e| JsError::new(&e))?;
            self.vehicles
                .insert(blueprint.to_string(), Vehicle::of_assembly(&assembly));
        }
        let model = self
            .display
            .add_car(car_model(&self.vehicles[blueprint], paint));
        self.models.insert(key, model);
        Ok(model)
    }
}
