//! The local race as the page plays it: [`LocalGame`] simulated here at 120 Hz on the
//! page's clock, its cars drawn from the simulation.

use super::display::Display;
use super::{Game, Scene};
use crate::game::LocalGame;
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::mesh::{Lights, car_model, paint, wheel_pose, wheel_poses};
use crate::render::CarPose;
use crate::skid::slides as skid_slides;
use crate::telemetry::Trace;
use glam::{DVec3, Vec3};
use sim_core::blueprint::builtin_car;
use sim_core::input::{PedalRamp, TickInput};
use sim_core::protocol::DEFAULT_PAINTS;
use sim_core::race::Grid;
use sim_core::replay::{Ghost, Replay, Replayer, TrackRef, builtin_cars};
use sim_core::tick::TICK_HZ;
use sim_core::track::Track;
use sim_core::vehicle::Vehicle;
use sim_core::world::{Spawn, World};
use std::sync::Arc;

pub struct LocalPlay {
    game: LocalGame,
    track: String,
    /// Per car: its model index in the renderer.
    models: Vec<usize>,
    /// Simulation time owed, s.
    owed: f64,
    /// The simulation holds still (automation: the same picture frame after frame).
    paused: bool,
    /// The player paused the race (the pause panel).
    player_paused: bool,
    /// The player's body box (centre, half extents) and the ground's height, body frame.
    footprint: (Vec3, Vec3, f32),
    /// Where the player's car's brake lights are, and the top of its tail (its highest
    /// point within 15 cm of its back), body frame (for the picture tests).
    brake_lights: Vec<Vec3>,
    tail_top: Vec3,
    /// The track raced on and its file's digest (a ghost's replay must be of it).
    track_data: Track,
    digest: u64,
    /// The ghost's model and a vehicle of its car (for its wheels' places).
    ghost: Option<(usize, Vehicle)>,
}

impl LocalPlay {
    /// The player (called `player`) in `car` behind `ai` autopilots, `laps` laps of
    /// `track`, shown on `display`; the race is recorded.
    pub fn new(
        display: &mut Display,
        track: LoadedTrack,
        car: &str,
        ai: u32,
        laps: u32,
        player: &str,
    ) -> Result<LocalPlay, String> {
        let LoadedTrack {
            name,
            digest,
            track,
            scenery,
            pictures,
        } = track;
        let mut game = LocalGame::new(&track, car, ai, laps)?;
        let track_data = track.clone();
        let file = TrackRef {
            name: name.clone(),
            digest,
        };
        game.record(file, player, (js_sys::Date::now() / 1000.0) as u64);
        display.set_track(scenery, pictures);
        let models = car_models(display, game.grid(), Some(game.player()));
        let world = game.grid().world();
        let vehicle = world
            .vehicle(game.grid().cars()[game.player()].id)
            .expect("spawned");
        let model = car_model(vehicle, paint(PLAYER_PAINT));
        let (lo, hi) = model.body_bounds();
        let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
        let ground = model.hubs.iter().map(|h| h.z).fold(f32::MAX, f32::min) - radius;
        let centre = (lo + hi) / 2.0;
        let footprint = (centre, (hi - lo) / 2.0, ground);
        let brake_lights = model.light_centres(sim_core::model::Light::Brake);
        let body: Vec<Vec3> = model
            .parts
            .iter()
            .filter(|p| p.place == crate::mesh::Place::Body)
            .flat_map(|p| p.vertices.iter().map(|v| Vec3::from_array(v.position)))
            .collect();
        let back = body.iter().map(|p| p.y).fold(f32::MAX, f32::min);
        let tail_top = body
            .iter()
            .filter(|p| p.y < back + 0.15)
            .copied()
            .max_by(|a, b| a.z.total_cmp(&b.z))
            .unwrap_or(centre);
        Ok(LocalPlay {
            game,
            track: name,
            models,
            owed: 0.0,
            paused: false,
            player_paused: false,
            footprint,
            brake_lights,
            tail_top,
            track_data,
            digest,
            ghost: None,
        })
    }

