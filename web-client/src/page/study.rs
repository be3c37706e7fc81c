//! A run of an experiment as the page plays it: [`StudyGame`] simulated here at 120 Hz on
//! the page's clock once the participant has read the instructions, its cars drawn from the
//! simulation and the condition's visual impairment drawn over them.

use super::display::Display;
use super::local::{car_models, grid_scene};
use super::{Game, Scene};
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::mesh::speed_sign;
use crate::render::CarPose;
use crate::study::{ParticipantView, StudyGame};
use crate::telemetry::Trace;
use glam::DVec3;
use sim_core::input::{PedalRamp, TickInput};
use sim_core::replay::TrackRef;
use sim_core::tick::TICK_HZ;

pub struct StudyPlay {
    pub game: StudyGame,
    track: String,
    drive_line: Vec<DVec3>,
    models: Vec<usize>,
    /// The road's speed signs as drawn: model, place and rotation.
    signs: Vec<(usize, DVec3, glam::Quat)>,
    /// Simulation time owed, s.
    owed: f64,
}

impl StudyPlay {
    /// Experiment `name` (its file's text `source`) under `condition`, driven by
    /// `participant`, on `track` (the experiment's), shown on `display`.
    pub fn new(
        display: &mut Display,
        track: LoadedTrack,
        name: &str,
        source: &str,
        condition: &str,
        participant: &str,
    ) -> Result<StudyPlay, String> {
        let LoadedTrack {
            name: track_name,
            digest,
            track,
            scenery,
            pictures,
        } = track;
        let file = TrackRef {
            name: track_name.clone(),
            digest,
        };
        let now = (js_sys::Date::now() / 1000.0) as u64;
        let game = StudyGame::new(name, source, condition, participant, &track, file, now)?;
        display.set_track(scenery, pictures);
        let me = game.run().participant();
        let player = game.run().grid().cars().iter().position(|c| c.id == me);
        let models = car_models(display, game.run().grid(), player);
        let signs = game
            .run()
            .signs()
            .iter()
            .map(|s| {
                let model = display.add_car(speed_sign(s.kmh));
                (model, s.position, glam::Quat::from_rotation_z(s.heading))
            })
            .collect();
        Ok(StudyPlay {
            game,
            track: track_name,
            drive_line: track.drive_line.clone(),
            models,
            signs,
            owed: 0.0,
        })
    }
}

impl Game for StudyPlay {
    fn advance(&mut self, _now_ms: f64, dt: f64, input: &mut PedalRamp) {
        // A participant's pedals reach the car as pressed: the measures time them.
        input.ease = false;
        let tick = 1.0 / f64::from(TICK_HZ);
        self.owed = if self.game.started() {
            self.owed + dt
        } else {
            0.0
        };
        while self.owed >= tick {
            self.game.step(input.take_tick());
            self.owed -= tick;
        }
    }

    fn scene(&mut self, _display: &mut Display, _now_ms: f64, _dt: f64) -> Result<Scene, String> {
        let grid = self.game.run().grid();
        let me = self.game.run().participant();
        let followed = grid.cars().iter().position(|c| c.id == me).unwrap_or(0);
        let mut scene = grid_scene(grid, &self.models, followed);
        scene.cars.extend(
            self.signs
                .iter()
                .map(|&(model, position, rotation)| CarPose {
                    model,
                    position,
                    rotation,
                    wheels: Vec::new(),
                    opacity: 1.0,
                    lights: crate::mesh::Lights::default(),
                }),
        );
        Ok(scene)
    }

    fn hud(&self, _now_ms: f64) -> HudState {
        HudState {
            track: Some(self.track.clone()),
            ..self.game.state()
        }
    }

    fn trace(&self) -> Option<(&Trace, f64)> {
        Some((self.game.trace(), 1.0))
    }

    fn drive_line(&self) -> Vec<DVec3> {
        self.drive_line.clone()
    }

    fn view(&self) -> Option<ParticipantView> {
        Some(self.game.view())
    }
}
