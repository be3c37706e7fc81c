//! The page: one [`Page`] (`Page` in `app.js`) over whatever [`Game`] it plays (a local race,
//! an online room, a replay, a run of an experiment). The page owns what every game has: the [`Display`]
//! (the renderer, remade after a lost device), the camera, the player's controls (a gear
//! request held until a tick takes it) and the frame clock; a game says how it runs on,
//! what to draw and what the HUD shows ([`HudState`]).
//!
//! - [`display`]: the canvas and the renderer behind it.
//! - [`loading`]: a track's `.glb` read into the simulation's track and the scenery.
//! - [`local`], [`online`], [`replay`], [`study`]: the four games.

pub mod display;
pub mod loading;
pub mod local;
pub mod online;
pub mod replay;
pub mod study;

use crate::camera::{Camera, CameraMode};
use crate::hud::HudState;
use crate::loading::LoadedTrack;
use crate::render::CarPose;
use crate::skid::SkidMarks;
use crate::telemetry::{CHANNELS, Trace};
use crate::tv::TvPosts;
use display::Display;
use glam::{DVec3, Quat};
use local::LocalPlay;
use online::OnlinePlay;
use replay::ReplayPlay;
use sim_core::input::{DriverInput, PedalRamp};
use study::StudyPlay;
use wasm_bindgen::prelude::*;

/// Longest stretch of time one frame may catch up, s: a tab in the background does not
/// come back to a minute of ticks at once.
pub const MAX_FRAME: f64 = 0.25;

/// What a frame draws: the cars, and where the car the camera follows is.
pub struct Scene {
    pub cars: Vec<CarPose>,
    pub followed: Option<(DVec3, Quat)>,
    /// The wheels sliding now, for the skid marks.
    pub slides: Vec<crate::skid::Slide>,
}

/// What the page plays.
pub trait Game {
    /// Runs on to page time `now_ms`, `dt` s after the last frame, the player driving with
    /// `input`, tick by tick ([`sim_core::input::TickInput`]); the first tick run takes
    /// its gear request.
    fn advance(&mut self, now_ms: f64, dt: f64, input: &mut PedalRamp);
    /// The cars to draw at `now_ms` (models made in `display` as they are first needed),
    /// their wheels turned on by `dt` s.
    fn scene(&mut self, display: &mut Display, now_ms: f64, dt: f64) -> Result<Scene, String>;
    /// What the HUD shows at `now_ms`.
    fn hud(&self, now_ms: f64) -> HudState;
    /// The followed car's telemetry, and how much of the race it covers yet, 0 to 1 (a live
    /// race's is all there is: 1).
    fn trace(&self) -> Option<(&Trace, f64)>;
    /// The track's drive line, world m (the telemetry's map); empty before there is a track.
    fn drive_line(&self) -> Vec<DVec3>;
    /// What the participant of an experiment sees over the picture (None: the picture).
    fn view(&self) -> Option<crate::study::ParticipantView> {
        None
    }
}

// Boxed: each holds a whole simulation world.
enum Playing {
    Local(Box<LocalPlay>),
    Online(Box<OnlinePlay>),
    Replay(Box<ReplayPlay>),
    Study(Box<StudyPlay>),
}

#[wasm_bindgen]
pub struct Page {
    playing: Playing,
    display: Display,
    camera: Camera,
    /// The TV camera's posts along the track's drive line (made when it first looks).
    tv: TvPosts,
    /// The marks the tyres have laid.
    skids: SkidMarks,
    smoke: crate::smoke::Smoke,
    /// Where the followed car was drawn the last frame.
    followed_at: Option<DVec3>,
    /// The controls, a keyboard's pedals eased in tick by tick.
    input: PedalRamp,
    /// Page time of the last frame, ms.
    last_ms: Option<f64>,
}

#[wasm_bindgen]
impl Page {
    /// A local race on `track` (from [`crate::loading::load_track`]): the player (`name`)
    /// in `car` behind `ai` autopilots, `laps` laps, drawn on `canvas` through `gpu`
    /// (`auto`, `webgpu` or `webgl2`). It is recorded ([`Page::replay`]).
    #[allow(clippy::too_many_arguments)]
    pub async fn local(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        track: LoadedTrack,
        car: String,
        ai: u32,
        laps: u32,
        name: String,
    ) -> Result<Page, JsError> {
        let mut display = Display::new(canvas, &gpu).await.map_err(js)?;
        let play = LocalPlay::new(&mut display, track, &car, ai, laps, &name).map_err(js)?;
        Page::behind(Playing::Local(Box::new(play)), display)
    }