    /// Races against the best lap in replay file `bytes` (of the car `grid` places on its
    /// grid, 0 the first; None: the quickest lap of any), drawn see-through on `display`.
    /// Returns the ghost's driver and lap time, s.
    pub fn set_ghost(
        &mut self,
        display: &mut Display,
        bytes: &[u8],
        grid: Option<u32>,
    ) -> Result<(String, f64), String> {
        let replay = Replay::decode(bytes).map_err(|e| e.to_string())?;
        if replay.track.name != self.track {
            return Err(format!(
                "the ghost's lap is of {}, this race is on {}",
                replay.track.name, self.track
            ));
        }
        let cars = builtin_cars(&replay).map_err(|e| e.to_string())?;
        let mut player = Replayer::new(Arc::new(replay), &self.track_data, self.digest, &cars)
            .map_err(|e| e.to_string())?;
        player.keep_checkpoints(false);
        let ghost = Ghost::best_lap(&mut player, grid)?;
        let assembly = builtin_car(&ghost.blueprint)?;
        let mut scratch = World::new(glam::IVec3::ZERO);
        let id = scratch.spawn(
            &assembly,
            Spawn::on_slot(&self.track_data.start_slots[0], 0.0),
        );
        let vehicle = scratch.vehicle(id).expect("spawned").clone();
        let model = display.add_car(car_model(&vehicle, [0.75, 0.85, 1.0]));
        let said = (ghost.name.clone(), sim_core::tick::seconds(ghost.ticks));
        self.game.set_ghost(ghost);
        self.ghost = Some((model, vehicle));
        Ok(said)
    }

    pub fn set_autopilot(&mut self, on: bool) {
        self.game.set_autopilot(on);
    }

    /// The player's car in `srgb` from now on.
    pub fn set_paint(&mut self, display: &mut Display, srgb: [u8; 3]) {
        let me = self.game.player();
        let id = self.game.grid().cars()[me].id;
        if let Some(vehicle) = self.game.grid().world().vehicle(id) {
            display.set_car(self.models[me], car_model(vehicle, paint(srgb)));
        }
    }

    pub fn set_aids(&mut self, aids: sim_core::aids::Aids) {
        self.game.set_aids(aids);
    }

    pub fn aids(&self) -> Option<sim_core::aids::Aids> {
        self.game.aids()
    }

    pub fn pause(&mut self, paused: bool) {
        self.paused = paused;
    }

    pub fn player_pause(&mut self, paused: bool) {
        self.player_paused = paused;
    }

    /// The race so far as a replay file's bytes.
    pub fn replay(&self) -> Vec<u8> {
        self.game.replay().map(|r| r.encode()).unwrap_or_default()
    }

    /// Where three points of the player's surroundings are on the canvas, as `screen` puts
    /// a world point (see [`super::Page::probe`]), with the sun towards `sun`.
    pub fn probe(&self, sun: Vec3, screen: impl Fn(DVec3) -> [f64; 2]) -> serde_json::Value {
        let id = self.game.grid().cars()[self.game.player()].id;
        let world = self.game.grid().world();
        let (Some(position), Some(frame)) = (world.world_position(id), world.body_frame(id)) else {
            return serde_json::json!({});
        };
        let (centre, half, ground) = self.footprint;
        let rot = frame.rotation;
        // The ground in the shadow of the top of the car's tail: 60 % of the way from under
        // it to where its shadow ends (a sun behind the car would put that under the car).
        let sun_body = rot.inverse() * sun;
        let top = self.tail_top;
        let reach = (top.z - ground) / sun_body.z.max(0.05);
        let tip = top - sun_body * reach;
        let under = Vec3::new(top.x, top.y, ground);
        let shadow = under + (Vec3::new(tip.x, tip.y, ground) - under) * 0.6;
        let side = if (rot * Vec3::X).dot(sun) > 0.0 {
            1.0
        } else {
            -1.0
        };
        let lit = Vec3::new(centre.x + side * (half.x + 1.5), centre.y, ground);
        let at = |p: Vec3| screen(position + (rot * p).as_dvec3());
        let brake_lights: Vec<[f64; 2]> = self.brake_lights.iter().map(|&p| at(p)).collect();
        serde_json::json!({
            "shadow": at(shadow),
            "lit": at(lit),
            "car": at(centre),
            "brake_lights": brake_lights,
        })
    }
}

