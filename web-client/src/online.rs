//! The online client: the protocol state machine a page runs against `hempster serve`,
//! independent of the socket (the page moves bytes both ways: [`Online::receive`] and
//! [`Online::take_outgoing`]), so it is tested natively against a real server.
//!
//! It says hello, creates, joins or watches a room, marks a joining player ready, follows
//! the lobby, and once the race counts down predicts the player's own car with sim-core
//! from the inputs it sends (stamped [`Online::lead`] ticks ahead of its estimate of the
//! server's clock), reconciles it with every snapshot ([`Prediction::reconcile_snapshot`]),
//! and keeps every car's poses in an interpolation buffer to draw the others
//! [`INTERPOLATION_DELAY`] behind the newest snapshot.

use glam::IVec3;
use serde::Serialize;
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::interpolation::InterpolationBuffer;
use sim_core::prediction::{Correction, Prediction};
use sim_core::progress::{DriveLine, LapCounter};
use sim_core::protocol::{
    ClientMessage, InputFrame, LobbyPlayer, MAX_INPUTS_PER_MESSAGE, PROTOCOL_VERSION, Refusal,
    ResultEntry, ServerMessage, decode_server, encode_client,
};
use sim_core::snapshot::{CLIENT_HISTORY, CarSnapshot, Pose, SnapshotHistory};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use sim_core::world::{Spawn, World};
use std::collections::BTreeMap;

/// Remote cars are drawn this far behind the newest snapshot, ticks (50 ms): three
/// snapshots at 60 Hz, so one lost or late still leaves two to interpolate between.
pub const INTERPOLATION_DELAY: f64 = 6.0;
/// Inputs are first stamped this many ticks ahead of the server's clock (50 ms); while
/// snapshots show them arriving late the lead grows, to [`MAX_LEAD`].
pub const START_LEAD: Tick = 6;
pub const MAX_LEAD: Tick = 40;
/// Most ticks predicted in one call, a second's worth: a page drawing at 3 frames a second
/// (three SwiftShader browsers on two cores) still keeps up; a tab coming back from the
/// background does not step a minute at once (it re-syncs from the next snapshot).
pub const MAX_STEPS: u32 = 120;

/// What the player asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum Want {
    Create {
        track: String,
        laps: u8,
        max_players: u8,
    },
    Join(String),
    Spectate(String),
}

/// One car as the HUD and `window.hempster.state()` show it online.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OnlineCar {
    pub id: u32,
    pub name: String,
    pub speed_kmh: f32,
    pub rpm: f32,
    pub gear: i32,
    pub lap: u32,
    /// Place in the race now (1: leading): finishers by their place, then by distance
    /// covered along the drive line.
    pub rank: u32,
    pub position: [f64; 3],
}