    /// An online game: `kind` is `create` (then `arg` is the track and `laps` its laps),
    /// `join` or `spectate` (then `arg` is the room code). `session` is the token of this
    /// tab's earlier connection (as 16 hex digits, or empty), to take its car back after a
    /// reload.
    #[allow(clippy::too_many_arguments)]
    pub async fn online(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        name: String,
        car: String,
        kind: String,
        arg: String,
        laps: u8,
        session: String,
    ) -> Result<Page, JsError> {
        let game = OnlinePlay::new(&name, &car, &kind, &arg, laps, &session).map_err(js)?;
        let display = Display::new(canvas, &gpu).await.map_err(js)?;
        Ok(Page::over(Playing::Online(Box::new(game)), display))
    }

    /// The replay file `bytes` played back on `track` (the one [`replay_track`] names),
    /// drawn on `canvas` through `gpu`; refused with the reason when the file is damaged,
    /// of another track or of cars this build does not have.
    pub async fn playback(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        track: LoadedTrack,
        bytes: Vec<u8>,
    ) -> Result<Page, JsError> {
        let mut display = Display::new(canvas, &gpu).await.map_err(js)?;
        let play = ReplayPlay::new(&mut display, track, &bytes).map_err(js)?;
        Page::behind(Playing::Replay(Box::new(play)), display)
    }

    /// A run of experiment `name` (its file's text `source`, from `GET /api/experiments/NAME`)
    /// under `condition` by `participant`, on `track` (the experiment's), drawn on `canvas`
    /// through `gpu`. It holds still until [`Page::start`], and is recorded
    /// ([`Page::replay`]); refused with the reason for an unknown condition, a bad
    /// participant id or a file that does not read.
    #[allow(clippy::too_many_arguments)]
    pub async fn study(
        canvas: web_sys::HtmlCanvasElement,
        gpu: String,
        track: LoadedTrack,
        name: String,
        source: String,
        condition: String,
        participant: String,
    ) -> Result<Page, JsError> {
        let mut display = Display::new(canvas, &gpu).await.map_err(js)?;
        let play = StudyPlay::new(
            &mut display,
            track,
            &name,
            &source,
            &condition,
            &participant,
        )
        .map_err(js)?;
        Page::behind(Playing::Study(Box::new(play)), display)
    }

    /// One animation frame at page time `now_ms`: the game runs on, then a picture.
    pub fn frame(&mut self, now_ms: f64) -> Result<(), JsError> {
        let dt = self
            .last_ms
            .map_or(0.0, |t| ((now_ms - t) / 1000.0).clamp(0.0, MAX_FRAME));
        self.last_ms = Some(now_ms);
        // The gear request is an event: it stays until a tick has taken it.
        game(&mut self.playing).advance(now_ms, dt, &mut self.input);
        let scene = game(&mut self.playing)
            .scene(&mut self.display, now_ms, dt)
            .map_err(js)?;
        self.followed_at = scene.followed.map(|(at, _)| at);
        if let Some((position, rotation)) = scene.followed {
            if self.camera.mode == CameraMode::Tv {
                self.camera.post = self.tv_post(position);
            }
            self.camera.follow(position, rotation, dt);
        }
        self.display.set_view(game_ref(&self.playing).view());
        let now_s = now_ms / 1000.0;
        self.skids.lay(&scene.slides, now_s);
        self.smoke.emit(&scene.slides, now_s);
        if self.display.has_track() {
            // Never an error: without a picture (a lost GPU) the game goes on.
            let marks = self.skids.vertices(self.camera.eye, now_s);
            let (right, up) = self.camera.right_up();
            let puffs = self.smoke.vertices(self.camera.eye, right, up, now_s);
            self.display
                .draw(&self.camera, &scene.cars, &marks, &puffs, dt);
        }
        Ok(())
    }