/// How solid a ghost looks, 0 to 1.
const GHOST_OPACITY: f32 = 0.4;

/// The paint of the player's car until the menu's is set: the first of the rooms'.
const PLAYER_PAINT: [u8; 3] = DEFAULT_PAINTS[0];

/// A model on `display` for every car of `grid`, in grid order: the `player`th in the
/// first of the rooms' paints, the others in the rest in turn.
pub(super) fn car_models(display: &mut Display, grid: &Grid, player: Option<usize>) -> Vec<usize> {
    let world = grid.world();
    grid.cars()
        .iter()
        .enumerate()
        .map(|(k, car)| {
            let vehicle = world.vehicle(car.id).expect("spawned");
            let srgb = if Some(k) == player {
                PLAYER_PAINT
            } else {
                DEFAULT_PAINTS[1 + k % (DEFAULT_PAINTS.len() - 1)]
            };
            display.add_car(car_model(vehicle, paint(srgb)))
        })
        .collect()
}

/// Every car of `grid` still racing as drawn (`models` by grid entrant, as
/// [`car_models`] made them), the camera on the `followed`th.
pub(super) fn grid_scene(grid: &Grid, models: &[usize], followed: usize) -> Scene {
    let world = grid.world();
    let model_of = |id| {
        grid.entrants()
            .iter()
            .position(|e| e.id == id)
            .and_then(|k| models.get(k).copied())
    };
    // Each car's wheels once: for its picture, and for the marks its sliding tyres lay.
    let mut slides = Vec::new();
    let cars = grid
        .cars()
        .iter()
        .filter_map(|car| {
            let id = car.id;
            let vehicle = world.vehicle(id)?;
            let (position, rotation) = (world.world_position(id)?, world.body_frame(id)?.rotation);
            let wheels = wheel_poses(vehicle);
            slides.extend(skid_slides(id.0, vehicle, &wheels, position, rotation));
            Some(CarPose {
                model: model_of(id)?,
                position,
                rotation,
                wheels,
                opacity: 1.0,
                lights: Lights::of(vehicle),
            })
        })
        .collect();
    let followed = grid.cars().get(followed).and_then(|c| {
        world
            .world_position(c.id)
            .zip(world.body_frame(c.id).map(|f| f.rotation))
    });
    Scene {
        cars,
        followed,
        slides,
    }
}

impl Game for LocalPlay {
    fn advance(&mut self, _now_ms: f64, dt: f64, input: &mut PedalRamp) {
        let tick = 1.0 / f64::from(TICK_HZ);
        self.owed = if self.paused || self.player_paused {
            0.0
        } else {
            self.owed + dt
        };
        while self.owed >= tick {
            self.game.step(input.take_tick());
            self.owed -= tick;
        }
    }

    fn scene(&mut self, _display: &mut Display, _now_ms: f64, _dt: f64) -> Result<Scene, String> {
        let mut scene = grid_scene(self.game.grid(), &self.models, self.game.player());
        if let (Some((model, vehicle)), Some((_, frame))) = (&self.ghost, self.game.ghost()) {
            scene.cars.push(CarPose {
                model: *model,
                position: frame.position,
                rotation: frame.rotation,
                wheels: frame
                    .wheels
                    .iter()
                    .enumerate()
                    .map(|(k, &[length, steer, spin])| wheel_pose(vehicle, k, length, steer, spin))
                    .collect(),
                opacity: GHOST_OPACITY,
                lights: Lights::default(),
            });
        }
        Ok(scene)
    }

    fn hud(&self, _now_ms: f64) -> HudState {
        HudState {
            track: Some(self.track.clone()),
            paused: self.player_paused,
            ..self.game.state()
        }
    }

    fn trace(&self) -> Option<(&Trace, f64)> {
        Some((self.game.trace(), 1.0))
    }

    fn drive_line(&self) -> Vec<DVec3> {
        self.track_data.drive_line.clone()
    }
}