/// A car's race so far, as this client follows it: its distance along the drive line from
/// the snapshots (for the ranks), and its laps and place from the server's messages.
#[derive(Clone, Debug)]
struct Progress {
    counter: LapCounter,
    /// Tick its lap in progress started, and its best lap, ticks.
    lap_started: Tick,
    best: Option<Tick>,
    finished: Option<u32>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OnlineState {
    pub mode: &'static str,
    /// `connecting`, `lobby`, `countdown`, `racing`, `results` or `refused`.
    pub phase: &'static str,
    pub room: Option<String>,
    pub track: Option<String>,
    pub players: Vec<LobbyPlayer>,
    /// This player's car id (`None` watching).
    pub you: Option<u32>,
    pub host: bool,
    /// The server's tick as estimated now, and the tick the prediction has reached.
    pub tick: Tick,
    pub predicted_tick: Tick,
    /// Seconds to Go while counting down (0 after).
    pub countdown_s: f64,
    /// The race's laps, and the followed car's (this player's, or a spectator's first
    /// car's) index in `cars`, its lap in progress and its best lap, s.
    pub laps: u32,
    pub player: Option<usize>,
    pub lap_time_s: f64,
    pub best_lap_s: Option<f64>,
    pub cars: Vec<OnlineCar>,
    /// The latest refusal or problem, for the page to show.
    pub message: Option<String>,
    /// Snapshots that corrected the prediction, and the largest move, m.
    pub corrections: u32,
    pub worst_correction_m: f64,
    /// Times the prediction fell behind the server and started again from its car.
    pub resyncs: u32,
    pub results: Vec<ResultEntry>,
}

pub struct Online {
    name: String,
    car: String,
    want: Want,
    phase: &'static str,
    outgoing: Vec<Vec<u8>>,
    message: Option<String>,
    room: Option<String>,
    track_name: Option<String>,
    players: Vec<LobbyPlayer>,
    you: Option<u32>,
    ready_sent: bool,
    grid: Vec<u32>,
    go: Tick,
    history: SnapshotHistory,
    buffers: BTreeMap<u32, InterpolationBuffer>,
    latest: BTreeMap<u32, CarSnapshot>,
    laps: BTreeMap<u32, u32>,
    race_laps: u32,
    line: Option<DriveLine>,
    progress: BTreeMap<u32, Progress>,
    /// The newest snapshot's tick and the page time it arrived, ms.
    clock: Option<(Tick, f64)>,
    track: Option<Track>,
    world: Option<World>,
    me: Option<EntityId>,
    prediction: Prediction,
    /// Inputs stamped but perhaps not yet applied: resent until a snapshot says so.
    unacked: Vec<(Tick, InputFrame)>,
    lead: Tick,
    corrections: u32,
    worst: f64,
    resyncs: u32,
    results: Vec<ResultEntry>,
}

impl Online {
    /// A client named `name` driving `car` that wants `want`; its hello is queued.
    pub fn new(name: &str, car: &str, want: Want) -> Online {
        let mut o = Online {
            name: name.to_string(),
            car: car.to_string(),
            want,
            phase: "connecting",
            outgoing: Vec::new(),
            message: None,
            room: None,
            track_name: None,
            players: Vec::new(),
            you: None,
            ready_sent: false,
            grid: Vec::new(),
            go: 0,
            history: SnapshotHistory::new(CLIENT_HISTORY),
            buffers: BTreeMap::new(),
            latest: BTreeMap::new(),
            laps: BTreeMap::new(),
            race_laps: 0,
            line: None,
            progress: BTreeMap::new(),
            clock: None,
            track: None,
            world: None,
            me: None,
            prediction: Prediction::default(),
            unacked: Vec::new(),
            lead: START_LEAD,
            corrections: 0,
            worst: 0.0,
            resyncs: 0,
            results: Vec::new(),
        };
        let hello = ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: o.name.clone(),
            session: None,
        };
        o.send(&hello);
        o
    }

    fn send(&mut self, m: &ClientMessage) {
        self.outgoing.push(encode_client(m));
    }

    /// Frames to send, oldest first.
    pub fn take_outgoing(&mut self) -> Vec<Vec<u8>> {
        std::mem::take(&mut self.outgoing)
    }

    /// The track the room races on (the page fetches `/tracks/NAME.glb` once the lobby
    /// names it); the prediction needs it from the countdown on.
    pub fn set_track(&mut self, track: Track) {
        self.line = Some(DriveLine::new(track.drive_line.clone()));
        self.track = Some(track);
    }

    pub fn track_name(&self) -> Option<&str> {
        self.track_name.as_deref()
    }

    /// The host starts the race.
    pub fn start(&mut self) {
        self.send(&ClientMessage::Start);
    }

    /// This player's car id (`None` watching or before the lobby).
    pub fn you(&self) -> Option<u32> {
        self.you
    }

    /// Car `id`'s speed in the newest snapshot, m/s.
    pub fn speed(&self, id: u32) -> Option<f32> {
        self.latest.get(&id).map(|s| s.linvel().length())
    }

    pub fn lead(&self) -> Tick {
        self.lead
    }

    /// The connection closed (the server went away, or closed it with `reason`).
    pub fn closed(&mut self, reason: &str) {
        self.message = Some(if reason.is_empty() {
            "The server went away.".to_string()
        } else {
            format!("The server closed the connection: {reason}")
        });
        self.phase = "refused";
    }

