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

use crate::game::ResultLine;
use crate::mesh::{WheelPose, wheel_pose, wheel_poses};
use glam::{DVec3, IVec3};
use serde::Serialize;
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::interpolation::InterpolationBuffer;
use sim_core::prediction::{Correction, Other, Prediction};
use sim_core::progress::{DriveLine, LapCounter};
use sim_core::protocol::{
    ClientMessage, InputFrame, LobbyPlayer, MAX_INPUTS_PER_MESSAGE, Notice, PROTOCOL_VERSION,
    Refusal, ResultEntry, ServerMessage, decode_server, encode_client,
};
use sim_core::snapshot::{CLIENT_HISTORY, CarSnapshot, Pose, SnapshotHistory};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use sim_core::vehicle::Vehicle;
use sim_core::world::{Spawn, World};
use sim_core::world_space::WorldPosition;
use std::collections::{BTreeMap, BTreeSet};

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
/// Corrections of the player's own car up to this far are eased out of the picture, m;
/// farther ones snap (easing a car across a wall would show it driving through it).
pub const SMOOTH_LIMIT: f64 = 2.0;
/// How fast an eased correction fades, 1/s: `exp(-SMOOTH_RATE * t)` of it is still drawn
/// after `t` s (a tenth after 0.23 s). Raising it shows more of the jump; lowering it
/// draws the car off its simulated place for longer.
pub const SMOOTH_RATE: f64 = 10.0;
/// Other cars this close to the player's own (m, between body origins, in the newest
/// snapshot) share its prediction's world, so contact with them is predicted. The lead is
/// at most a third of a second: at a closing speed of 100 m/s that is 33 m. Raising it
/// costs a replay of the lead's ticks with more cars at every snapshot.
pub const PREDICT_OTHERS_WITHIN: f64 = 40.0;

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
    /// Front wheels' steering angle, rad, positive left (from the snapshots).
    pub steer: f32,
    /// Where it points, rad anticlockwise from +y, seen from above.
    pub heading: f32,
    /// The player's own car: how hard its tyres slide (0..1) and its latest knock (m/s,
    /// fading), from the prediction, as the local game reports them (0 for the others).
    pub slip: f32,
    pub impact: f32,
}

/// A car's race so far, as this client follows it: its distance along the drive line from
/// the snapshots (for the ranks), and its laps and place from the server's messages (which
/// can come before its first snapshot: a client joining a running race hears them first).
#[derive(Clone, Debug)]
struct Progress {
    /// From the car's first snapshot on.
    counter: Option<LapCounter>,
    /// The counter started after Go (a reload, a reconnection, a spectator coming late):
    /// it never saw the start, so the distance is the server's laps and where on the line.
    late: bool,
    /// Tick its lap in progress started, and its best lap, ticks.
    lap_started: Tick,
    best: Option<Tick>,
    finished: Option<u32>,
}

impl Progress {
    fn new(go: Tick) -> Progress {
        Progress {
            counter: None,
            late: false,
            lap_started: go,
            best: None,
            finished: None,
        }
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OnlineState {
    pub mode: &'static str,
    /// `connecting`, `lobby`, `countdown`, `racing`, `results` or `refused`.
    pub phase: &'static str,
    /// The socket is gone and the page is opening another (the phase is where it was).
    pub reconnecting: bool,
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
    /// The race rules warn the followed car that it drives the wrong way.
    pub wrong_way: bool,
    /// The classification, with the names the cars raced under.
    pub results: Vec<ResultLine>,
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
    /// The track alone, for where other cars' wheels stand.
    ground: Option<World>,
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
    /// Every car's name as the lobby last gave it: kept after its driver leaves, so the
    /// results and the others' screens still say who drove it.
    names: BTreeMap<u32, String>,
    /// Cars the race rules warn that they drive the wrong way.
    wrong_way: BTreeSet<u32>,
    /// The session token from the welcome (the page keeps it to take the car back after a
    /// reload or a dropped socket).
    session: Option<u64>,
    reconnecting: bool,
    /// A race joined while running: the prediction waits for the server's car.
    awaiting_sync: bool,
    /// The tick the prediction last restarted from the server's car.
    synced_at: Option<Tick>,
    /// What the last corrections moved the player's car by, still being eased out of the
    /// picture, m, as of page time `smoothed_at` ms.
    smoothing: DVec3,
    smoothed_at: f64,
    /// The player's car's velocity after the last predicted tick, m/s, and its knock.
    last_velocity: glam::Vec3,
    impact: f32,
    /// Other cars in the prediction's world: car id -> its entity there.
    others: BTreeMap<u32, EntityId>,
    predict_others: bool,
    /// Blueprints of the cars spawned there, parsed once.
    assemblies: BTreeMap<String, sim_core::blueprint::Assembly>,
    /// Each car's acceleration along its heading between its last two snapshots, m/s².
    accel: BTreeMap<u32, f32>,
}

impl Online {
    /// A client named `name` driving `car` that wants `want`; its hello is queued.
    pub fn new(name: &str, car: &str, want: Want) -> Online {
        Online::with_session(name, car, want, None)
    }

    /// As [`Online::new`], with the session token of an earlier connection (a reload), to
    /// take its car back.
    pub fn with_session(name: &str, car: &str, want: Want, session: Option<u64>) -> Online {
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
            ground: None,
            world: None,
            me: None,
            prediction: Prediction::default(),
            unacked: Vec::new(),
            lead: START_LEAD,
            corrections: 0,
            worst: 0.0,
            resyncs: 0,
            results: Vec::new(),
            names: BTreeMap::new(),
            wrong_way: BTreeSet::new(),
            session,
            reconnecting: false,
            awaiting_sync: false,
            synced_at: None,
            smoothing: DVec3::ZERO,
            smoothed_at: 0.0,
            last_velocity: glam::Vec3::ZERO,
            impact: 0.0,
            others: BTreeMap::new(),
            predict_others: true,
            assemblies: BTreeMap::new(),
            accel: BTreeMap::new(),
        };
        o.hello();
        o
    }

    fn hello(&mut self) {
        let hello = ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: self.name.clone(),
            session: self.session,
        };
        self.send(&hello);
    }

