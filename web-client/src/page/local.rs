//! The local race as the page plays it: [`LocalGame`] simulated here at 120 Hz on the
//! page's clock, its cars drawn from the simulation.

use super::display::Display;
use super::{Game, Scene};
use crate::game::LocalGame;
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::mesh::{car_model, wheel_poses};
use crate::render::CarPose;
use glam::{DVec3, Vec3};
use sim_core::input::DriverInput;
use sim_core::tick::TICK_HZ;

pub struct LocalPlay {
    game: LocalGame,
    track: String,
    /// Per car: its model index in the renderer.
    models: Vec<usize>,
    /// Simulation time owed, s.
    owed: f64,
    /// The simulation holds still (automation: the same picture frame after frame).
    paused: bool,
    /// The player's body box (centre, half extents) and the ground's height, body frame.
    footprint: (Vec3, Vec3, f32),
}

impl LocalPlay {
    /// The player in `car` behind `ai` autopilots, `laps` laps of `track`, shown on
    /// `display`.
    pub fn new(
        display: &mut Display,
        track: LoadedTrack,
        car: &str,
        ai: u32,
        laps: u32,
    ) -> Result<LocalPlay, String> {
        let LoadedTrack {
            name,
            track,
            scenery,
            pictures,
            ..
        } = track;
        let game = LocalGame::new(&track, car, ai, laps)?;
        display.set_track(scenery, pictures);
        let world = game.grid().world();
        let mut models = Vec::new();
        let mut footprint = (Vec3::ZERO, Vec3::ONE, 0.0);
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
                let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
                for v in &model.body {
                    lo = lo.min(Vec3::from_array(v.position));
                    hi = hi.max(Vec3::from_array(v.position));
                }
                let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
                let ground = model.hubs.iter().map(|h| h.z).fold(f32::MAX, f32::min) - radius;
                footprint = ((lo + hi) / 2.0, (hi - lo) / 2.0, ground);
            }
            models.push(display.add_car(model));
        }
        Ok(LocalPlay {
            game,
            track: name,
            models,
            owed: 0.0,
            paused: false,
            footprint,
        })
    }

    pub fn set_autopilot(&mut self, on: bool) {
        self.game.set_autopilot(on);
    }

    pub fn pause(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Where three points of the player's surroundings are on the canvas, as `screen` puts
    /// a world point (see [`super::Page::probe`]), with the sun towards `sun`. JSON.
    pub fn probe(&self, sun: Vec3, screen: impl Fn(DVec3) -> [f64; 2]) -> String {
        let id = self.game.grid().cars()[self.game.player()].id;
        let world = self.game.grid().world();
        let (Some(position), Some(frame)) = (world.world_position(id), world.body_frame(id)) else {
            return "{}".into();
        };
        let (centre, half, ground) = self.footprint;
        let rot = frame.rotation;
        let away = (-Vec3::new(sun.x, sun.y, 0.0)).normalize_or(Vec3::X);
        let d = rot.inverse() * away;
        let extent = d.x.abs() * half.x + d.y.abs() * half.y;
        let shadow = Vec3::new(
            centre.x + d.x * (extent + 0.3),
            centre.y + d.y * (extent + 0.3),
            ground,
        );
        let side = if (rot * Vec3::X).dot(sun) > 0.0 {
            1.0
        } else {
            -1.0
        };
        let lit = Vec3::new(centre.x + side * (half.x + 1.5), centre.y, ground);
        let at = |p: Vec3| screen(position + (rot * p).as_dvec3());
        serde_json::json!({
            "shadow": at(shadow),
            "lit": at(lit),
            "car": at(centre),
        })
        .to_string()
    }
}

impl Game for LocalPlay {
    fn advance(&mut self, _now_ms: f64, dt: f64, input: &mut DriverInput) {
        let tick = 1.0 / f64::from(TICK_HZ);
        self.owed = if self.paused { 0.0 } else { self.owed + dt };
        while self.owed >= tick {
            self.game.step(input.take_tick());
            self.owed -= tick;
        }
    }

    fn scene(&mut self, _display: &mut Display, _now_ms: f64, _dt: f64) -> Result<Scene, String> {
        let world = self.game.grid().world();
        let cars = self
            .game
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
            .collect();
        let me = self.game.grid().cars()[self.game.player()].id;
        let followed = world
            .world_position(me)
            .zip(world.body_frame(me).map(|f| f.rotation));
        Ok(Scene { cars, followed })
    }

    fn hud(&self, _now_ms: f64) -> HudState {
        HudState {
            track: Some(self.track.clone()),
            ..self.game.state()
        }
    }
}