    /// The game as JSON: its [`HudState`] and the picture's fields
    /// ([`Display::describe`]), the camera, the controls and the aids the player's car
    /// drives with (`{abs, traction, automatic}`, or null: no car of the player's, or
    /// none predicted yet).
    pub fn state(&self, now_ms: f64) -> String {
        let hud = game_ref(&self.playing).hud(now_ms);
        let mut v = serde_json::to_value(hud).expect("plain data");
        self.display.describe(&mut v);
        v["camera"] = serde_json::json!(self.camera.mode.name());
        v["camera_eye"] = serde_json::json!(self.camera.eye.to_array());
        v["skid_segments"] = serde_json::json!(self.skids.len());
        v["smoke_puffs"] = serde_json::json!(self.smoke.len());
        v["fov_deg"] = serde_json::json!(self.camera.fov_y.to_degrees());
        v["base_fov_deg"] = serde_json::json!(self.camera.base_fov_y.to_degrees());
        let (want, (throttle, brake)) = (self.input.want, self.input.pedals());
        v["input"] = serde_json::json!({
            "steering": want.steering, "throttle": throttle, "brake": brake,
            "handbrake": want.handbrake, "keys": self.input.ease,
        });
        let aids = match &self.playing {
            Playing::Local(p) => p.aids(),
            Playing::Online(p) => p
                .client
                .prediction()
                .and_then(|(world, me)| world.vehicle(me))
                .map(|v| v.aids()),
            Playing::Replay(_) | Playing::Study(_) => None,
        };
        v["aids"] = serde_json::json!(aids);
        v.to_string()
    }

    /// The followed car's telemetry from sequence number `from` on: each sample's
    /// [`CHANNELS`] one after another (at most [`crate::telemetry::MAX_ROWS`] samples; ask
    /// again from where they end).
    pub fn telemetry_rows(&self, from: f64) -> Vec<f32> {
        game_ref(&self.playing)
            .trace()
            .map_or_else(Vec::new, |(t, _)| t.rows(from.max(0.0) as u64))
    }

    /// What the telemetry holds, as JSON: `channels` (each `[name, unit]`), the followed
    /// `car` (its id, or null), `first` and `next` (the sequence numbers of the samples
    /// kept), `progress` (how much of the race the samples cover yet, 0 to 1) and
    /// `reference` (the lap the delta is against: `name`, empty for the car's own best,
    /// and `lap_s`; or null).
    pub fn telemetry_info(&self) -> String {
        let trace = game_ref(&self.playing).trace();
        let (first, next) = trace.map_or((0, 0), |(t, _)| t.span());
        let reference = trace.and_then(|(t, _)| t.reference()).map(
            |r| serde_json::json!({ "name": r.name, "lap_s": sim_core::tick::seconds(r.ticks) }),
        );
        serde_json::json!({
            "channels": CHANNELS,
            "car": trace.and_then(|(t, _)| t.car()).map(|c| c.0),
            "first": first,
            "next": next,
            "progress": trace.map_or(0.0, |(_, p)| p),
            "reference": reference,
        })
        .to_string()
    }

    /// The lap the delta is against, per tick from its start: distance into the lap (m) and
    /// speed (km/h), one pair after another (for plotting two laps by distance).
    pub fn telemetry_reference(&self) -> Vec<f32> {
        game_ref(&self.playing)
            .trace()
            .and_then(|(t, _)| t.reference())
            .map_or_else(Vec::new, |r| {
                r.profile.iter().flat_map(|&(d, v)| [d as f32, v]).collect()
            })
    }

    /// The followed car's telemetry as CSV (the columns of `hempster replay csv`): all of
    /// it, or only lap `lap` (1 for the first; 0: all).
    pub fn telemetry_csv(&self, lap: u32) -> String {
        game_ref(&self.playing)
            .trace()
            .map_or_else(String::new, |(t, _)| t.csv((lap > 0).then_some(lap)))
    }

    /// The track's drive line seen from above: x and y, world m, one point after another.
    pub fn drive_line(&self) -> Vec<f32> {
        game_ref(&self.playing)
            .drive_line()
            .iter()
            .flat_map(|p| [p.x as f32, p.y as f32])
            .collect()
    }

