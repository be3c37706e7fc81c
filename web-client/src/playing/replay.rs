//! A replay played back (the `?replay=ID` mode, or a file opened from the menu): the
//! recorded race raced again here from its inputs, on a timeline that plays, pauses, runs
//! from a quarter to four times real time and jumps anywhere (exactly: from the nearest
//! checkpoint, raced on), with the camera and the HUD on whichever car is followed.
//!
//! The followed car's telemetry over the whole race comes from a second copy of it raced
//! from the start a stretch at a time beside the playback ([`ReplayGame::survey`]), so the
//! plots cover the race before the playback gets there.
//!
//! Racing again in the browser is itself the cross-platform check: every keyframe recorded
//! natively (or in another browser) is checked here, and a difference stops the playback
//! and says where.

use super::game::{Watch, grid_state};
use crate::hud::{HudState, MarkerRow, Timeline};
use crate::telemetry::Trace;
use sim_core::blueprint::Assembly;
use sim_core::ids::EntityId;
use sim_core::replay::{Replay, Replayer, builtin_cars};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use std::sync::Arc;

/// Slowest and fastest playback, times real time.
pub const SPEEDS: (f64, f64) = (0.25, 4.0);

pub struct ReplayGame {
    player: Replayer,
    names: Vec<String>,
    watch: Watch,
    /// The followed car's place among the cars still racing.
    followed: usize,
    speed: f64,
    paused: bool,
    /// Simulation time owed, ticks (counted in ticks, whole seconds of play come out as
    /// whole ticks).
    owed: f64,
    /// Why playback stopped: the race went otherwise than recorded.
    failure: Option<String>,
    /// What a second copy of the race is made from.
    track: Track,
    digest: u64,
    cars: Vec<Assembly>,
    survey: Option<Survey>,
}

/// The followed car's whole race, raced again apart from the playback.
struct Survey {
    player: Replayer,
    trace: Trace,
    done: bool,
}

impl ReplayGame {
    /// `bytes` (a replay file) on `track`, whose file's digest is `digest`; the built-in
    /// cars. Refused with the reason when the file is damaged or not of this track.
    pub fn new(bytes: &[u8], track: &Track, digest: u64) -> Result<ReplayGame, String> {
        let replay = Replay::decode(bytes).map_err(|e| e.to_string())?;
        let cars = builtin_cars(&replay).map_err(|e| e.to_string())?;
        let names = replay.cars.iter().map(|c| c.name.clone()).collect();
        let player =
            Replayer::new(Arc::new(replay), track, digest, &cars).map_err(|e| e.to_string())?;
        Ok(ReplayGame {
            track: track.clone(),
            digest,
            cars,
            survey: None,
            player,
            names,
            watch: Watch::default(),
            followed: 0,
            speed: 1.0,
            paused: false,
            owed: 0.0,
            failure: None,
        })
    }

    pub fn replayer(&self) -> &Replayer {
        &self.player
    }

    /// Plays on by `dt` s of page time at the playback speed (nothing while paused, at the
    /// end, or after a difference).
    pub fn advance(&mut self, dt: f64) {
        if self.paused || self.failure.is_some() {
            self.owed = 0.0;
            return;
        }
        self.owed += dt * self.speed * f64::from(TICK_HZ);
        while self.owed >= 1.0 && !self.player.is_over() {
            self.owed -= 1.0;
            if !self.step() {
                break;
            }
        }
        if self.player.is_over() {
            self.owed = 0.0;
        }
    }

    fn step(&mut self) -> bool {
        match self.player.step() {
            Ok(()) => {
                self.watch.stepped(self.player.grid());
                true
            }
            Err(e) => {
                self.failure = Some(e.to_string());
                false
            }
        }
    }

    /// Jumps to `tick` (within the recording), exactly as playing to it would.
    pub fn seek(&mut self, tick: Tick) {
        self.failure = None;
        if let Err(e) = self.player.seek(tick) {
            self.failure = Some(e.to_string());
        }
        self.watch = Watch::default();
        self.owed = 0.0;
    }