    /// Handles one frame from the server, received at page time `now_ms`.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) -> Result<(), String> {
        let message = decode_server(bytes).map_err(|e| e.to_string())?;
        match message {
            ServerMessage::Welcome { .. } => {
                let m = match &self.want {
                    Want::Create {
                        track,
                        laps,
                        max_players,
                    } => ClientMessage::CreateRoom {
                        track: track.clone(),
                        laps: *laps,
                        max_players: *max_players,
                        car: self.car.clone(),
                    },
                    Want::Join(code) => ClientMessage::JoinRoom {
                        code: code.clone(),
                        car: self.car.clone(),
                    },
                    Want::Spectate(code) => ClientMessage::Spectate { code: code.clone() },
                };
                self.send(&m);
            }
            ServerMessage::Refused(r) => {
                self.message = Some(refusal_text(&r));
                if self.phase == "connecting" {
                    self.phase = "refused";
                }
            }
            ServerMessage::Rooms(_)
            | ServerMessage::Pong { .. }
            | ServerMessage::WrongWay { .. } => {}
            ServerMessage::Lobby {
                code,
                track,
                players,
                you,
                laps,
            } => {
                self.race_laps = u32::from(laps);
                self.room = Some(code);
                self.track_name = Some(track);
                self.players = players;
                self.you = you;
                if !matches!(self.phase, "countdown" | "racing") {
                    self.phase = "lobby";
                }
                let host = self.is_host();
                if you.is_some() && !host && !self.ready_sent {
                    self.ready_sent = true;
                    self.send(&ClientMessage::Ready { ready: true });
                }
            }
            ServerMessage::Countdown { now, go, grid } => {
                self.phase = "countdown";
                self.grid = grid;
                self.go = go;
                self.history.clear();
                self.buffers.clear();
                self.latest.clear();
                self.laps.clear();
                self.progress.clear();
                self.results.clear();
                self.unacked.clear();
                self.prediction = Prediction::default();
                self.clock = Some((now, now_ms));
                self.world = None;
                self.me = None;
                if let (Some(me), Some(track)) = (self.you, self.track.as_ref())
                    && let Some(slot) = self
                        .grid
                        .iter()
                        .position(|&c| c == me)
                        .and_then(|k| track.start_slots.get(k))
                {
                    let assembly = crate::game::builtin_car(self.car_of(me).unwrap_or(&self.car))?;
                    let mut world = World::on_track(track)?;
                    let id = world.spawn(&assembly, Spawn::on_slot(slot, 0.0));
                    world.set_tick(now);
                    self.world = Some(world);
                    self.me = Some(id);
                }
            }
            ServerMessage::Snapshot {
                seq,
                tick,
                baseline,
                reference,
                last_input,
                cars,
            } => {
                if self.phase == "countdown" && tick >= self.go {
                    self.phase = "racing";
                }
                let reference = IVec3::from_array(reference);
                let Some(decoded) = self
                    .history
                    .receive(seq, tick, baseline, reference, &cars, &self.grid)
                    .cloned()
                else {
                    // A baseline already forgotten: say nothing; the server goes absolute.
                    return Ok(());
                };
                self.send(&ClientMessage::Ack { snapshot: seq });
                self.clock = Some((tick, now_ms));
                for (id, car) in &decoded.cars {
                    self.buffers.entry(*id).or_default().push(tick, car.pose());
                    self.latest.insert(*id, *car);
                    if let Some(line) = &self.line {
                        let at = car.position().to_world();
                        let go = self.go;
                        self.progress
                            .entry(*id)
                            .or_insert_with(|| Progress {
                                counter: LapCounter::new(line, at),
                                lap_started: go,
                                best: None,
                                finished: None,
                            })
                            .counter
                            .update(line, at);
                    }
                }
                // Inputs the server has applied need no resending; a late one means more lead.
                if let Some(applied) = last_input {
                    self.unacked.retain(|(t, _)| *t > applied);
                    if applied + 2 < tick {
                        self.lead = (self.lead + 1).min(MAX_LEAD);
                    }
                }
                if let (Some(world), Some(me), Some(mine)) =
                    (self.world.as_mut(), self.me, self.you)
                    && let Some(car) = decoded
                        .cars
                        .iter()
                        .find(|(id, _)| *id == mine)
                        .map(|(_, c)| *c)
                {
                    if world.tick() > tick {
                        if let Correction::Moved(d) = self
                            .prediction
                            .reconcile_snapshot(world, me, reference, tick, &car)
                        {
                            self.corrections += 1;
                            self.worst = self.worst.max(d);
                        }
                    } else if let Some(mut state) = world.car_state(me) {
                        // The prediction fell behind the server (a stalled page): take the
                        // server's car and go on from its tick.
                        car.apply_to(&mut state);
                        world.set_car_state(me, &state);
                        world.set_tick(tick);
                        self.prediction = Prediction::default();
                        self.unacked.clear();
                        self.resyncs += 1;
                    }
                }
            }
            ServerMessage::Lap { id, lap, time, .. } => {
                self.laps.insert(id, lap);
                if let Some(p) = self.progress.get_mut(&id) {
                    p.lap_started += time;
                    p.best = Some(p.best.map_or(time, |b| b.min(time)));
                }
            }
            ServerMessage::Finished { id, place, .. } => {
                if let Some(p) = self.progress.get_mut(&id) {
                    p.finished = Some(place);
                }
            }
            ServerMessage::CarRemoved { id } => {
                self.grid.retain(|&c| c != id);
                self.buffers.remove(&id);
                self.latest.remove(&id);
            }
            ServerMessage::Results(results) => {
                self.results = results;
                self.phase = "results";
                self.world = None;
                self.ready_sent = false;
            }
        }
        Ok(())
    }

    fn car_of(&self, id: u32) -> Option<&str> {
        self.players
            .iter()
            .find(|p| p.id == id)
            .map(|p| p.car.as_str())
    }

    fn is_host(&self) -> bool {
        self.you
            .is_some_and(|me| self.players.iter().any(|p| p.id == me && p.host))
    }

    /// The server's tick as estimated at page time `now_ms` (fractional).
    pub fn server_tick(&self, now_ms: f64) -> f64 {
        self.clock.map_or(0.0, |(tick, at)| {
            tick as f64 + (now_ms - at).max(0.0) * f64::from(TICK_HZ) / 1000.0
        })
    }

    /// Predicts the player's car up to [`Online::lead`] ticks past the server's clock with
    /// `input`, and queues those inputs (with any the server has not applied yet).
    /// Returns whether `input` went with a tick: when none was due, its gear request is
    /// still to send.
    pub fn step(&mut self, now_ms: f64, input: DriverInput) -> bool {
        let target = self.server_tick(now_ms) as Tick + self.lead;
        let (Some(world), Some(me)) = (self.world.as_mut(), self.me) else {
            return false;
        };
        let frame = InputFrame::from_input(input);
        let mut steps = 0;
        let mut first_shift = true;
        while world.tick() < target && steps < MAX_STEPS {
            let tick = world.tick();
            // A gear request goes with one tick only.
            let mut f = frame;
            if !first_shift {
                f.shift = 0;
            }
            first_shift = false;
            let applied = sim_core::race::gate(self.go, tick, f.to_input());
            self.prediction.record(tick, applied);
            world.set_input(me, applied);
            world.step();
            self.prediction.record_state(world, me);
            self.unacked.push((tick, f));
            steps += 1;
        }
        // The newest inputs, as many as a message takes.
        if steps > 0 {
            let from = self.unacked.len().saturating_sub(MAX_INPUTS_PER_MESSAGE);
            let batch = &self.unacked[from..];
            // Contiguous from the first: gaps cannot happen (one entry a tick, in order).
            let first = batch[0].0;
            let frames = batch.iter().map(|(_, f)| *f).collect();
            self.send(&ClientMessage::Inputs { first, frames });
        }
        steps > 0
    }

    /// Every car's pose to draw at page time `now_ms`: the player's own predicted, the
    /// others interpolated [`INTERPOLATION_DELAY`] behind the server's clock.
    pub fn poses(&self, now_ms: f64) -> Vec<(u32, Pose)> {
        let at = self.server_tick(now_ms) - INTERPOLATION_DELAY;
        self.grid
            .iter()
            .filter_map(|&id| {
                if Some(id) == self.you
                    && let (Some(world), Some(me)) = (self.world.as_ref(), self.me)
                {
                    let frame = world.body_frame(me)?;
                    return Some((
                        id,
                        Pose {
                            position: world.position(me)?,
                            rotation: frame.rotation,
                        },
                    ));
                }
                Some((id, self.buffers.get(&id)?.sample(at)?))
            })
            .collect()
    }

    /// Car ids in grid order and their blueprints.
    pub fn grid(&self) -> Vec<(u32, String)> {
        self.grid
            .iter()
            .map(|&id| (id, self.car_of(id).unwrap_or("p917").to_string()))
            .collect()
    }

    pub fn state(&self, now_ms: f64) -> OnlineState {
        let poses: BTreeMap<u32, Pose> = self.poses(now_ms).into_iter().collect();
        let mut cars: Vec<OnlineCar> = self
            .grid
            .iter()
            .filter_map(|&id| {
                let snap = self.latest.get(&id)?;
                let position = poses.get(&id).map_or(snap.position(), |p| p.position);
                Some(OnlineCar {
                    id,
                    name: self
                        .players
                        .iter()
                        .find(|p| p.id == id)
                        .map_or_else(|| format!("Car {id}"), |p| p.name.clone()),
                    speed_kmh: snap.linvel().length() * 3.6,
                    rpm: snap.rpm(),
                    gear: snap.gear,
                    lap: self.laps.get(&id).copied().unwrap_or(0),
                    rank: 0,
                    position: position.to_world().to_array(),
                })
            })
            .collect();
        // Finishers by place, then the rest by distance covered (a car not yet seen last).
        let key = |id: u32| match self.progress.get(&id) {
            Some(Progress {
                finished: Some(place),
                ..
            }) => (0, f64::from(*place)),
            Some(p) => (1, -p.counter.distance()),
            None => (2, 0.0),
        };
        let mut order: Vec<u32> = cars.iter().map(|c| c.id).collect();
        order.sort_by(|a, b| {
            key(*a)
                .partial_cmp(&key(*b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        for car in &mut cars {
            car.rank = order
                .iter()
                .position(|&id| id == car.id)
                .map_or(0, |k| k as u32 + 1);
        }
        let server_tick = self.server_tick(now_ms);
        let player = self
            .you
            .and_then(|me| cars.iter().position(|c| c.id == me))
            .or((!cars.is_empty() && self.you.is_none()).then_some(0));
        let followed = player.and_then(|k| self.progress.get(&cars[k].id));
        let lap_time_s = match (self.phase, followed) {
            ("racing", Some(p)) if p.finished.is_none() => {
                ((server_tick - p.lap_started as f64) / f64::from(TICK_HZ)).max(0.0)
            }
            _ => 0.0,
        };
        let best_lap_s = followed
            .and_then(|p| p.best)
            .map(|b| b as f64 / f64::from(TICK_HZ));
        OnlineState {
            mode: "online",
            phase: self.phase,
            room: self.room.clone(),
            track: self.track_name.clone(),
            players: self.players.clone(),
            you: self.you,
            host: self.is_host(),
            tick: self.server_tick(now_ms) as Tick,
            predicted_tick: self.world.as_ref().map_or(0, World::tick),
            countdown_s: if self.phase == "countdown" {
                ((self.go as f64 - self.server_tick(now_ms)) / f64::from(TICK_HZ)).max(0.0)
            } else {
                0.0
            },
            laps: self.race_laps,
            player,
            lap_time_s,
            best_lap_s,
            cars,
            message: self.message.clone(),
            corrections: self.corrections,
            worst_correction_m: self.worst,
            resyncs: self.resyncs,
            results: self.results.clone(),
        }
    }
}

/// What a refusal means, for a person.
pub fn refusal_text(r: &Refusal) -> String {
    match r {
        Refusal::Version { server } => {
            format!("The server speaks protocol {server}; reload the page.")
        }
        Refusal::NoSuchRoom => "There is no room with that code.".into(),
        Refusal::RoomFull => "That room is full.".into(),
        Refusal::TooManyRooms => "The server has as many rooms as it takes.".into(),
        Refusal::UnknownTrack => "The server has no such track.".into(),
        Refusal::UnknownCar => "The server has no such car.".into(),
        Refusal::NotHost => "Only the host can do that.".into(),
        Refusal::RaceRunning => "A race is running: watch it, or join the next one.".into(),
        Refusal::Protocol(why) => format!("The server refused a message: {why}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::protocol::encode_server;
    use sim_core::snapshot::SnapshotCars;

    fn ring() -> Track {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
        sim_core::track::glb::read("ring", &std::fs::read(path).unwrap())
            .unwrap()
            .0
    }

    fn give(o: &mut Online, m: ServerMessage, now_ms: f64) {
        o.receive(&encode_server(&m).unwrap(), now_ms).unwrap();
    }

    /// The cars `grid` standing on their start slots, as the snapshot after `tick`.
    fn standing(track: &Track, grid: &[u32], seq: u32, tick: Tick) -> ServerMessage {
        let assembly = crate::game::builtin_car("p917").unwrap();
        let mut world = World::on_track(track).unwrap();
        let cars = grid
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let e = world.spawn(&assembly, Spawn::on_slot(&track.start_slots[k], 0.0));
                (
                    id,
                    CarSnapshot::of(IVec3::ZERO, &world.car_state(e).unwrap()),
                )
            })
            .collect();
        let cars = SnapshotCars { tick, cars };
        ServerMessage::Snapshot {
            seq,
            tick,
            baseline: None,
            reference: [0; 3],
            last_input: None,
            cars: cars.encode(IVec3::ZERO, None),
        }
    }

    #[test]
    fn a_step_with_no_tick_due_says_its_input_is_still_to_send() {
        // Regression: a frame that predicted no tick dropped its gear request (the page
        // cleared it after every frame; at 144 Hz about one frame in six has no tick).
        let track = ring();
        let mut o = Online::new("Ada", "p917", Want::Join("ABCD".into()));
        o.set_track(track.clone());
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCD".into(),
                track: "ring".into(),
                laps: 1,
                players: Vec::new(),
                you: Some(1),
            },
            0.0,
        );
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        let shift = DriverInput {
            shift: 1,
            ..Default::default()
        };
        // The first frame predicts up to the lead; a second at the same moment has none.
        assert!(o.step(0.0, shift));
        assert!(!o.step(0.0, shift));
        // 10 ms on, a tick is due again.
        assert!(o.step(10.0, shift));
    }

    #[test]
    fn the_servers_laps_and_places_give_the_hud_its_lap_times_and_ranks() {
        let track = ring();
        let mut o = Online::new("Ada", "p917", Want::Join("ABCD".into()));
        o.set_track(track.clone());
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCD".into(),
                track: "ring".into(),
                laps: 2,
                players: Vec::new(),
                you: Some(1),
            },
            0.0,
        );
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        // On the grid: the pole sitter (Ada, slot 0) leads; no lap time before Go.
        let s = o.state(0.0);
        assert_eq!((s.laps, s.player), (2, Some(0)));
        assert_eq!(s.cars.iter().map(|c| c.rank).collect::<Vec<_>>(), [1, 2]);
        assert_eq!((s.lap_time_s, s.best_lap_s), (0.0, None));
        // Ada's first lap took 6000 ticks (50 s): her next started at 6360; at 7560 it
        // has run 10 s.
        give(
            &mut o,
            ServerMessage::Lap {
                id: 1,
                lap: 1,
                time: 6000,
                best: true,
            },
            0.0,
        );
        give(&mut o, standing(&track, &[1, 2], 2, 7560), 1000.0);
        let s = o.state(1000.0);
        assert_eq!(s.phase, "racing");
        assert_eq!(s.best_lap_s, Some(50.0));
        assert!((s.lap_time_s - 10.0).abs() < 1e-9, "{}", s.lap_time_s);
        assert_eq!(s.cars[0].lap, 1);
        // Bob takes the flag first: he ranks first whatever the distances say.
        give(
            &mut o,
            ServerMessage::Finished {
                id: 2,
                place: 1,
                total: 12000,
            },
            1000.0,
        );
        let s = o.state(1000.0);
        assert_eq!(s.cars.iter().map(|c| c.rank).collect::<Vec<_>>(), [2, 1]);
    }
}