    /// The session token the server gave (`None` before its welcome).
    pub fn session(&self) -> Option<u64> {
        self.session
    }

    /// The socket dropped: nothing more is sent until [`Online::reconnected`]; the race
    /// shown holds where it was.
    pub fn disconnected(&mut self) {
        self.reconnecting = true;
        self.outgoing.clear();
        self.unacked.clear();
    }

    /// A new socket is open: hello again with the session token, then back into the room
    /// (the server gives a parked car back to its driver).
    pub fn reconnected(&mut self) {
        self.outgoing.clear();
        self.hello();
    }

    /// The room code this client is in, to come back to (the page puts it in its URL so
    /// that a reload joins this room rather than hosting another).
    pub fn room(&self) -> Option<&str> {
        self.room.as_deref()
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
    pub fn set_track(&mut self, track: Track) -> Result<(), String> {
        self.line = Some(DriveLine::new(track.drive_line.clone()));
        // One step with no cars builds its query structures (rapier adds colliders to
        // them as it steps): before that a ray finds nothing.
        self.ground = World::on_track(&track).ok().map(|mut g| {
            g.step();
            g
        });
        self.track = Some(track);
        self.prepare_prediction()
    }

    /// Makes the prediction's world once a race is on and this player's car id, its grid
    /// slot and the track are all known (in whatever order they came). A race joined
    /// after Go (a reload, a reconnection) has the car somewhere on the track, not on its
    /// slot: the prediction waits for the server's car from the next snapshot.
    fn prepare_prediction(&mut self) -> Result<(), String> {
        if self.world.is_some() || !matches!(self.phase, "countdown" | "racing") {
            return Ok(());
        }
        let (Some(me), Some(track)) = (self.you, self.track.as_ref()) else {
            return Ok(());
        };
        let Some(slot) = self
            .grid
            .iter()
            .position(|&c| c == me)
            .and_then(|k| track.start_slots.get(k))
        else {
            return Ok(());
        };
        let assembly = sim_core::blueprint::builtin_car(self.car_of(me).unwrap_or(&self.car))?;
        let mut world = World::on_track(track)?;
        let id = world.spawn(&assembly, Spawn::on_slot(slot, 0.0));
        let now = self.clock.map_or(self.go, |(tick, _)| tick);
        world.set_tick(now);
        self.awaiting_sync = now > self.go;
        self.world = Some(world);
        self.me = Some(id);
        Ok(())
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
            ServerMessage::Welcome { session, .. } => {
                self.session = Some(session);
                let back = self.reconnecting;
                self.reconnecting = false;
                let m = match (&self.want, self.room.clone()) {
                    // Back after a dropped socket: the same room, the same car.
                    (Want::Spectate(_), Some(code)) if back => ClientMessage::Spectate { code },
                    (_, Some(code)) if back => ClientMessage::JoinRoom {
                        code,
                        car: self.car.clone(),
                    },
                    (want, _) => match want {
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
                    },
                };
                self.send(&m);
            }
            ServerMessage::Refused(r) => {
                self.message = Some(refusal_text(&r));
                if self.phase == "connecting" {
                    self.phase = "refused";
                }
            }
            ServerMessage::Rooms(_) | ServerMessage::Pong { .. } => {}
            ServerMessage::Notice(notice) => self.message = Some(notice_text(&notice)),
            ServerMessage::WrongWay { id, on } => {
                if on {
                    self.wrong_way.insert(id);
                } else {
                    self.wrong_way.remove(&id);
                }
            }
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
                for p in &players {
                    self.names.insert(p.id, p.name.clone());
                }
                self.players = players;
                self.you = you;
                if !matches!(self.phase, "countdown" | "racing") {
                    self.phase = "lobby";
                }
                // Back in a running race (the countdown came first): predict again.
                self.prepare_prediction()?;
                let host = self.is_host();
                // Ready belongs to the lobby: a player back in a running race drives on.
                if self.phase == "lobby" && you.is_some() && !host && !self.ready_sent {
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
                self.wrong_way.clear();
                self.prediction = Prediction::default();
                self.clock = Some((now, now_ms));
                self.world = None;
                self.others.clear();
                self.me = None;
                self.smoothing = DVec3::ZERO;
                self.prepare_prediction()?;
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
                // Acks belong to the race: one crossing the results would be out of turn.
                if matches!(self.phase, "countdown" | "racing") {
                    self.send(&ClientMessage::Ack { snapshot: seq });
                }
                let since = self.clock.map(|(t, _)| t);
                self.clock = Some((tick, now_ms));
                for (id, car) in &decoded.cars {
                    self.buffers.entry(*id).or_default().push(tick, car.pose());
                    // Its acceleration along its heading since the last snapshot: what the
                    // prediction guesses its pedals from.
                    if let (Some(before), Some(t)) = (self.latest.get(id), since)
                        && tick > t
                    {
                        let forward = car.rotation() * glam::Vec3::Y;
                        let dv = (car.linvel() - before.linvel()).dot(forward);
                        self.accel
                            .insert(*id, dv * TICK_HZ as f32 / (tick - t) as f32);
                    }
                    self.latest.insert(*id, *car);
                    if let Some(line) = &self.line {
                        let at = car.position().to_world();
                        let p = self
                            .progress
                            .entry(*id)
                            .or_insert_with(|| Progress::new(self.go));
                        if p.counter.is_none() {
                            // A second after Go the field has left the grid: a counter
                            // started now never sees the start line from behind.
                            p.late = tick > self.go + Tick::from(TICK_HZ);
                        }
                        p.counter
                            .get_or_insert_with(|| LapCounter::new(line, at))
                            .update(line, at);
                    }
                }
                // Inputs the server has applied need no resending; a late one means more lead.
                if let Some(applied) = last_input {
                    self.unacked.retain(|(t, _)| *t > applied);
                }
                let late = match last_input {
                    Some(applied) => applied + 2 < tick,
                    // None of ours applied yet, though some were for ticks the server has
                    // stepped: every one came too late (a link slower than the lead).
                    None => self.unacked.first().is_some_and(|(t, _)| *t + 2 < tick),
                };
                if late && self.phase != "results" {
                    self.lead = (self.lead + 1).min(MAX_LEAD);
                }
                let Some(mine) = self.you else {
                    return Ok(());
                };
                let Some(car) = decoded
                    .cars
                    .iter()
                    .find(|(id, _)| *id == mine)
                    .map(|(_, c)| *c)
                else {
                    return Ok(());
                };
                let others = self.others_near(&decoded.cars, mine, &car)?;
                if let (Some(world), Some(me)) = (self.world.as_mut(), self.me) {
                    if world.tick() > tick && !self.awaiting_sync {
                        let before = world.world_position(me);
                        if let Correction::Moved(d) = self
                            .prediction
                            .reconcile_among(world, me, reference, tick, &car, &others)
                        {
                            self.corrections += 1;
                            self.worst = self.worst.max(d);
                        }
                        // Whatever moved the car (a correction, or the others' new places
                        // replayed): drawn where it was, eased over to where it is now.
                        let jump = match (before, world.world_position(me)) {
                            (Some(a), Some(b)) => a - b,
                            _ => DVec3::ZERO,
                        };
                        if jump != DVec3::ZERO {
                            let eased =
                                jump + smoothing_at(self.smoothing, self.smoothed_at, now_ms);
                            self.smoothing = if eased.length() <= SMOOTH_LIMIT {
                                eased
                            } else {
                                DVec3::ZERO
                            };
                            self.smoothed_at = now_ms;
                        }
                    } else if let Some(mut state) = world.car_state(me) {
                        // Snapshots arriving together after a resync (no frame predicted in
                        // between) each take the newer car; one resync all the same.
                        if self.synced_at != Some(world.tick()) {
                            self.resyncs += 1;
                        }
                        self.synced_at = Some(tick);
                        self.awaiting_sync = false;
                        self.smoothing = DVec3::ZERO;
                        // The prediction fell behind the server (a stalled page): take the
                        // server's cars and go on from its tick.
                        car.apply_to(&mut state);
                        world.set_car_state(me, &state);
                        for other in &others {
                            world.set_car_state(other.id, &other.state);
                            world.set_input(other.id, other.input);
                        }
                        world.set_tick(tick);
                        self.prediction = Prediction::default();
                        self.unacked.clear();
                    }
                }
            }
            ServerMessage::Lap { id, lap, time, .. } => {
                self.laps.insert(id, lap);
                let p = self
                    .progress
                    .entry(id)
                    .or_insert_with(|| Progress::new(self.go));
                p.lap_started += time;
                p.best = Some(p.best.map_or(time, |b| b.min(time)));
            }
            ServerMessage::Finished { id, place, .. } => {
                self.progress
                    .entry(id)
                    .or_insert_with(|| Progress::new(self.go))
                    .finished = Some(place);
            }
            ServerMessage::CarRemoved { id } => {
                if let (Some(e), Some(world)) = (self.others.remove(&id), self.world.as_mut()) {
                    world.remove_car(e);
                }
                self.grid.retain(|&c| c != id);
                self.buffers.remove(&id);
                self.latest.remove(&id);
            }
            ServerMessage::Results(results) => {
                self.results = results;
                self.phase = "results";
                self.world = None;
                self.others.clear();
                self.ready_sent = false;
                self.wrong_way.clear();
            }
        }
        Ok(())
    }

