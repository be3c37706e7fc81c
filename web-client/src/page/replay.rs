//! A replay as the page plays it: [`ReplayGame`] raced again here on the page's clock at
//! the timeline's speed, every car drawn, the camera on the followed one.

use super::display::Display;
use super::local::{car_models, grid_scene};
use super::{Game, Scene};
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::replay::ReplayGame;
use crate::telemetry::Trace;
use sim_core::input::PedalRamp;

/// Page time the survey of the followed car's race takes a frame at most, ms.
const SURVEY_MS: f64 = 8.0;

pub struct ReplayPlay {
    pub game: ReplayGame,
    track: String,
    /// Per grid entrant: its model index in the renderer.
    models: Vec<usize>,
    /// How many ticks of the survey a millisecond races, as last measured.
    survey_rate: f64,
}

impl ReplayPlay {
    /// The replay file `bytes` on `track`, shown on `display`.
    pub fn new(display: &mut Display, track: LoadedTrack, bytes: &[u8]) -> Result<Self, String> {
        let LoadedTrack {
            name,
            digest,
            track,
            scenery,
            pictures,
        } = track;
        let game = ReplayGame::new(bytes, &track, digest)?;
        display.set_track(scenery, pictures);
        let models = car_models(display, game.replayer().grid(), None);
        Ok(ReplayPlay {
            game,
            track: name,
            models,
            survey_rate: 10.0,
        })
    }
}

impl Game for ReplayPlay {
    fn advance(&mut self, _now_ms: f64, dt: f64, _input: &mut PedalRamp) {
        self.game.advance(dt);
        // The survey for the plots, within its share of the frame.
        let ticks = (self.survey_rate * SURVEY_MS).clamp(10.0, 12_000.0) as u32;
        let began = js_sys::Date::now();
        let raced = self.game.survey(ticks);
        let took = js_sys::Date::now() - began;
        if raced > 0 && took >= 2.0 {
            self.survey_rate = 0.5 * self.survey_rate + 0.5 * f64::from(raced) / took;
        } else if raced == ticks {
            self.survey_rate *= 1.5;
        }
    }

    fn scene(&mut self, _display: &mut Display, _now_ms: f64, _dt: f64) -> Result<Scene, String> {
        Ok(grid_scene(
            self.game.replayer().grid(),
            &self.models,
            self.game.followed(),
        ))
    }

    fn hud(&self, _now_ms: f64) -> HudState {
        HudState {
            track: Some(self.track.clone()),
            ..self.game.state()
        }
    }

    fn trace(&self) -> Option<(&Trace, f64)> {
        self.game.trace()
    }

    fn drive_line(&self) -> Vec<glam::DVec3> {
        self.game.drive_line()
    }
}