    /// Playback speed, times real time, kept within [`SPEEDS`].
    pub fn set_speed(&mut self, speed: f64) {
        self.speed = if speed.is_finite() {
            speed.clamp(SPEEDS.0, SPEEDS.1)
        } else {
            1.0
        };
    }

    pub fn pause(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Follows the `k`th car still racing (grid order; wraps round).
    pub fn follow(&mut self, k: i64) {
        let n = self.player.grid().cars().len().max(1) as i64;
        self.followed = k.rem_euclid(n) as usize;
    }

    /// Follows the car `by` places on in grid order (negative: back).
    pub fn follow_next(&mut self, by: i64) {
        self.follow(self.followed as i64 + by);
    }

    /// Races the survey of the followed car on by up to `ticks` ticks (from the start again
    /// when another car is followed); returns the ticks raced.
    pub fn survey(&mut self, ticks: u32) -> u32 {
        let car = self.followed_id();
        if self.survey.as_ref().is_none_or(|s| s.trace.car() != car) {
            let replay = Arc::new(self.player.replay().clone());
            let Ok(mut player) = Replayer::new(replay, &self.track, self.digest, &self.cars) else {
                return 0;
            };
            player.keep_checkpoints(false);
            let mut trace = Trace::default();
            trace.follow(car, player.grid().race().go());
            self.survey = Some(Survey {
                player,
                trace,
                done: false,
            });
        }
        let s = self.survey.as_mut().expect("just made");
        let mut raced = 0;
        while raced < ticks && !s.done {
            if s.player.is_over() || s.player.step().is_err() {
                s.done = true;
                break;
            }
            s.trace.sample(s.player.grid());
            raced += 1;
        }
        raced
    }

    /// The followed car's telemetry so far, and how far through the race it has got, 0 to 1.
    pub fn trace(&self) -> Option<(&Trace, f64)> {
        let s = self.survey.as_ref()?;
        let replay = self.player.replay();
        let span = (replay.end() - replay.start).max(1) as f64;
        let progress = if s.done {
            1.0
        } else {
            (s.player.tick() - replay.start) as f64 / span
        };
        Some((&s.trace, progress))
    }

    /// The track's drive line, world m.
    pub fn drive_line(&self) -> Vec<glam::DVec3> {
        self.track.drive_line.clone()
    }

    fn followed_id(&self) -> Option<EntityId> {
        self.player.grid().cars().get(self.followed()).map(|c| c.id)
    }

    /// The followed car's place among the cars still racing.
    pub fn followed(&self) -> usize {
        self.followed
            .min(self.player.grid().cars().len().saturating_sub(1))
    }

    pub fn state(&self) -> HudState {
        let replay = self.player.replay();
        let markers = replay
            .markers
            .iter()
            .map(|m| MarkerRow {
                tick: m.tick,
                car: replay.cars.get(m.car as usize).map_or(0, |c| c.id),
                name: self.names.get(m.car as usize).cloned().unwrap_or_default(),
                author: m.author.clone(),
                note: m.note.clone(),
            })
            .collect();
        HudState {
            message: self.failure.clone(),
            markers,
            timeline: Some(Timeline {
                start: replay.start,
                end: replay.end(),
                speed: self.speed,
                paused: self.paused,
                over: self.player.is_over(),
                recorded_at: replay.recorded_at,
            }),
            ..grid_state(
                self.player.grid(),
                &self.names,
                &self.watch,
                self.followed(),
                "replay",
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::LocalGame;
    use sim_core::input::DriverInput;
    use sim_core::replay::TrackRef;

    fn pad() -> (Track, u64) {
        let (_, bytes) = sim_core::track::BUILTIN_TRACKS
            .iter()
            .find(|(n, _)| *n == "proving_ground")
            .unwrap();
        let (track, _) = sim_core::track::glb::read("proving_ground", bytes).unwrap();
        (track, sim_core::track::file_digest(bytes))
    }

    /// A local race of the player and two autopilots, 20 s of it, as a file.
    fn recorded() -> (Vec<u8>, u64) {
        let (track, digest) = pad();
        let mut game = LocalGame::new(&track, "p917", 2, 1).unwrap();
        let file = TrackRef {
            name: "proving_ground".into(),
            digest,
        };
        game.record(file, "Ada", 0);
        for t in 0..20 * TICK_HZ {
            game.step(DriverInput {
                throttle: 0.8,
                steering: if t % 600 < 300 { 0.1 } else { -0.1 },
                ..Default::default()
            });
        }
        let digest = game.grid().world().state_digest();
        (game.replay().unwrap().encode(), digest)
    }

    #[test]
    fn a_replay_plays_at_its_speed_and_jumps_anywhere_exactly() {
        let (bytes, end_digest) = recorded();
        let (track, digest) = pad();
        let mut game = ReplayGame::new(&bytes, &track, digest).unwrap();
        // Two seconds of page time at 4x (9x asked): 8 s of race.
        game.set_speed(9.0);
        for _ in 0..8 {
            game.advance(0.25);
        }
        assert_eq!(game.state().tick, 8 * u64::from(TICK_HZ));
        assert_eq!(game.state().timeline.unwrap().speed, 4.0);
        // Paused, it holds; played on, it reaches the end with the recorded digest.
        game.pause(true);
        game.advance(1.0);
        assert_eq!(game.state().tick, 8 * u64::from(TICK_HZ));
        game.pause(false);
        game.set_speed(4.0);
        while !game.state().timeline.unwrap().over {
            game.advance(0.25);
        }
        assert_eq!(game.replayer().grid().world().state_digest(), end_digest);
        // Back to 5 s and forward to the end again: the same state.
        game.seek(5 * u64::from(TICK_HZ));
        assert_eq!(game.state().tick, 5 * u64::from(TICK_HZ));
        game.seek(u64::MAX);
        assert_eq!(game.replayer().grid().world().state_digest(), end_digest);
        assert_eq!(game.state().message, None);
    }

    #[test]
    fn the_hud_follows_the_car_chosen() {
        let (bytes, _) = recorded();
        let (track, digest) = pad();
        let mut game = ReplayGame::new(&bytes, &track, digest).unwrap();
        game.seek(10 * u64::from(TICK_HZ));
        let s = game.state();
        assert_eq!(s.mode, "replay");
        assert_eq!(s.player, Some(0));
        assert_eq!(s.cars[2].name, "Ada");
        game.follow_next(-1);
        let s = game.state();
        assert_eq!(s.player, Some(2));
        assert_eq!(s.you, Some(s.cars[2].id));
        game.follow_next(1);
        assert_eq!(game.state().player, Some(0));
    }

    #[test]
    fn the_survey_covers_the_followed_cars_whole_race_and_starts_again_for_another() {
        let (bytes, _) = recorded();
        let (track, digest) = pad();
        let mut game = ReplayGame::new(&bytes, &track, digest).unwrap();
        let ticks = 20 * TICK_HZ;
        assert_eq!(game.survey(1000), 1000);
        assert!((game.trace().unwrap().1 - 1000.0 / f64::from(ticks)).abs() < 1e-9);
        while game.survey(1000) > 0 {}
        let (trace, progress) = game.trace().unwrap();
        assert_eq!((trace.span(), progress), ((0, u64::from(ticks)), 1.0));
        let (id, last) = (trace.car().unwrap(), trace.latest().unwrap().position);
        // The playback's car at 20 s is the survey's last sample, to the bit.
        game.seek(u64::from(ticks));
        let at_end = sim_core::telemetry::Telemetry::capture(game.replayer().grid().world(), id);
        assert_eq!(last, at_end.position);
        // Another car followed: its own survey, from the start.
        game.follow_next(1);
        game.survey(10);
        let (trace, _) = game.trace().unwrap();
        assert_ne!(trace.car(), Some(id));
        assert_eq!(trace.span(), (0, 10));
    }

    #[test]
    fn a_damaged_replay_or_another_track_is_refused_with_the_reason() {
        let (bytes, _) = recorded();
        let (track, digest) = pad();
        let err = ReplayGame::new(&bytes[..bytes.len() - 9], &track, digest)
            .err()
            .unwrap();
        assert!(err.contains("cut short"), "{err}");
        let err = ReplayGame::new(&bytes, &track, digest ^ 1).err().unwrap();
        assert!(err.contains("the replay's track"), "{err}");
    }
}