    /// The controls from now on (steering -1..1, positive left; pedals 0..1; `shift` -1, 0
    /// or +1 applies once, kept until a tick takes it). `keys`: the pedals are keys (on or
    /// off), eased in tick by tick ([`PedalRamp`]) except in a study.
    pub fn set_input(
        &mut self,
        steering: f32,
        throttle: f32,
        brake: f32,
        handbrake: f32,
        shift: i8,
        keys: bool,
    ) {
        let shift = if self.input.want.shift != 0 {
            self.input.want.shift
        } else {
            shift
        };
        self.input.ease = keys;
        self.input.want = DriverInput {
            steering,
            throttle,
            brake,
            handbrake,
            shift,
        }
        .sanitized();
    }

    /// The field of view at rest, degrees vertically (40 to 100; the settings'): the
    /// chase and cockpit cameras widen it with speed.
    pub fn set_fov(&mut self, degrees: f32) {
        let degrees = if degrees.is_finite() { degrees } else { 60.0 };
        self.camera.base_fov_y = degrees.clamp(40.0, 100.0).to_radians();
    }

    /// The next camera (chase, cockpit, free); its name.
    pub fn cycle_camera(&mut self) -> String {
        self.camera.cycle().name().to_string()
    }

    /// Moves the free camera (m) and turns it (rad).
    pub fn fly(&mut self, ahead: f64, right: f64, up: f64, yaw: f32, pitch: f32) {
        self.camera.fly(ahead, right, up, yaw, pitch);
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        self.display.resize(width, height);
    }

    /// Takes the GPU device away, as a driver reset would (for tests of the recovery).
    pub fn lose_device(&mut self) {
        self.display.lose_device();
    }

    /// Puts the sun in direction (`x`, `y`, `z`) (towards it, world axes, z up).
    pub fn set_sun(&mut self, x: f32, y: f32, z: f32) {
        self.display.set_sun(x, y, z);
    }

    /// Puts the sun where it stands at `hours` (local solar time, 12 is noon).
    pub fn set_time_of_day(&mut self, hours: f64) {
        self.display.set_time_of_day(hours);
    }

    /// Sun shadows on or off.
    pub fn set_shadows(&mut self, on: bool) {
        self.display.set_shadows(on);
    }

    /// The track's scenery on or off.
    pub fn set_scenery(&mut self, on: bool) {
        self.display.set_scenery(on);
    }

    /// The player's car in `paint` (`#rrggbb`), and online `car` for the next race (the
    /// lobby's choice; the local race keeps its car). An unreadable colour changes nothing.
    pub fn set_car(&mut self, car: String, paint: String) {
        let Some(srgb) = crate::mesh::parse_paint(&paint) else {
            return;
        };
        match &mut self.playing {
            Playing::Local(p) => p.set_paint(&mut self.display, srgb),
            Playing::Online(p) => p.client.set_car(&car, srgb),
            Playing::Replay(_) | Playing::Study(_) => {}
        }
    }

    /// The player's car drives with these aids from the next tick on (locally and online;
    /// a replay's or a study's cars keep theirs): anti-lock brakes, traction control and
    /// automatic gears.
    pub fn set_aids(&mut self, abs: bool, traction: bool, automatic: bool) {
        let aids = sim_core::aids::Aids {
            abs,
            traction,
            automatic,
        };
        match &mut self.playing {
            Playing::Local(p) => p.set_aids(aids),
            Playing::Online(p) => p.client.set_aids(aids),
            Playing::Replay(_) | Playing::Study(_) => {}
        }
    }

    // The local game's own.

    /// Hands the player's car to an autopilot (`on`) or back.
    pub fn set_autopilot(&mut self, on: bool) -> Result<(), JsError> {
        self.local_game()?.set_autopilot(on);
        Ok(())
    }

    /// Races the local player against the best lap of replay file `bytes` (of the car
    /// `grid` places on its grid, 0 the first; negative: the quickest of any), a see-through
    /// car that touches nothing; the lap delta is in the state's `ghost`. Returns who drove
    /// it and its time, as text.
    pub fn set_ghost(&mut self, bytes: &[u8], grid: i32) -> Result<String, JsError> {
        let grid = u32::try_from(grid).ok();
        let Playing::Local(game) = &mut self.playing else {
            return Err(js("a ghost races in a local game".to_string()));
        };
        let (name, lap) = game.set_ghost(&mut self.display, bytes, grid).map_err(js)?;
        Ok(format!("{name}, {lap:.3} s"))
    }

