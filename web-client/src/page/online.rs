//! The online game as the page plays it: sim-core's [`NetClient`], which the page feeds the
//! socket's frames and drains of the frames to send, its cars drawn as it has them: the
//! player's own predicted, the others interpolated.

use super::display::Display;
use super::{Game, Scene};
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::mesh::car_model;
use crate::online::{hud, lights, sample, wheels};
use crate::render::CarPose;
use crate::telemetry::Trace;
use sim_core::blueprint::builtin_car;
use sim_core::client::{NetClient, Want};
use sim_core::input::PedalRamp;
use sim_core::vehicle::Vehicle;
use std::collections::BTreeMap;

/// Players a room hosted from the page takes.
pub const ROOM_PLAYERS: u8 = 16;

pub struct OnlinePlay {
    pub client: NetClient,
    /// Renderer model per blueprint and paint.
    models: BTreeMap<String, usize>,
    /// Each blueprint's vehicle (its wheels' geometry), made once.
    vehicles: BTreeMap<String, Vehicle>,
    spins: BTreeMap<u32, f32>,
    /// The car a spectator follows (None: the first).
    watched: Option<u32>,
    /// The followed car's telemetry.
    pub trace: Trace,
}

impl OnlinePlay {
    /// `kind` is `create` (then `arg` is the track and `laps` its laps), `join` or
    /// `spectate` (then `arg` is the room code); `session` the token of an earlier
    /// connection, 16 hex digits or empty.
    pub fn new(
        name: &str,
        car: &str,
        kind: &str,
        arg: &str,
        laps: u8,
        session: &str,
    ) -> Result<OnlinePlay, String> {
        let session = u64::from_str_radix(session, 16).ok();
        let want = match kind {
            "create" => Want::Create {
                track: arg.to_string(),
                laps,
                max_players: ROOM_PLAYERS,
            },
            "join" => Want::Join(arg.to_uppercase()),
            "spectate" => Want::Spectate(arg.to_uppercase()),
            other => return Err(format!("no such way to play online: {other}")),
        };
        Ok(OnlinePlay {
            client: NetClient::with_session(name, car, want, session),
            models: BTreeMap::new(),
            vehicles: BTreeMap::new(),
            spins: BTreeMap::new(),
            watched: None,
            trace: Trace::default(),
        })
    }

    /// The car followed: the player's own, or the one a spectator chose (the first until
    /// then).
    pub fn followed(&self) -> Option<u32> {
        let grid = self.client.grid();
        self.client.you().or_else(|| {
            self.watched
                .filter(|w| grid.iter().any(|(c, _)| c == w))
                .or_else(|| grid.first().map(|(id, _)| *id))
        })
    }

    /// A spectator follows car `id`; a player follows their own.
    pub fn watch(&mut self, id: u32) {
        if self.client.you().is_none() {
            self.watched = Some(id);
        }
    }

    /// A spectator follows the car `by` places on in grid order (negative: back); a player
    /// follows their own.
    pub fn follow_next(&mut self, by: i64) {
        let grid = self.client.grid();
        if grid.is_empty() || self.client.you().is_some() {
            return;
        }
        let n = grid.len() as i64;
        let here = self
            .followed()
            .and_then(|f| grid.iter().position(|(c, _)| *c == f))
            .unwrap_or(0) as i64;
        self.watched = Some(grid[(here + by).rem_euclid(n) as usize].0);
    }

    /// The lobby's track, from [`crate::loading::load_track`]; one the host changed from
    /// while it loaded is dropped (the page fetches the room's next).
    pub fn set_track(&mut self, display: &mut Display, track: LoadedTrack) -> Result<(), String> {
        if Some(track.name.as_str()) != self.client.track_name() {
            return Ok(());
        }
        display.set_track(track.scenery, track.pictures);
        self.client.set_track(track.track)
    }

    /// The renderer's model of `blueprint` in `paint` (made once, from its vehicle, which
    /// is kept in `vehicles`).
    fn model(
        &mut self,
        display: &mut Display,
        blueprint: &str,
        paint: [f32; 3],
    ) -> Result<usize, String> {
        let key = format!("{blueprint}/{paint:?}");
        if let Some(m) = self.models.get(&key) {
            return Ok(*m);
        }
        if !self.vehicles.contains_key(blueprint) {
            let assembly = builtin_car(blueprint)?;
            self.vehicles
                .insert(blueprint.to_string(), Vehicle::of_assembly(&assembly));
        }
        let model = display.add_car(car_model(&self.vehicles[blueprint], paint));
        self.models.insert(key, model);
        Ok(model)
    }
}

impl Game for OnlinePlay {
    fn advance(&mut self, now_ms: f64, _dt: f64, input: &mut PedalRamp) {
        self.client.step(now_ms, input);
        if self.client.phase().in_race()
            && let Some(id) = self.followed()
        {
            sample(&self.client, now_ms, id, &mut self.trace);
        }
    }

    fn scene(&mut self, display: &mut Display, now_ms: f64, dt: f64) -> Result<Scene, String> {
        let poses = self.client.poses(now_ms);
        let grid = self.client.grid();
        let follow = self.followed();
        let mut cars = Vec::with_capacity(poses.len());
        let mut followed = None;
        let mut slides = Vec::new();
        for (id, pose) in &poses {
            let blueprint = grid
                .iter()
                .find(|(c, _)| c == id)
                .map_or("p917", |(_, b)| b.as_str());
            let paint = crate::mesh::paint(
                self.client
                    .paint_of(*id)
                    .unwrap_or(sim_core::protocol::DEFAULT_PAINTS[*id as usize % 8]),
            );
            let model = self.model(display, blueprint, paint)?;
            let vehicle = &self.vehicles[blueprint];
            let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
            let spin = self.spins.entry(*id).or_insert(0.0);
            // Rolling: the wheels turn with the car's speed.
            let speed = self.client.speed(*id).unwrap_or(0.0);
            *spin = (*spin + speed / radius * dt as f32).rem_euclid(std::f32::consts::TAU);
            let position = pose.position.to_world();
            if Some(*id) == follow {
                followed = Some((position, pose.rotation));
            }
            let wheels = wheels(&self.client, *id, pose, vehicle, *spin);
            // The player's own car slides as predicted; the snapshots say nothing of the
            // others' tyres, so they lay no marks.
            if Some(*id) == self.client.you()
                && let Some(own) = self.client.prediction().and_then(|(w, me)| w.vehicle(me))
            {
                slides = crate::skid::slides(*id, own, &wheels, position, pose.rotation);
            }
            cars.push(CarPose {
                model,
                position,
                rotation: pose.rotation,
                wheels,
                opacity: 1.0,
                lights: lights(&self.client, *id),
            });
        }
        Ok(Scene {
            cars,
            followed,
            slides,
        })
    }

    fn hud(&self, now_ms: f64) -> HudState {
        hud(&self.client, now_ms, self.followed())
    }

    fn trace(&self) -> Option<(&Trace, f64)> {
        Some((&self.trace, 1.0))
    }

    fn drive_line(&self) -> Vec<glam::DVec3> {
        self.client
            .line()
            .map_or_else(Vec::new, |l| l.knots().to_vec())
    }
}