    /// The other cars within [`PREDICT_OTHERS_WITHIN`] of this player's car `own` in a
    /// snapshot's `cars`, put into the prediction's world (spawned there the first time;
    /// those gone farther are taken out), each with its server state and the input it is
    /// driven on with: its steering as the snapshot has it, and pedals guessed from how it
    /// has been speeding up or slowing down ([`guess_pedals`]).
    fn others_near(
        &mut self,
        cars: &[(u32, CarSnapshot)],
        mine: u32,
        own: &CarSnapshot,
    ) -> Result<Vec<Other>, String> {
        let at = own.position().to_world();
        let near: Vec<(u32, CarSnapshot, String)> = cars
            .iter()
            .filter(|(id, car)| {
                self.predict_others
                    && *id != mine
                    && car.position().to_world().distance(at) <= PREDICT_OTHERS_WITHIN
            })
            .map(|(id, car)| (*id, *car, self.car_of(*id).unwrap_or("p917").to_string()))
            .collect();
        let Some(world) = self.world.as_mut() else {
            return Ok(Vec::new());
        };
        let mut others = Vec::with_capacity(near.len());
        for (id, car, blueprint) in near {
            let entity = match self.others.get(&id) {
                Some(&e) => e,
                None => {
                    if !self.assemblies.contains_key(&blueprint) {
                        let assembly = sim_core::blueprint::builtin_car(&blueprint)?;
                        self.assemblies.insert(blueprint.clone(), assembly);
                    }
                    let slot = sim_core::track::StartSlot {
                        position: car.position().to_world(),
                        heading: crate::game::heading(car.rotation()),
                    };
                    let e = world.spawn(&self.assemblies[&blueprint], Spawn::on_slot(&slot, 0.0));
                    self.others.insert(id, e);
                    e
                }
            };
            let (Some(mut state), Some(vehicle)) = (world.car_state(entity), world.vehicle(entity))
            else {
                continue;
            };
            car.apply_to(&mut state);
            let lock = vehicle
                .wheels
                .iter()
                .map(|w| w.suspension.max_steer)
                .fold(0.0f32, f32::max);
            let steering = if lock > 0.0 {
                (car.steer() / lock).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            let (throttle, brake) = guess_pedals(self.accel.get(&id).copied().unwrap_or(0.0));
            others.push(Other {
                id: entity,
                state,
                input: DriverInput {
                    steering,
                    throttle,
                    brake,
                    ..DriverInput::default()
                },
            });
        }
        // Cars gone out of reach leave the world.
        let kept: BTreeSet<EntityId> = others.iter().map(|o| o.id).collect();
        self.others.retain(|_, e| {
            let keep = kept.contains(e);
            if !keep {
                world.remove_car(*e);
            }
            keep
        });
        Ok(others)
    }

    /// Whether the prediction puts the other cars near this player's into its world (on by
    /// default; off only to measure what it gives).
    pub fn set_predict_others(&mut self, on: bool) {
        self.predict_others = on;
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
        if self.reconnecting || self.awaiting_sync {
            return false;
        }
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
            let applied = sim_core::race::start_gate(self.go, tick, f.to_input());
            self.prediction.record(tick, applied);
            world.set_input(me, applied);
            world.step();
            self.prediction.record_state(world, me);
            let v = world.body_frame(me).map_or(glam::Vec3::ZERO, |f| f.linvel);
            self.impact = crate::game::knock(self.impact, (v - self.last_velocity).length());
            self.last_velocity = v;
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
                    let eased = smoothing_at(self.smoothing, self.smoothed_at, now_ms);
                    return Some((
                        id,
                        Pose {
                            position: WorldPosition::from_world(world.world_position(me)? + eased),
                            rotation: frame.rotation,
                        },
                    ));
                }
                Some((id, self.buffers.get(&id)?.sample(at)?))
            })
            .collect()
    }

    /// Car `id`'s wheels to draw with its body at `pose`, `vehicle` being its blueprint's
    /// and `spin` its wheels' spin angle, rad: the player's own car as predicted; another
    /// car with the snapshots' steering on its steered wheels and each wheel's travel where
    /// the ground under it puts it.
    pub fn wheels(&self, id: u32, pose: &Pose, vehicle: &Vehicle, spin: f32) -> Vec<WheelPose> {
        if Some(id) == self.you
            && let (Some(world), Some(me)) = (self.world.as_ref(), self.me)
            && let Some(own) = world.vehicle(me)
        {
            return wheel_poses(own);
        }
        let steer = self.latest.get(&id).map_or(0.0, CarSnapshot::steer);
        let lengths = self
            .ground
            .as_ref()
            .map(|g| g.wheel_lengths_at(vehicle, pose.position, pose.rotation));
        vehicle
            .wheels
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let s = &w.suspension;
                let length = lengths
                    .as_ref()
                    .and_then(|l| l.get(k).copied())
                    .unwrap_or(s.spring_length * 0.8);
                // The snapshot's angle is the steered wheels' (toe included).
                let steer = if s.max_steer > 0.0 { steer } else { s.toe };
                wheel_pose(vehicle, k, length, steer, spin)
            })
            .collect()
    }

    /// The prediction's world and this player's car in it (for a driver that reads it: an
    /// autopilot, a test), once racing.
    pub fn prediction(&self) -> Option<(&World, EntityId)> {
        Some((self.world.as_ref()?, self.me?))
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
                let pose = poses.get(&id).copied().unwrap_or_else(|| snap.pose());
                let own = (Some(id) == self.you)
                    .then(|| self.world.as_ref()?.vehicle(self.me?))
                    .flatten();
                Some(OnlineCar {
                    id,
                    name: self.name_of(id),
                    speed_kmh: snap.linvel().length() * 3.6,
                    rpm: snap.rpm(),
                    gear: snap.gear,
                    lap: self.laps.get(&id).copied().unwrap_or(0),
                    rank: 0,
                    position: pose.position.to_world().to_array(),
                    steer: snap.steer(),
                    heading: crate::game::heading(pose.rotation),
                    slip: own.map_or(0.0, crate::game::slip),
                    impact: if own.is_some() { self.impact } else { 0.0 },
                })
            })
            .collect();
        // Finishers by place, then the rest by distance covered (a car not yet seen last).
        let key = |id: u32| match self.progress.get(&id) {
            Some(Progress {
                finished: Some(place),
                ..
            }) => (0, f64::from(*place)),
            Some(Progress {
                counter: Some(counter),
                late,
                ..
            }) => {
                let distance = match (late, &self.line) {
                    (true, Some(line)) => {
                        f64::from(self.laps.get(&id).copied().unwrap_or(0)) * line.length()
                            + counter.projection().s
                    }
                    _ => counter.distance(),
                };
                (1, -distance)
            }
            _ => (2, 0.0),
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
        let wrong_way = player.is_some_and(|k| self.wrong_way.contains(&cars[k].id));
        let seconds = |t: Tick| t as f64 / f64::from(TICK_HZ);
        let results = self
            .results
            .iter()
            .map(|r| ResultLine {
                place: r.place,
                name: self.name_of(r.id),
                finished: r.finished,
                laps: r.laps,
                total_s: r.total.map(seconds),
                best_lap_s: r.best.map(seconds),
            })
            .collect();
        OnlineState {
            mode: "online",
            phase: self.phase,
            reconnecting: self.reconnecting,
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
            wrong_way,
            results,
        }
    }

    /// Car `id`'s name: the one it raced under, even after its driver left.
    fn name_of(&self, id: u32) -> String {
        self.names
            .get(&id)
            .cloned()
            .unwrap_or_else(|| format!("Car {id}"))
    }
}

