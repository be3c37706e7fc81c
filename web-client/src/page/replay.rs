//! A replay as the page plays it: [`ReplayGame`] raced again here on the page's clock at
//! the timeline's speed, every car drawn, the camera on the followed one.

use super::display::Display;
use super::local::{car_models, grid_scene};
use super::{Game, Scene};
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::replay::ReplayGame;
use sim_core::input::DriverInput;

pub struct ReplayPlay {
    pub game: ReplayGame,
    track: String,
    /// Per grid entrant: its model index in the renderer.
    models: Vec<usize>,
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
        })
    }
}

impl Game for ReplayPlay {
    fn advance(&mut self, _now_ms: f64, dt: f64, _input: &mut DriverInput) {
        self.game.advance(dt);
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
}