    /// The local race (or the experiment's run) so far as a replay file (`.hrp`): to
    /// download, or to send to the server (`POST /api/replays`, or a run's
    /// `POST /api/experiments/NAME/runs`).
    pub fn replay(&mut self) -> Result<Vec<u8>, JsError> {
        match &self.playing {
            Playing::Study(g) => Ok(g.game.replay().encode()),
            _ => Ok(self.local_game()?.replay()),
        }
    }

    // The experiment's own.

    /// The participant answered the detection task (a key or a button) at page time
    /// `now_ms` (the event's): the tick of that moment takes it, between the last frame's and
    /// the next's.
    pub fn answer(&mut self, now_ms: f64) -> Result<(), JsError> {
        let since = self
            .last_ms
            .map_or(0.0, |t| (now_ms - t).clamp(0.0, MAX_FRAME * 1000.0));
        let later = (since / 1000.0 * f64::from(sim_core::tick::TICK_HZ)).round() as u64;
        self.study_game()?.answer(later);
        Ok(())
    }

    /// The run's measures so far as JSON (as the server gives them once it has raced the run
    /// again: `run`, `events`, `detection`).
    pub fn study_results(&mut self) -> Result<String, JsError> {
        let r = self.study_game()?.results();
        Ok(
            serde_json::json!({ "run": r.run, "events": r.events, "detection": r.detection })
                .to_string(),
        )
    }

    /// Holds the simulation still (or lets it go on); the picture keeps being drawn.
    pub fn pause(&mut self, paused: bool) -> Result<(), JsError> {
        self.local_game()?.pause(paused);
        Ok(())
    }

    /// The player pauses the local race (or goes on): the simulation holds still and the
    /// state says `paused` (the page shows its pause panel).
    pub fn player_pause(&mut self, paused: bool) -> Result<(), JsError> {
        self.local_game()?.player_pause(paused);
        Ok(())
    }

    /// Where on the canvas (fractions of its width and height from the top left) three
    /// points of the player's surroundings are: `shadow`, on the ground just beyond the
    /// car's footprint away from the sun (inside its shadow), `lit`, on the ground 1.5 m
    /// beside the car on the sun's side, and `car`, the body's centre. JSON.
    pub fn probe(&mut self) -> Result<String, JsError> {
        let sun = self.display.sun();
        let view_proj = self.camera.view_proj(self.display.aspect());
        let camera = &self.camera;
        let Playing::Local(game) = &self.playing else {
            return Err(js("only a local game has a probe".to_string()));
        };
        let screen = |p: DVec3| {
            let q = view_proj.project_point3(camera.relative(p));
            [f64::from(q.x + 1.0) / 2.0, f64::from(1.0 - q.y) / 2.0]
        };
        let mut v = game.probe(sun, screen);
        // The darkest skid mark's middle 5 m or more from the followed car (not under it),
        // and the road a metre and a half beside it.
        let mark = self
            .followed_at
            .and_then(|at| self.skids.darkest_away_from(at, 5.0));
        if let Some((centre, across)) = mark {
            v["skid"] = serde_json::json!(screen(centre));
            v["beside_skid"] = serde_json::json!(screen(centre + across * 1.5));
        }
        Ok(v.to_string())
    }

    // The replay's own.

    /// Jumps to `tick` of the recording (exactly as playing to it would).
    pub fn seek(&mut self, tick: f64) -> Result<(), JsError> {
        self.replay_game()?.seek(tick.max(0.0) as u64);
        Ok(())
    }

    /// Playback at `speed` times real time (0.25 to 4).
    pub fn set_speed(&mut self, speed: f64) -> Result<(), JsError> {
        self.replay_game()?.set_speed(speed);
        Ok(())
    }

    /// Holds the playback (or lets it go on).
    pub fn hold(&mut self, paused: bool) -> Result<(), JsError> {
        self.replay_game()?.pause(paused);
        Ok(())
    }

    /// Follows the `k`th car racing (grid order).
    pub fn follow(&mut self, k: i32) -> Result<(), JsError> {
        self.replay_game()?.follow(i64::from(k));
        Ok(())
    }

    /// Watching online, follows car `id` (a player follows their own).
    pub fn follow_car(&mut self, id: u32) -> Result<(), JsError> {
        self.online_game()?.watch(id);
        Ok(())
    }