/// Another car's pedals (throttle, brake, 0..1) as guessed from its acceleration along its
/// heading, m/s²: speeding up, flat out (a racing driver's foot is mostly down); slowing
/// harder than drag and engine braking do (2 m/s²), braking in proportion, full at 12 m/s²
/// (1.2 g); in between, a part throttle that holds its speed.
pub fn guess_pedals(accel: f32) -> (f32, f32) {
    if accel > 0.5 {
        (1.0, 0.0)
    } else if accel < -2.0 {
        (0.0, (-accel / 12.0).min(1.0))
    } else {
        (0.3, 0.0)
    }
}

/// What is left at page time `now_ms` of a correction offset `offset` eased from page time
/// `at` ms on: it fades at [`SMOOTH_RATE`].
fn smoothing_at(offset: DVec3, at: f64, now_ms: f64) -> DVec3 {
    offset * (-SMOOTH_RATE * ((now_ms - at).max(0.0) / 1000.0)).exp()
}

/// What a notice means, for a person.
pub fn notice_text(n: &Notice) -> String {
    match n {
        Notice::WatchingUntilRaceEnds => {
            "A race is running: you watch it, and drive in the next one.".into()
        }
        Notice::Renamed { name } => format!("You race as \u{201c}{name}\u{201d}."),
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
        Refusal::Limit(why) => format!("The server says no: {why}."),
        // The details are for developers (the console); a player needs to know it is not
        // their doing and what to do.
        Refusal::Protocol(_) => {
            "The game and the server got out of step; if something looks wrong, reload the page."
                .into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::protocol::encode_server;
    use sim_core::snapshot::SnapshotCars;

    fn ring() -> Track {
        sim_core::track::builtin_track("ring").unwrap()
    }

    fn give(o: &mut Online, m: ServerMessage, now_ms: f64) {
        o.receive(&encode_server(&m).unwrap(), now_ms).unwrap();
    }

    /// The cars `grid` standing on their start slots, as the snapshot after `tick`.
    fn standing(track: &Track, grid: &[u32], seq: u32, tick: Tick) -> ServerMessage {
        standing_off(track, grid, seq, tick, DVec3::ZERO)
    }

    /// As [`standing`], the first car `off` from its slot.
    fn standing_off(
        track: &Track,
        grid: &[u32],
        seq: u32,
        tick: Tick,
        off: DVec3,
    ) -> ServerMessage {
        let assembly = sim_core::blueprint::builtin_car("p917").unwrap();
        let mut world = World::on_track(track).unwrap();
        let cars = grid
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let mut slot = track.start_slots[k];
                if k == 0 {
                    slot.position += off;
                }
                let e = world.spawn(&assembly, Spawn::on_slot(&slot, 0.0));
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
        let mut o = Online::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCDE".into(),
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
        let mut o = Online::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCDE".into(),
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

    /// A client in room ABCDE as car 1 (Ada, host) with Bob as car 2, counting down from
    /// tick 0 to Go at 360, the ring loaded.
    fn on_the_grid(track: &Track) -> Online {
        let mut o = Online::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(&mut o, lobby(&[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        o
    }

    fn lobby(players: &[(u32, &str)], you: Option<u32>) -> ServerMessage {
        ServerMessage::Lobby {
            code: "ABCDE".into(),
            track: "ring".into(),
            laps: 1,
            players: players
                .iter()
                .map(|&(id, name)| LobbyPlayer {
                    id,
                    name: name.into(),
                    car: "p917".into(),
                    ready: true,
                    host: id == 1,
                    bot: false,
                })
                .collect(),
            you,
        }
    }

    /// The server's welcome with session token `session`.
    fn welcome(session: u64) -> ServerMessage {
        ServerMessage::Welcome {
            version: PROTOCOL_VERSION,
            client: 5,
            session,
            tick_hz: 120,
            snapshot_hz: 60,
        }
    }

    /// The messages `o` queued, decoded.
    fn sent(o: &mut Online) -> Vec<ClientMessage> {
        o.take_outgoing()
            .iter()
            .filter_map(|f| {
                use sim_core::protocol::ConnectionPhase::*;
                // Whatever phase admits it: the test checks what, not when.
                [Connected, Lobby, Player, Racing]
                    .into_iter()
                    .find_map(|p| sim_core::protocol::decode_client(f, p).ok())
            })
            .collect()
    }

    fn drawn(o: &Online, now_ms: f64) -> DVec3 {
        let you = o.you().unwrap();
        let (_, pose) = o
            .poses(now_ms)
            .into_iter()
            .find(|(id, _)| *id == you)
            .unwrap();
        pose.position.to_world()
    }

    #[test]
    fn a_correction_is_eased_out_of_the_picture_at_its_rate() {
        // Regression: the smoothing never decayed, so a car corrected by a few decimetres was
        // drawn that far off its place for good.
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, DriverInput::default()));
        let before = drawn(&o, 0.0);
        // The server has Ada's car 0.5 m to the side of where she predicted it, at tick 3.
        let off = DVec3::new(0.5, 0.0, 0.0);
        give(&mut o, standing_off(&track, &[1, 2], 1, 3, off), 0.0);
        let s = o.state(0.0);
        assert_eq!(s.corrections, 1);
        assert!(
            (s.worst_correction_m - 0.5).abs() < 0.05,
            "{}",
            s.worst_correction_m
        );
        // Drawn where it was at first, then eased over: after t s, exp(-10 t) of the jump is
        // left: 37 % at 0.1 s, under 1 % at 0.5 s.
        assert!((drawn(&o, 0.0) - before).length() < 0.01);
        let simulated = o
            .world
            .as_ref()
            .unwrap()
            .world_position(o.me.unwrap())
            .unwrap();
        let left = |t_ms: f64| (drawn(&o, t_ms) - simulated).length();
        assert!(
            (left(100.0) - 0.5 * (-1.0f64).exp()).abs() < 0.02,
            "{}",
            left(100.0)
        );
        assert!(left(500.0) < 0.005, "{}", left(500.0));
    }

    #[test]
    fn a_correction_too_far_to_ease_snaps() {
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, DriverInput::default()));
        give(
            &mut o,
            standing_off(&track, &[1, 2], 1, 3, DVec3::new(3.0, 0.0, 0.0)),
            0.0,
        );
        let simulated = o
            .world
            .as_ref()
            .unwrap()
            .world_position(o.me.unwrap())
            .unwrap();
        assert!((drawn(&o, 0.0) - simulated).length() < 1e-9);
    }

    #[test]
    fn names_stay_with_the_cars_after_their_drivers_leave() {
        // Regression: once Bob left, his car was "Car 2" on the others' screens and in the
        // results.
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, lobby(&[(1, "Ada")], Some(1)), 0.0);
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        let names: Vec<String> = o.state(0.0).cars.iter().map(|c| c.name.clone()).collect();
        assert_eq!(names, ["Ada", "Bob"]);
        let entry = |id, place| ResultEntry {
            id,
            place,
            finished: true,
            laps: 1,
            total: Some(6000 + u64::from(place)),
            best: Some(6000 + u64::from(place)),
        };
        give(
            &mut o,
            ServerMessage::Results(vec![entry(2, 1), entry(1, 2)]),
            0.0,
        );
        let s = o.state(0.0);
        let results: Vec<(&str, u32)> = s
            .results
            .iter()
            .map(|r| (r.name.as_str(), r.place))
            .collect();
        assert_eq!(results, [("Bob", 1), ("Ada", 2)]);
        assert!((s.results[0].total_s.unwrap() - 6001.0 / 120.0).abs() < 1e-9);
    }

    #[test]
    fn a_snapshot_crossing_the_results_is_not_acknowledged() {
        // Regression: "Ack is not allowed while Player" after going back to the lobby: the
        // client acked a snapshot that arrived after the results.
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .any(|m| matches!(m, ClientMessage::Ack { snapshot: 1 }))
        );
        give(&mut o, ServerMessage::Results(Vec::new()), 0.0);
        give(&mut o, standing(&track, &[1, 2], 2, 101), 0.0);
        assert!(sent(&mut o).is_empty());
        assert!(
            !o.step(10.0, DriverInput::default()),
            "no inputs after the race"
        );
    }

    #[test]
    fn a_wrong_way_warning_reaches_the_followed_car_only() {
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, standing(&track, &[1, 2], 1, 400), 0.0);
        give(&mut o, ServerMessage::WrongWay { id: 2, on: true }, 0.0);
        assert!(!o.state(0.0).wrong_way, "Bob's warning is Bob's");
        give(&mut o, ServerMessage::WrongWay { id: 1, on: true }, 0.0);
        assert!(o.state(0.0).wrong_way);
        give(&mut o, ServerMessage::WrongWay { id: 1, on: false }, 0.0);
        assert!(!o.state(0.0).wrong_way);
    }

    #[test]
    fn refusals_are_said_in_words_a_player_understands() {
        let text = refusal_text(&Refusal::Protocol("Ack is not allowed while Player".into()));
        assert!(!text.contains("Ack") && !text.contains("Player"), "{text}");
        assert!(text.contains("reload"), "{text}");
    }

    #[test]
    fn a_player_back_in_a_running_race_takes_the_servers_car_and_is_not_made_ready() {
        // Regression: a reload mid-race sent Ready ("Ready is not allowed while Racing") and
        // drove a new car from the grid.
        let track = ring();
        let mut o = Online::with_session("Ada", "p917", Want::Join("ABCDE".into()), Some(77));
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::Hello {
                session: Some(77),
                ..
            }]
        ));
        give(&mut o, welcome(77), 0.0);
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::JoinRoom { .. }]
        ));
        // The server catches it up first (the race went at 360; it is at 2000), then the
        // lobby; the track arrives after.
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 2000,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        // Her first lap took 1200 ticks (10 s): heard before any snapshot.
        give(
            &mut o,
            ServerMessage::Lap {
                id: 1,
                lap: 1,
                time: 1200,
                best: true,
            },
            0.0,
        );
        give(&mut o, lobby(&[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .all(|m| !matches!(m, ClientMessage::Ready { .. }))
        );
        o.set_track(track.clone()).unwrap();
        // No prediction from the grid slot: it waits for the server's car.
        assert!(!o.step(0.0, DriverInput::default()));
        let off = DVec3::new(0.0, 30.0, 0.0);
        give(&mut o, standing_off(&track, &[1, 2], 1, 2001, off), 0.0);
        let s = o.state(0.0);
        assert_eq!((s.phase, s.resyncs, s.corrections), ("racing", 1, 0));
        // The lap heard before any snapshot counts: best 10 s, the second lap from 1560.
        assert_eq!(s.best_lap_s, Some(10.0));
        assert!(
            (s.lap_time_s - (2001.0 - 1560.0) / 120.0).abs() < 1e-9,
            "{}",
            s.lap_time_s
        );
        assert_eq!(s.cars[0].lap, 1);
        let slot = track.start_slots[0].position;
        assert!(
            (drawn(&o, 0.0) - (slot + off)).length() < 0.5,
            "{:?}",
            drawn(&o, 0.0)
        );
        assert!(o.step(10.0, DriverInput::default()));
    }

    #[test]
    fn a_dropped_socket_rejoins_the_same_room_with_the_session() {
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, welcome(99), 0.0);
        o.take_outgoing();
        o.disconnected();
        assert!(o.state(0.0).reconnecting);
        assert!(
            !o.step(100.0, DriverInput::default()),
            "nothing to send into a closed socket"
        );
        o.reconnected();
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::Hello {
                session: Some(99),
                ..
            }]
        ));
        give(&mut o, welcome(99), 0.0);
        assert!(!o.state(0.0).reconnecting);
        assert_eq!(
            sent(&mut o),
            [ClientMessage::JoinRoom {
                code: "ABCDE".into(),
                car: "p917".into()
            }]
        );
    }

    #[test]
    fn inputs_that_never_arrive_in_time_grow_the_lead() {
        // Regression: over a link slower than the first lead no input was ever applied, the
        // snapshots said `last_input: None`, and the lead stayed put: the server's car stood
        // while the prediction drove (318 corrections a minute, 0 km/h, over 50 ms each way).
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, DriverInput::default()));
        let first = o.lead();
        // The server is 20 ticks on and has applied nothing of ours; the prediction starts
        // again from there, and still nothing arrives in time.
        give(&mut o, standing(&track, &[1, 2], 1, 20), 0.0);
        assert_eq!(o.lead(), first + 1);
        assert!(o.step(0.0, DriverInput::default()));
        give(&mut o, standing(&track, &[1, 2], 2, 30), 0.0);
        assert_eq!(o.lead(), first + 2, "one more a late snapshot");
    }

    #[test]
    fn another_cars_wheels_steer_as_the_snapshot_says_and_stand_on_the_ground() {
        // Regression: online cars' wheels never steered and sat at a fixed height.
        let track = ring();
        let mut o = on_the_grid(&track);
        // Bob's car, as the server sends it: standing on its slot, front wheels at 0.15 rad.
        let assembly = sim_core::blueprint::builtin_car("p917").unwrap();
        let mut world = World::on_track(&track).unwrap();
        let e = world.spawn(&assembly, Spawn::on_slot(&track.start_slots[1], 0.0));
        world.set_input(
            e,
            DriverInput {
                steering: 0.5,
                brake: 1.0,
                ..Default::default()
            },
        );
        for _ in 0..120 {
            world.step();
        }
        let settled: Vec<f32> = world
            .vehicle(e)
            .unwrap()
            .state
            .wheels
            .iter()
            .map(|w| w.length)
            .collect();
        let steered = world.vehicle(e).unwrap().state.wheels[0].steer;
        let cars = SnapshotCars {
            tick: 120,
            cars: vec![
                (
                    1,
                    CarSnapshot::of(IVec3::ZERO, &{
                        let mut w = World::on_track(&track).unwrap();
                        let a = w.spawn(&assembly, Spawn::on_slot(&track.start_slots[0], 0.0));
                        w.car_state(a).unwrap()
                    }),
                ),
                (
                    2,
                    CarSnapshot::of(IVec3::ZERO, &world.car_state(e).unwrap()),
                ),
            ],
        };
        give(
            &mut o,
            ServerMessage::Snapshot {
                seq: 1,
                tick: 120,
                baseline: None,
                reference: [0; 3],
                last_input: None,
                cars: cars.encode(IVec3::ZERO, None),
            },
            0.0,
        );
        let vehicle = world.vehicle(e).unwrap();
        let pose = o.latest[&2].pose();
        let wheels = o.wheels(2, &pose, vehicle, 1.0);
        assert_eq!(wheels.len(), 4);
        for (k, (w, length)) in wheels.iter().zip(&settled).enumerate() {
            let s = &vehicle.wheels[k].suspension;
            // Where the ground under it puts it, not at a fixed height: the simulated travel
            // less the tyre's squash, which the ray cannot see (the seed's tyre: 2.0e5 N/m
            // vertically under about 2.5 kN, 1.2 cm), and the snapshot's 4 mm quanta.
            let drawn = (w.hub - s.mount).dot(s.axis);
            assert!(
                (drawn - length).abs() < 0.02,
                "wheel {k}: {drawn} vs {length}"
            );
            if s.max_steer > 0.0 {
                assert!(
                    (w.steer - steered).abs() < 0.01,
                    "wheel {k}: {} vs {steered}",
                    w.steer
                );
            } else {
                assert!((w.steer - s.toe).abs() < 1e-6);
            }
            assert_eq!(w.spin, 1.0);
        }
        assert!(steered > 0.05, "the front wheels steer: {steered}");
    }
}