    /// Follows the car `by` places on in grid order (negative: back): in a replay, or
    /// spectating online.
    pub fn follow_next(&mut self, by: i32) -> Result<(), JsError> {
        match &mut self.playing {
            Playing::Replay(g) => g.game.follow_next(i64::from(by)),
            Playing::Online(g) => g.follow_next(i64::from(by)),
            Playing::Local(_) | Playing::Study(_) => {
                return Err(js("a local game follows the player".to_string()));
            }
        }
        Ok(())
    }

    // The online game's own.

    /// A frame from the server, received at page time `now_ms`.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) -> Result<(), JsError> {
        self.online_game()?
            .client
            .receive(bytes, now_ms)
            .map_err(js)
    }

    /// The frames to send now, oldest first.
    pub fn take_outgoing(&mut self) -> Result<Vec<js_sys::Uint8Array>, JsError> {
        Ok(self
            .online_game()?
            .client
            .take_outgoing()
            .iter()
            .map(|f| js_sys::Uint8Array::from(f.as_slice()))
            .collect())
    }

    /// The session token (16 hex digits; empty before the welcome), for the page to keep
    /// for this tab.
    pub fn session(&mut self) -> Result<String, JsError> {
        Ok(self
            .online_game()?
            .client
            .session()
            .map_or_else(String::new, |t| format!("{t:016x}")))
    }

    /// The room code (empty before a room), for the page's address.
    pub fn room(&mut self) -> Result<String, JsError> {
        Ok(self
            .online_game()?
            .client
            .room()
            .unwrap_or_default()
            .to_string())
    }

    /// The socket dropped; the page is opening another.
    pub fn disconnected(&mut self) -> Result<(), JsError> {
        self.online_game()?.client.disconnected();
        Ok(())
    }

    /// The new socket is open: hello again and back into the room.
    pub fn reconnected(&mut self) -> Result<(), JsError> {
        self.online_game()?.client.reconnected();
        Ok(())
    }

    /// The connection closed for good (with the server's `reason`, or none).
    pub fn closed(&mut self, reason: String) -> Result<(), JsError> {
        self.online_game()?.client.closed(&reason);
        Ok(())
    }

    /// Marks tick `tick` of the race with `note` about car `car` (its id): kept in the
    /// room's replay, and listed in the state's `markers` once the server confirms it.
    pub fn mark(&mut self, tick: f64, car: u32, note: String) -> Result<(), JsError> {
        let note: String = note
            .chars()
            .filter(|c| !c.is_control())
            .take(sim_core::protocol::MAX_NOTE_CHARS)
            .collect();
        self.online_game()?
            .client
            .mark(tick.max(0.0) as u64, car, &note);
        Ok(())
    }

    /// The host starts the race (online), or the participant the run (an experiment).
    pub fn start(&mut self) -> Result<(), JsError> {
        if let Playing::Study(g) = &mut self.playing {
            g.game.start();
            return Ok(());
        }
        self.online_game()?.client.start(false);
        Ok(())
    }

    /// The host starts the race now, whoever has not loaded the track yet.
    pub fn force_start(&mut self) -> Result<(), JsError> {
        self.online_game()?.client.start(true);
        Ok(())
    }

    /// This player is ready (or not) for the next race, as the lobby shows.
    pub fn set_ready(&mut self, ready: bool) -> Result<(), JsError> {
        self.online_game()?.client.set_ready(ready);
        Ok(())
    }

    /// The host sets the next race's track, laps and player limit.
    pub fn set_room(&mut self, track: String, laps: u8, max_players: u8) -> Result<(), JsError> {
        let laps = laps.clamp(1, sim_core::protocol::MAX_LAPS);
        let max = max_players.clamp(1, sim_core::protocol::MAX_PLAYERS);
        self.online_game()?.client.set_room(&track, laps, max);
        Ok(())
    }

    /// The host sets how many of the server's autopilots race.
    pub fn set_bots(&mut self, count: u8) -> Result<(), JsError> {
        self.online_game()?.client.set_bots(count);
        Ok(())
    }

    /// The host removes player `id` (a car id of the lobby) from the room.
    pub fn remove_player(&mut self, id: u32) -> Result<(), JsError> {
        self.online_game()?.client.remove(id);
        Ok(())
    }

    /// Says `text` in the room's chat: one line, cut to the server's limit (which cleans it
    /// as it cleans names).
    pub fn say(&mut self, text: String) -> Result<(), JsError> {
        let text: String = text
            .chars()
            .take(sim_core::protocol::MAX_CHAT_CHARS)
            .collect();
        if sim_core::protocol::clean_chat(&text).is_ok() {
            self.online_game()?.client.say(&text);
        }
        Ok(())
    }

    /// The track the lobby names when it is not the one loaded (none yet, or the host
    /// changed it); the page then fetches it and calls [`Page::set_track`].
    pub fn wanted_track(&mut self) -> Option<String> {
        let Playing::Online(game) = &self.playing else {
            return None;
        };
        game.client.wanted_track().map(str::to_string)
    }

    /// The lobby's track, from [`crate::loading::load_track`].
    pub fn set_track(&mut self, track: LoadedTrack) -> Result<(), JsError> {
        let Playing::Online(game) = &mut self.playing else {
            return Err(js("a local game has its track".to_string()));
        };
        game.set_track(&mut self.display, track).map_err(js)
    }
}

impl Page {
    /// [`Page::over`] with the camera already behind the followed car, not swinging in from
    /// the origin.
    fn behind(playing: Playing, display: Display) -> Result<Page, JsError> {
        let mut page = Page::over(playing, display);
        let scene = game(&mut page.playing)
            .scene(&mut page.display, 0.0, 0.0)
            .map_err(js)?;
        if let Some((position, rotation)) = scene.followed {
            page.camera.follow(position, rotation, 1.0);
        }
        Ok(page)
    }

    /// The TV post nearest `at`, along the drive line of the track now raced (posts made
    /// again when it changes).
    fn tv_post(&mut self, at: glam::DVec3) -> Option<glam::DVec3> {
        let line = game_ref(&self.playing).drive_line();
        if !self.tv.are_along(&line) {
            self.tv = TvPosts::along(&line);
        }
        self.tv.nearest(at)
    }

    fn over(playing: Playing, display: Display) -> Page {
        Page {
            playing,
            display,
            camera: Camera::new(),
            tv: TvPosts::default(),
            skids: SkidMarks::default(),
            smoke: Default::default(),
            followed_at: None,
            input: PedalRamp::default(),
            last_ms: None,
        }
    }

    fn local_game(&mut self) -> Result<&mut LocalPlay, JsError> {
        match &mut self.playing {
            Playing::Local(g) => Ok(g),
            _ => Err(js("not a local game".to_string())),
        }
    }

    fn online_game(&mut self) -> Result<&mut OnlinePlay, JsError> {
        match &mut self.playing {
            Playing::Online(g) => Ok(g),
            _ => Err(js("not an online game".to_string())),
        }
    }

    fn study_game(&mut self) -> Result<&mut crate::study::StudyGame, JsError> {
        match &mut self.playing {
            Playing::Study(g) => Ok(&mut g.game),
            _ => Err(js("not a run of an experiment".to_string())),
        }
    }

    fn replay_game(&mut self) -> Result<&mut crate::replay::ReplayGame, JsError> {
        match &mut self.playing {
            Playing::Replay(g) => Ok(&mut g.game),
            _ => Err(js("not a replay".to_string())),
        }
    }
}

fn game_ref(playing: &Playing) -> &dyn Game {
    match playing {
        Playing::Local(g) => g.as_ref(),
        Playing::Online(g) => g.as_ref(),
        Playing::Replay(g) => g.as_ref(),
        Playing::Study(g) => g.as_ref(),
    }
}

fn game(playing: &mut Playing) -> &mut dyn Game {
    match playing {
        Playing::Local(g) => g.as_mut(),
        Playing::Online(g) => g.as_mut(),
        Playing::Replay(g) => g.as_mut(),
        Playing::Study(g) => g.as_mut(),
    }
}

/// The name of the track replay file `bytes` was raced on (to fetch it before
/// [`Page::playback`]); the reason when the file cannot be read.
#[wasm_bindgen]
pub fn replay_track(bytes: &[u8]) -> Result<String, JsError> {
    sim_core::replay::Replay::decode(bytes)
        .map(|r| r.track.name)
        .map_err(|e| JsError::new(&e.to_string()))
}

fn js(e: String) -> JsError {
    JsError::new(&e)
}
