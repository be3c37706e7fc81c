//! The network client: the protocol state machine that the browser's page, `hempster bot`
//! and the load test each run against `hempster serve`, independent of the socket (the
//! caller moves bytes both ways: [`NetClient::receive`] and [`NetClient::take_outgoing`]),
//! so it is tested natively against a real server.
//!
//! It says hello, creates, joins or watches a room, says when the room's track is loaded,
//! follows the lobby (its settings, players and chat), the server's clock and the race (laps, places, ranks), and sends the inputs
//! of [`NetClient::step`] stamped [`NetClient::lead`] ticks ahead of its estimate of the
//! server's clock, resending those not yet applied. Given the track
//! ([`NetClient::set_track`]) it also predicts the player's own car with sim-core from
//! those inputs, reconciles it with every snapshot ([`Prediction::reconcile_among`]) and
//! eases the corrections out of the picture; every car's poses go into an interpolation
//! buffer to draw the others [`INTERPOLATION_DELAY`] behind the newest snapshot. A client
//! without the track (a bot) stamps and sends its inputs the same way, predicting nothing.
//! What a person reads of it (the HUD, words for a refusal) is the page's.

use crate::ids::EntityId;
use crate::input::{DriverInput, TickInput};
use crate::interpolation::InterpolationBuffer;
use crate::prediction::{Correction, Other, Prediction};
use crate::progress::{DriveLine, LapCounter};
use crate::protocol::{
    CHAT_HISTORY, ClientMessage, InputFrame, LobbyPlayer, MAX_INPUTS_PER_MESSAGE, Notice,
    PROTOCOL_VERSION, Refusal, ResultRow, ServerMessage, decode_server, encode_client,
};
use crate::race::gaps::{Gap, Gaps};
use crate::snapshot::{CLIENT_HISTORY, CarSnapshot, Pose, SnapshotHistory};
use crate::tick::{TICK_HZ, Tick};
use crate::track::Track;
use crate::world::{Spawn, World};
use crate::world_space::WorldPosition;
use glam::{DVec3, IVec3};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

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

/// Beyond its last slot the grid's stretch behind the start line reaches this much
/// farther, m (a car pulled up behind its slot).
pub const GRID_MARGIN_M: f64 = 10.0;

/// Where the client is with the server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClientPhase {
    /// Saying hello, or asking for its room.
    Connecting,
    Lobby,
    Countdown,
    Racing,
    /// The race's results have come; the room is back in its lobby.
    Results,
    /// Refused, or the connection closed for good ([`NetClient::message`] says why).
    Refused,
}

impl ClientPhase {
    /// `connecting`, `lobby`, `countdown`, `racing`, `results` or `refused`.
    pub fn as_str(self) -> &'static str {
        match self {
            ClientPhase::Connecting => "connecting",
            ClientPhase::Lobby => "lobby",
            ClientPhase::Countdown => "countdown",
            ClientPhase::Racing => "racing",
            ClientPhase::Results => "results",
            ClientPhase::Refused => "refused",
        }
    }

    /// A race is on (counting down or racing).
    pub fn in_race(self) -> bool {
        matches!(self, ClientPhase::Countdown | ClientPhase::Racing)
    }
}

/// What happened to the client, in the words of the protocol (the page puts them in words
/// for a person: [`NetClient::message`] keeps the latest).
#[derive(Clone, Debug, PartialEq)]
pub enum Told {
    Refused(Refusal),
    Notice(Notice),
    /// The connection closed: the server's reason (empty: it went away).
    Closed(String),
}

/// What the client has received, for a load test's and a bot's report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Frames received, and their bytes (WebSocket payloads).
    pub frames: u64,
    pub bytes: u64,
    pub snapshots: u64,
    /// Of those: their bytes, how many were deltas against a baseline, and how many named
    /// a baseline this client no longer had (the server goes absolute after).
    pub snapshot_bytes: u64,
    pub deltas: u64,
    pub undecoded: u64,
    /// Input messages queued.
    pub inputs_sent: u64,
}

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
    /// Its last lap, ticks.
    last: Option<Tick>,
    finished: Option<u32>,
}

impl Progress {
    fn new(go: Tick) -> Progress {
        Progress {
            counter: None,
            late: false,
            lap_started: go,
            best: None,
            last: None,
            finished: None,
        }
    }
}

pub struct NetClient {
    name: String,
    car: String,
    want: Want,
    phase: ClientPhase,
    outgoing: Vec<Vec<u8>>,
    message: Option<Told>,
    room: Option<String>,
    track_name: Option<String>,
    players: Vec<LobbyPlayer>,
    you: Option<u32>,
    /// The room's player limit and whether its start waits for tracks to load.
    max_players: u8,
    starting: bool,
    /// The track given to [`NetClient::set_track`] (by the lobby's name for it), and the
    /// one the server was told is loaded.
    loaded_track: Option<String>,
    loaded_sent: Option<String>,
    /// The room's chat, oldest first: (from, text).
    chat: VecDeque<(String, String)>,
    /// The driver aids this player chose ([`NetClient::set_aids`]), and whether the server
    /// of this connection has heard them.
    aids: Option<crate::aids::Aids>,
    aids_sent: bool,
    /// The paint this player chose ([`NetClient::set_car`]), and whether the server of this
    /// connection has heard the choice.
    paint: Option<[u8; 3]>,
    car_sent: bool,
    grid: Vec<u32>,
    go: Tick,
    history: SnapshotHistory,
    buffers: BTreeMap<u32, InterpolationBuffer>,
    latest: BTreeMap<u32, CarSnapshot>,
    laps: BTreeMap<u32, u32>,
    race_laps: u32,
    line: Option<DriveLine>,
    /// How far behind the start line the track's grid reaches along its drive line, m (a
    /// margin included).
    grid_reach: f64,
    progress: BTreeMap<u32, Progress>,
    /// The gaps between the cars, from their distances as this client follows them.
    gaps: Gaps,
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
    /// Not predicting: the tick after the newest input stamped.
    stamped_to: Tick,
    stats: ClientStats,
    corrections: u32,
    worst: f64,
    resyncs: u32,
    results: Vec<ResultRow<u32>>,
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
    /// The moments marked in this race, as the server confirmed them: (tick, car id,
    /// author, note).
    markers: Vec<(Tick, u32, String, String)>,
    /// Other cars in the prediction's world: car id -> its entity there.
    others: BTreeMap<u32, EntityId>,
    predict_others: bool,
    /// Blueprints of the cars spawned there, parsed once.
    assemblies: BTreeMap<String, crate::blueprint::Assembly>,
    /// Each car's acceleration along its heading between its last two snapshots, m/s².
    accel: BTreeMap<u32, f32>,
}

impl NetClient {
    /// A client named `name` driving `car` that wants `want`; its hello is queued.
    pub fn new(name: &str, car: &str, want: Want) -> NetClient {
        NetClient::with_session(name, car, want, None)
    }

    /// As [`NetClient::new`], with the session token of an earlier connection (a reload), to
    /// take its car back.
    pub fn with_session(name: &str, car: &str, want: Want, session: Option<u64>) -> NetClient {
        let mut o = NetClient {
            name: name.to_string(),
            car: car.to_string(),
            want,
            phase: ClientPhase::Connecting,
            outgoing: Vec::new(),
            message: None,
            room: None,
            track_name: None,
            players: Vec::new(),
            you: None,
            max_players: 0,
            starting: false,
            loaded_track: None,
            loaded_sent: None,
            chat: VecDeque::new(),
            aids: None,
            aids_sent: false,
            paint: None,
            car_sent: false,
            grid: Vec::new(),
            go: 0,
            history: SnapshotHistory::new(CLIENT_HISTORY),
            buffers: BTreeMap::new(),
            latest: BTreeMap::new(),
            laps: BTreeMap::new(),
            race_laps: 0,
            line: None,
            grid_reach: 0.0,
            progress: BTreeMap::new(),
            gaps: Gaps::default(),
            clock: None,
            track: None,
            ground: None,
            world: None,
            me: None,
            prediction: Prediction::default(),
            unacked: Vec::new(),
            lead: START_LEAD,
            stamped_to: 0,
            stats: ClientStats::default(),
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
            markers: Vec::new(),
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

    /// The socket dropped: nothing more is sent until [`NetClient::reconnected`]; the race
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
        self.aids_sent = false;
        self.car_sent = false;
        self.loaded_sent = None;
        self.hello();
    }

    /// This player's car (a built-in blueprint's name) and paint (sRGB) for the next race:
    /// the server hears it in the lobby (again after a reconnection).
    pub fn set_car(&mut self, car: &str, paint: [u8; 3]) {
        self.car = car.to_string();
        self.paint = Some(paint);
        self.car_sent = false;
        self.send_car();
    }

    fn send_car(&mut self) {
        if let Some(paint) = self.paint
            && !self.car_sent
            && self.you.is_some()
            && !self.phase.in_race()
        {
            self.car_sent = true;
            self.send(&ClientMessage::SetCar {
                car: self.car.clone(),
                paint,
            });
        }
    }

    /// This player's car drives with `aids`: the server hears it once in a room (again after
    /// a reconnection), and the prediction applies it at once.
    pub fn set_aids(&mut self, aids: crate::aids::Aids) {
        self.aids = Some(aids);
        self.aids_sent = false;
        self.send_aids();
        if let (Some(world), Some(me)) = (self.world.as_mut(), self.me) {
            world.set_aids(me, aids);
        }
    }

    fn send_aids(&mut self) {
        if let Some(aids) = self.aids
            && !self.aids_sent
            && self.you.is_some()
        {
            self.aids_sent = true;
            self.send(&ClientMessage::SetAids { aids });
        }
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
    /// names it, and again when the host changes it); the prediction needs it from the
    /// countdown on, and the server hears that it is loaded.
    pub fn set_track(&mut self, track: Track) -> Result<(), String> {
        self.loaded_track = self.track_name.clone();
        self.send_loaded();
        let line = DriveLine::new(track.drive_line.clone());
        self.grid_reach = GRID_MARGIN_M
            + track
                .start_slots
                .iter()
                .map(|slot| {
                    let s = line.project(slot.position).s;
                    if s > line.length() / 2.0 {
                        line.length() - s
                    } else {
                        0.0
                    }
                })
                .fold(0.0, f64::max);
        self.line = Some(line);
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
        if self.world.is_some() || !self.phase.in_race() {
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
        let assembly = crate::blueprint::builtin_car(self.car_of(me).unwrap_or(&self.car))?;
        let mut world = World::on_track(track)?;
        let id = world.spawn(&assembly, Spawn::on_slot(slot, 0.0));
        if let Some(aids) = self.aids {
            world.set_aids(id, aids);
        }
        let now = self.clock.map_or(self.go, |(tick, _)| tick);
        world.set_tick(now);
        self.awaiting_sync = now > self.go;
        self.world = Some(world);
        self.me = Some(id);
        Ok(())
    }

    /// A client that drives without predicting (a bot, which reads the track's drive line
    /// itself) has what it needs of the room's track: the server hears it as loaded.
    pub fn mark_loaded(&mut self) {
        self.loaded_track = self.track_name.clone();
        self.send_loaded();
    }

    fn send_loaded(&mut self) {
        if let Some(track) = self.loaded_track.clone()
            && self.you.is_some()
            && self.track_name.as_ref() == Some(&track)
            && self.loaded_sent.as_ref() != Some(&track)
        {
            self.loaded_sent = Some(track.clone());
            self.send(&ClientMessage::Loaded { track });
        }
    }

    /// The room's track, as the lobby names it.
    pub fn track_name(&self) -> Option<&str> {
        self.track_name.as_deref()
    }

    /// The room's track when it is not the one loaded (none yet, or the host changed it):
    /// the page fetches it and gives it to [`NetClient::set_track`].
    pub fn wanted_track(&self) -> Option<&str> {
        self.track_name
            .as_deref()
            .filter(|t| self.loaded_track.as_deref() != Some(*t))
    }

    /// The host starts the race: when every player has the track loaded, or at once when
    /// `force`d.
    pub fn start(&mut self, force: bool) {
        self.send(&ClientMessage::Start { force });
    }

    /// This player is (or is no longer) ready; the others see it in the lobby.
    pub fn set_ready(&mut self, ready: bool) {
        self.send(&ClientMessage::Ready { ready });
    }

    /// The host sets the next race's track, laps and player limit.
    pub fn set_room(&mut self, track: &str, laps: u8, max_players: u8) {
        self.send(&ClientMessage::SetRoom {
            track: track.to_string(),
            laps,
            max_players,
        });
    }

    /// The host removes player `id` from the room.
    pub fn remove(&mut self, id: u32) {
        self.send(&ClientMessage::Remove { id });
    }

    /// Says `text` in the room's chat (the server cleans it and tells everyone, this
    /// client too).
    pub fn say(&mut self, text: &str) {
        self.send(&ClientMessage::Chat {
            text: text.to_string(),
        });
    }

    /// The room's chat as heard, oldest first: (from, text).
    pub fn chat(&self) -> impl Iterator<Item = &(String, String)> {
        self.chat.iter()
    }

    /// The room's player limit.
    pub fn max_players(&self) -> u8 {
        self.max_players
    }

    /// The host has started, and the start waits for some players' tracks to load.
    pub fn starting(&self) -> bool {
        self.starting
    }

    /// The host asks for `count` of the server's autopilots in the room.
    pub fn set_bots(&mut self, count: u8) {
        self.send(&ClientMessage::SetBots { count });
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
        self.message = Some(Told::Closed(reason.to_string()));
        self.phase = ClientPhase::Refused;
    }

    /// Handles one frame from the server, received at page time `now_ms`.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) -> Result<(), String> {
        let message = decode_server(bytes).map_err(|e| e.to_string())?;
        self.stats.frames += 1;
        self.stats.bytes += bytes.len() as u64;
        if let ServerMessage::Snapshot { baseline, .. } = &message {
            self.stats.snapshots += 1;
            self.stats.snapshot_bytes += bytes.len() as u64;
            self.stats.deltas += u64::from(baseline.is_some());
        }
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
                self.message = Some(Told::Refused(r));
                if self.phase == ClientPhase::Connecting {
                    self.phase = ClientPhase::Refused;
                }
            }
            ServerMessage::Rooms(_) | ServerMessage::Pong { .. } => {}
            // Removed by the host: the room is gone for this client, as a refusal ends it.
            ServerMessage::Notice(Notice::Removed) => {
                self.message = Some(Told::Notice(Notice::Removed));
                self.phase = ClientPhase::Refused;
            }
            ServerMessage::Notice(notice) => self.message = Some(Told::Notice(notice)),
            ServerMessage::Chat { from, text } => {
                if self.chat.len() >= CHAT_HISTORY {
                    self.chat.pop_front();
                }
                self.chat.push_back((from, text));
            }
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
                max_players,
                starting,
            } => {
                self.race_laps = u32::from(laps);
                self.max_players = max_players;
                self.starting = starting;
                self.room = Some(code);
                // The host changed the track: the one loaded is not the room's any more, and
                // the server forgot who had loaded which (one changed back is said again).
                if self.track_name.as_ref().is_some_and(|t| *t != track) {
                    self.track = None;
                    self.line = None;
                    self.ground = None;
                    self.loaded_track = None;
                    self.loaded_sent = None;
                }
                self.track_name = Some(track);
                for p in &players {
                    self.names.insert(p.id, p.name.clone());
                }
                self.players = players;
                self.you = you;
                self.send_aids();
                self.send_car();
                self.send_loaded();
                if !self.phase.in_race() {
                    self.phase = ClientPhase::Lobby;
                }
                // Back in a running race (the countdown came first): predict again.
                self.prepare_prediction()?;
            }
            ServerMessage::Marked {
                tick,
                car,
                author,
                note,
            } => self.markers.push((tick, car, author, note)),
            ServerMessage::Countdown { now, go, grid } => {
                self.markers.clear();
                self.phase = ClientPhase::Countdown;
                self.grid = grid;
                self.go = go;
                self.history.clear();
                self.buffers.clear();
                self.latest.clear();
                self.laps.clear();
                self.progress.clear();
                self.gaps.clear();
                self.results.clear();
                self.unacked.clear();
                self.stamped_to = 0;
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
                if self.phase == ClientPhase::Countdown && tick >= self.go {
                    self.phase = ClientPhase::Racing;
                }
                let reference = IVec3::from_array(reference);
                let Some(decoded) = self
                    .history
                    .receive(seq, tick, baseline, reference, &cars, &self.grid)
                    .cloned()
                else {
                    // A baseline already forgotten: say nothing; the server goes absolute.
                    self.stats.undecoded += 1;
                    return Ok(());
                };
                // Acks belong to the race: one crossing the results would be out of turn.
                if self.phase.in_race() {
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
                        if tick >= self.go
                            && let Some(covered) = self.covered(*id)
                        {
                            self.gaps.record(*id, covered, tick);
                        }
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
                if late && self.phase != ClientPhase::Results {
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
                p.last = Some(time);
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
                self.phase = ClientPhase::Results;
                self.world = None;
                self.others.clear();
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
                        let assembly = crate::blueprint::builtin_car(&blueprint)?;
                        self.assemblies.insert(blueprint.clone(), assembly);
                    }
                    let slot = crate::track::StartSlot {
                        position: car.position().to_world(),
                        heading: crate::world_space::heading(car.rotation()),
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

    /// The server's tick as estimated at page time `now_ms` (fractional).
    pub fn server_tick(&self, now_ms: f64) -> f64 {
        self.clock.map_or(0.0, |(tick, at)| {
            tick as f64 + (now_ms - at).max(0.0) * f64::from(TICK_HZ) / 1000.0
        })
    }

    /// Stamps `input` for every tick from the last one stamped up to [`NetClient::lead`]
    /// ticks past the server's clock, predicting the player's car through them when the
    /// client has the track, and queues them with any the server has not applied yet.
    /// The first tick stamped takes `input`'s gear request ([`DriverInput::take_tick`]):
    /// when none was due, it is still there for the next call. Returns whether any was.
    pub fn step(&mut self, now_ms: f64, input: &mut impl TickInput) -> bool {
        if self.reconnecting || self.awaiting_sync || self.you.is_none() || !self.phase.in_race() {
            return false;
        }
        let Some((server, _)) = self.clock else {
            return false;
        };
        let target = self.server_tick(now_ms) as Tick + self.lead;
        let mut steps = 0;
        if let (Some(world), Some(me)) = (self.world.as_mut(), self.me) {
            while world.tick() < target && steps < MAX_STEPS {
                let tick = world.tick();
                let f = InputFrame::from_input(input.take_tick());
                let applied = crate::race::start_gate(self.go, tick, f.to_input());
                self.prediction.record(tick, applied);
                world.set_input(me, applied);
                world.step();
                self.prediction.record_state(world, me);
                let v = world.body_frame(me).map_or(glam::Vec3::ZERO, |f| f.linvel);
                self.impact = crate::vehicle::knock(self.impact, (v - self.last_velocity).length());
                self.last_velocity = v;
                self.unacked.push((tick, f));
                steps += 1;
            }
        } else {
            // Nothing predicted (no track): the ticks after the newest stamped, or from the
            // newest snapshot's on when those are gone by (the inputs kept contiguous).
            let mut tick = match self.unacked.last() {
                Some(&(t, _)) if t + 1 >= server => t + 1,
                _ => {
                    self.unacked.clear();
                    self.stamped_to.max(server)
                }
            };
            while tick < target && steps < MAX_STEPS {
                self.unacked
                    .push((tick, InputFrame::from_input(input.take_tick())));
                tick += 1;
                steps += 1;
            }
            self.stamped_to = tick;
        }
        // The newest inputs, as many as a message takes.
        if steps > 0 {
            let from = self.unacked.len().saturating_sub(MAX_INPUTS_PER_MESSAGE);
            let batch = &self.unacked[from..];
            // Contiguous from the first: gaps cannot happen (one entry a tick, in order).
            let first = batch[0].0;
            let frames = batch.iter().map(|(_, f)| *f).collect();
            self.send(&ClientMessage::Inputs { first, frames });
            self.stats.inputs_sent += 1;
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

    pub fn phase(&self) -> ClientPhase {
        self.phase
    }

    /// The latest refusal, notice or close.
    pub fn message(&self) -> Option<&Told> {
        self.message.as_ref()
    }

    /// The socket is gone and the caller is opening another (the phase is where it was).
    pub fn reconnecting(&self) -> bool {
        self.reconnecting
    }

    /// The lobby's players as it last listed them.
    pub fn players(&self) -> &[LobbyPlayer] {
        &self.players
    }

    /// This player hosts the room.
    pub fn is_host(&self) -> bool {
        self.you
            .is_some_and(|me| self.players.iter().any(|p| p.id == me && p.host))
    }

    /// The race's laps.
    pub fn race_laps(&self) -> u32 {
        self.race_laps
    }

    /// The tick of Go.
    pub fn go(&self) -> Tick {
        self.go
    }

    /// The tick the prediction has reached (0 predicting nothing).
    pub fn predicted_tick(&self) -> Tick {
        self.world.as_ref().map_or(0, World::tick)
    }

    /// Car `id` in the newest snapshot that had it.
    pub fn latest(&self, id: u32) -> Option<&CarSnapshot> {
        self.latest.get(&id)
    }

    /// Marks tick `tick` of the race with `note` about car `car` (kept in the race's
    /// replay); the server confirms it into [`NetClient::markers`].
    pub fn mark(&mut self, tick: Tick, car: u32, note: &str) {
        self.send(&ClientMessage::Mark {
            tick,
            car,
            note: note.to_string(),
        });
    }

    /// The moments marked in this race so far: (tick, car id, author, note).
    pub fn markers(&self) -> &[(Tick, u32, String, String)] {
        &self.markers
    }

    /// The track's drive line, once the track is set.
    pub fn line(&self) -> Option<&crate::progress::DriveLine> {
        self.line.as_ref()
    }

    /// Where car `id` is on its lap as this client follows it (None before a snapshot has
    /// shown it moving, or without the track).
    pub fn lap_point(&self, id: u32) -> Option<crate::telemetry::LapPoint> {
        let p = self.progress.get(&id)?;
        let counter = p.counter.as_ref()?;
        let line = self.line.as_ref()?;
        let laps = self.laps_done(id);
        let distance = if p.late {
            counter.projection().s
        } else {
            counter.distance() - f64::from(laps) * line.length()
        };
        Some(crate::telemetry::LapPoint {
            laps,
            distance: distance.max(0.0),
        })
    }

    /// The distance car `id` has covered as this client follows it, m: its counter's, or,
    /// for a counter started late, the server's laps and its place on the line.
    fn covered(&self, id: u32) -> Option<f64> {
        let p = self.progress.get(&id)?;
        let counter = p.counter.as_ref()?;
        Some(match (p.late, &self.line) {
            (true, Some(line)) => {
                let laps = self.laps_done(id);
                let s = counter.projection().s;
                // Not seen crossing the line, no lap done, on the stretch the grid stands
                // on: behind the line still (a car left on the grid), not nearly a lap on.
                // (A car in the last metres of its first lap as the counter starts is
                // ranked so until it crosses the line.)
                let behind = !counter.started() && laps == 0 && s > line.length() - self.grid_reach;
                f64::from(laps) * line.length() + if behind { s - line.length() } else { s }
            }
            _ => counter.distance(),
        })
    }

    /// How car `id` stands against `leader` (the standings tower's gap); None for the
    /// leader itself and a car not timed yet.
    pub fn gap(&self, id: u32, leader: u32) -> Option<Gap> {
        if id == leader {
            return None;
        }
        let lap_m = self.line.as_ref().map_or(0.0, |l| l.length());
        let (mine, theirs) = (self.covered(id)?, self.covered(leader)?);
        self.gaps.gap(mine, leader, theirs, lap_m, self.clock?.0)
    }

    /// Car `id`'s sector times so far ([`Gaps::sectors`]), from the distances the snapshots
    /// gave it.
    pub fn sectors(&self, id: u32) -> Vec<Vec<f64>> {
        let lap_m = self.line.as_ref().map_or(0.0, |l| l.length());
        match (self.covered(id), self.clock) {
            (Some(d), Some((now, _))) => self.gaps.sectors(id, lap_m, d, now),
            _ => vec![Vec::new()],
        }
    }

    /// Car `id`'s last lap, ticks, as the server announced it.
    pub fn last_lap(&self, id: u32) -> Option<Tick> {
        self.progress.get(&id).and_then(|p| p.last)
    }

    /// Car `id`'s laps done, as the server announced them.
    pub fn laps_done(&self, id: u32) -> u32 {
        self.laps.get(&id).copied().unwrap_or(0)
    }

    /// The cars of the grid that a snapshot has shown, in race order (the leader first):
    /// finishers by their place, then the rest by distance covered along the drive line
    /// (a car never seen moving last).
    pub fn race_order(&self) -> Vec<u32> {
        let key = |id: u32| match (self.progress.get(&id), self.covered(id)) {
            (
                Some(Progress {
                    finished: Some(place),
                    ..
                }),
                _,
            ) => (0, f64::from(*place)),
            (_, Some(distance)) => (1, -distance),
            _ => (2, 0.0),
        };
        let mut order: Vec<u32> = self
            .grid
            .iter()
            .copied()
            .filter(|id| self.latest.contains_key(id))
            .collect();
        order.sort_by(|a, b| {
            key(*a)
                .partial_cmp(&key(*b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        order
    }

    /// Car `id`'s lap in progress at page time `now_ms`, s (0 before Go, and once it has
    /// finished).
    pub fn lap_time_s(&self, id: u32, now_ms: f64) -> f64 {
        match (self.phase, self.progress.get(&id)) {
            (ClientPhase::Racing, Some(p)) if p.finished.is_none() => {
                ((self.server_tick(now_ms) - p.lap_started as f64) / f64::from(TICK_HZ)).max(0.0)
            }
            _ => 0.0,
        }
    }

    /// Car `id`'s best lap so far, ticks.
    pub fn best_lap(&self, id: u32) -> Option<Tick> {
        self.progress.get(&id).and_then(|p| p.best)
    }

    /// Car `id`'s place, once it has taken the flag.
    pub fn place(&self, id: u32) -> Option<u32> {
        self.progress.get(&id).and_then(|p| p.finished)
    }

    /// The race rules warn car `id` that it drives the wrong way.
    pub fn wrong_way(&self, id: u32) -> bool {
        self.wrong_way.contains(&id)
    }

    /// The classification of the last race.
    pub fn results(&self) -> &[ResultRow<u32>] {
        &self.results
    }

    /// Snapshots that corrected the prediction, and the largest move, m.
    pub fn corrections(&self) -> (u32, f64) {
        (self.corrections, self.worst)
    }

    /// Times the prediction fell behind the server and started again from its car.
    pub fn resyncs(&self) -> u32 {
        self.resyncs
    }

    /// The player's car's latest knock, m/s, fading (from the prediction).
    pub fn impact(&self) -> f32 {
        self.impact
    }

    /// What the client has received and sent.
    pub fn stats(&self) -> ClientStats {
        self.stats
    }

    /// The track alone (no cars), to stand other cars' wheels on; once the track is set.
    pub fn ground(&self) -> Option<&World> {
        self.ground.as_ref()
    }

    /// Car `id`'s blueprint, as the lobby names it.
    pub fn car_of(&self, id: u32) -> Option<&str> {
        self.players
            .iter()
            .find(|p| p.id == id)
            .map(|p| p.car.as_str())
    }

    /// Car `id`'s paint as the lobby gave it (sRGB).
    pub fn paint_of(&self, id: u32) -> Option<[u8; 3]> {
        self.players.iter().find(|p| p.id == id).map(|p| p.paint)
    }

    /// Car `id`'s name: the one it raced under, even after its driver left.
    pub fn name_of(&self, id: u32) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::fixtures::*;

    #[test]
    fn a_client_without_the_track_stamps_each_tick_once_a_lead_ahead_of_the_server() {
        let mut c = counting_down();
        let mut throttle = DriverInput {
            throttle: 1.0,
            shift: 1,
            ..Default::default()
        };
        // At the server's tick 0: the lead's ticks, the gear request with the first only.
        assert!(c.step(0.0, &mut throttle));
        assert_eq!(throttle.shift, 0, "taken");
        let sent = inputs(&mut c);
        assert_eq!(sent.len(), 1);
        let (first, frames) = &sent[0];
        assert_eq!((*first, frames.len()), (0, START_LEAD as usize));
        assert_eq!(
            frames.iter().map(|f| f.shift).collect::<Vec<_>>(),
            [1, 0, 0, 0, 0, 0]
        );
        // The same moment again: no tick due, nothing sent.
        assert!(!c.step(0.0, &mut throttle));
        assert!(inputs(&mut c).is_empty());
        // 25 ms on the server is at tick 3: ticks 6 to 8 are new, sent with those not yet
        // applied.
        assert!(c.step(25.0, &mut DriverInput::default()));
        let (first, frames) = inputs(&mut c).remove(0);
        assert_eq!((first, frames.len()), (0, 9));
        // The server has applied up to tick 5: those are not sent again.
        give(&mut c, standing(1, 4, Some(5)), 25.0);
        assert!(c.step(35.0, &mut DriverInput::default()));
        let (first, frames) = inputs(&mut c).remove(0);
        assert_eq!((first, frames.len()), (6, 5), "ticks 6 to 10");
        assert_eq!(c.stats().inputs_sent, 3);
    }

    #[test]
    fn a_client_whose_inputs_the_server_has_passed_stamps_from_its_clock_again() {
        let mut c = counting_down();
        assert!(c.step(0.0, &mut DriverInput::default()));
        inputs(&mut c);
        // A stalled caller: the server is at tick 100 and has applied none of them.
        give(&mut c, standing(1, 100, None), 1000.0);
        assert!(c.step(1000.0, &mut DriverInput::default()));
        let (first, frames) = inputs(&mut c).remove(0);
        assert_eq!(
            first, 100,
            "contiguous from the server's tick, the stale ones dropped"
        );
        assert_eq!(frames.len() as Tick, c.lead(), "{frames:?}");
    }

    #[test]
    fn a_players_aids_reach_the_server_once_in_a_room_again_after_a_reconnection_and_the_prediction_at_once()
     {
        use crate::aids::Aids;
        let aids_sent = |c: &mut NetClient| -> Vec<Aids> {
            sent(c)
                .into_iter()
                .filter_map(|m| match m {
                    ClientMessage::SetAids { aids } => Some(aids),
                    _ => None,
                })
                .collect()
        };
        let abs_only = Aids {
            abs: true,
            traction: false,
            automatic: true,
        };
        // Chosen before the room: sent when the lobby gives this player a car, once.
        let mut c = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        c.set_aids(abs_only);
        assert!(aids_sent(&mut c).is_empty());
        give(&mut c, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert_eq!(aids_sent(&mut c), [abs_only]);
        give(&mut c, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert!(aids_sent(&mut c).is_empty(), "said twice");
        // A new socket: said again to the server of that connection.
        c.reconnected();
        give(&mut c, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert_eq!(aids_sent(&mut c), [abs_only]);
        // In the race the predicted car has them from its spawn, and a change at once.
        let mut o = on_the_grid(&ring());
        o.set_aids(abs_only);
        assert!(o.step(0.0, &mut DriverInput::default()));
        let aids_of = |o: &NetClient| {
            o.prediction()
                .and_then(|(w, me)| w.vehicle(me))
                .map(|v| v.aids())
        };
        assert_eq!(aids_of(&o), Some(abs_only));
        o.set_aids(Aids::ALL);
        assert_eq!(aids_of(&o), Some(Aids::ALL));
        assert_eq!(aids_sent(&mut o), [abs_only, Aids::ALL]);
    }

    #[test]
    fn a_late_spectator_ranks_a_car_left_on_the_grid_behind_one_that_drove_off() {
        // Regression: watching from after Go, a car standing behind the start line ranked
        // first, its place on the line read as nearly a lap done.
        let track = ring();
        let mut o = NetClient::new("Cy", "p917", Want::Spectate("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(&mut o, lobby(1, &[(1, "Ada"), (2, "Bob")], None), 0.0);
        let countdown = ServerMessage::Countdown {
            now: 2000,
            go: 360,
            grid: vec![1, 2],
        };
        give(&mut o, countdown, 0.0);
        // Car 1 300 m into the lap; car 2 still on its slot.
        let line = DriveLine::new(track.drive_line.clone());
        let knot = (0..track.drive_line.len())
            .find(|&k| line.project(track.drive_line[k]).s > 300.0)
            .unwrap();
        let off = track.drive_line[knot] - track.start_slots[0].position;
        give(&mut o, standing_off(1, 2001, None, off), 0.0);
        assert_eq!(o.race_order(), [1, 2]);
        assert!(o.covered(2).unwrap() < 0.0, "{:?}", o.covered(2));
    }

    /// The lobby of [`lobby`] on track `track`.
    fn lobby_on(track: &str) -> ServerMessage {
        let mut m = lobby(1, &[(1, "Ada"), (2, "Bob")], Some(1));
        if let ServerMessage::Lobby { track: t, .. } = &mut m {
            *t = track.into();
        }
        m
    }

    #[test]
    fn the_track_loaded_is_said_once_and_a_track_the_host_changes_is_wanted_and_said_again() {
        let loaded_sent = |c: &mut NetClient| -> Vec<String> {
            sent(c)
                .into_iter()
                .filter_map(|m| match m {
                    ClientMessage::Loaded { track } => Some(track),
                    _ => None,
                })
                .collect()
        };
        let mut c = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        give(&mut c, lobby_on("ring"), 0.0);
        assert_eq!(c.wanted_track(), Some("ring"));
        assert!(loaded_sent(&mut c).is_empty(), "nothing loaded yet");
        c.set_track(ring()).unwrap();
        assert_eq!(c.wanted_track(), None);
        assert_eq!(loaded_sent(&mut c), ["ring"]);
        give(&mut c, lobby_on("ring"), 0.0);
        assert!(loaded_sent(&mut c).is_empty(), "said twice");
        // The host changes it: the ring is not the room's any more, and nothing predicts on it.
        give(&mut c, lobby_on("short"), 0.0);
        assert_eq!(c.wanted_track(), Some("short"));
        assert!(c.line().is_none());
        assert!(loaded_sent(&mut c).is_empty());
        // And back before "short" arrived: the ring is wanted again (and said once loaded).
        give(&mut c, lobby_on("ring"), 0.0);
        assert_eq!(c.wanted_track(), Some("ring"));
        c.set_track(ring()).unwrap();
        assert_eq!(loaded_sent(&mut c), ["ring"]);
        // A new socket: the server of that connection hears it again.
        c.reconnected();
        give(&mut c, lobby_on("ring"), 0.0);
        assert_eq!(loaded_sent(&mut c), ["ring"]);
        // A bot marks it loaded without a track to predict on.
        let mut bot = NetClient::new("Bot", "p917", Want::Join("ABCDE".into()));
        give(&mut bot, lobby_on("ring"), 0.0);
        bot.mark_loaded();
        assert_eq!(bot.wanted_track(), None);
        assert_eq!(loaded_sent(&mut bot), ["ring"]);
    }

    #[test]
    fn a_player_is_ready_only_when_they_say_so() {
        let mut c = NetClient::new("Bob", "p917", Want::Join("ABCDE".into()));
        give(&mut c, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(2)), 0.0);
        let ready = |c: &mut NetClient| -> Vec<bool> {
            sent(c)
                .into_iter()
                .filter_map(|m| match m {
                    ClientMessage::Ready { ready } => Some(ready),
                    _ => None,
                })
                .collect()
        };
        assert!(ready(&mut c).is_empty());
        c.set_ready(true);
        c.set_ready(false);
        assert_eq!(ready(&mut c), [true, false]);
    }

    #[test]
    fn the_chat_keeps_its_latest_lines_and_a_removal_ends_the_room_for_this_client() {
        let mut c = NetClient::new("Bob", "p917", Want::Join("ABCDE".into()));
        give(&mut c, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(2)), 0.0);
        for k in 0..CHAT_HISTORY + 3 {
            let line = ServerMessage::Chat {
                from: "Ada".into(),
                text: format!("line {k}"),
            };
            give(&mut c, line, 0.0);
        }
        let lines: Vec<&(String, String)> = c.chat().collect();
        assert_eq!(lines.len(), CHAT_HISTORY);
        assert_eq!(lines[0].1, "line 3");
        give(&mut c, ServerMessage::Notice(Notice::Removed), 0.0);
        assert_eq!(c.phase(), ClientPhase::Refused);
        assert_eq!(c.message(), Some(&Told::Notice(Notice::Removed)));
    }

    #[test]
    fn a_car_and_paint_chosen_reach_the_server_in_the_lobby_not_during_a_race() {
        let cars_sent = |c: &mut NetClient| -> Vec<(String, [u8; 3])> {
            sent(c)
                .into_iter()
                .filter_map(|m| match m {
                    ClientMessage::SetCar { car, paint } => Some((car, paint)),
                    _ => None,
                })
                .collect()
        };
        let mut c = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        c.set_car("hatch", [0, 255, 0]);
        assert!(cars_sent(&mut c).is_empty(), "before the room");
        give(&mut c, lobby(1, &[(1, "Ada")], Some(1)), 0.0);
        assert_eq!(cars_sent(&mut c), [("hatch".to_string(), [0, 255, 0])]);
        give(&mut c, lobby(1, &[(1, "Ada")], Some(1)), 0.0);
        assert!(cars_sent(&mut c).is_empty(), "said twice");
        // Chosen during a race: said in the lobby after it.
        give(&mut c, countdown(), 0.0);
        c.set_car("p917", [1, 2, 3]);
        assert!(cars_sent(&mut c).is_empty(), "during the race");
        // The room paints a car as its lobby says.
        assert_eq!(c.paint_of(1), Some(crate::protocol::DEFAULT_PAINTS[1]));
    }

    #[test]
    fn a_spectator_sends_no_inputs() {
        let mut c = counting_down_as(Want::Spectate("ABCDE".into()), None, 1, None);
        assert!(!c.step(100.0, &mut DriverInput::default()));
        assert!(inputs(&mut c).is_empty());
    }

    #[test]
    fn a_step_with_no_tick_due_says_its_input_is_still_to_send() {
        // Regression: a frame that predicted no tick dropped its gear request (the page
        // cleared it after every frame; at 144 Hz about one frame in six has no tick).
        let mut o = on_the_grid(&ring());
        let mut shift = DriverInput {
            shift: 1,
            ..Default::default()
        };
        // The first frame predicts up to the lead, and its first tick takes the request.
        assert!(o.step(0.0, &mut shift));
        assert_eq!(shift.shift, 0);
        // Another request at the same moment: no tick is due, so it is kept.
        shift.shift = 1;
        assert!(!o.step(0.0, &mut shift));
        assert_eq!(shift.shift, 1);
        // 10 ms on, a tick is due again and takes it.
        assert!(o.step(10.0, &mut shift));
        assert_eq!(shift.shift, 0);
    }

    #[test]
    fn a_correction_is_eased_out_of_the_picture_at_its_rate() {
        // Regression: the smoothing never decayed, so a car corrected by a few decimetres was
        // drawn that far off its place for good.
        let mut o = on_the_grid(&ring());
        assert!(o.step(0.0, &mut DriverInput::default()));
        let before = drawn(&o, 0.0);
        // The server has Ada's car 0.5 m to the side of where she predicted it, at tick 3.
        let off = DVec3::new(0.5, 0.0, 0.0);
        give(&mut o, standing_off(1, 3, None, off), 0.0);
        let (corrections, worst) = o.corrections();
        assert_eq!(corrections, 1);
        assert!((worst - 0.5).abs() < 0.05, "{worst}");
        // Drawn where it was at first, then eased over: after t s, exp(-10 t) of the jump is
        // left: 37 % at 0.1 s, under 1 % at 0.5 s.
        assert!((drawn(&o, 0.0) - before).length() < 0.01);
        let (world, me) = o.prediction().unwrap();
        let simulated = world.world_position(me).unwrap();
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
        let mut o = on_the_grid(&ring());
        assert!(o.step(0.0, &mut DriverInput::default()));
        give(
            &mut o,
            standing_off(1, 3, None, DVec3::new(3.0, 0.0, 0.0)),
            0.0,
        );
        let (world, me) = o.prediction().unwrap();
        let simulated = world.world_position(me).unwrap();
        assert!((drawn(&o, 0.0) - simulated).length() < 1e-9);
    }

    #[test]
    fn names_stay_with_the_cars_after_their_drivers_leave() {
        // Regression: once Bob left, his car was "Car 2" on the others' screens and in the
        // results.
        let mut o = on_the_grid(&ring());
        give(&mut o, lobby(1, &[(1, "Ada")], Some(1)), 0.0);
        give(&mut o, standing(1, 100, None), 0.0);
        let names: Vec<String> = o.grid().iter().map(|(id, _)| o.name_of(*id)).collect();
        assert_eq!(names, ["Ada", "Bob"]);
        let entry = |car, place| ResultRow {
            car,
            place,
            finished: true,
            laps: 1,
            total: Some(6000 + u64::from(place)),
            best: Some(6000 + u64::from(place)),
            lap_times: vec![6000 + u64::from(place)],
        };
        give(
            &mut o,
            ServerMessage::Results(vec![entry(2, 1), entry(1, 2)]),
            0.0,
        );
        let results: Vec<(String, u32)> = o
            .results()
            .iter()
            .map(|r| (o.name_of(r.car), r.place))
            .collect();
        assert_eq!(results, [("Bob".into(), 1), ("Ada".into(), 2)]);
        assert_eq!(o.results()[0].total, Some(6001));
    }

    #[test]
    fn a_snapshot_crossing_the_results_is_not_acknowledged() {
        // Regression: "Ack is not allowed while Player" after going back to the lobby: the
        // client acked a snapshot that arrived after the results.
        let mut o = on_the_grid(&ring());
        give(&mut o, standing(1, 100, None), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .any(|m| matches!(m, ClientMessage::Ack { snapshot: 1 }))
        );
        give(&mut o, ServerMessage::Results(Vec::new()), 0.0);
        give(&mut o, standing(2, 101, None), 0.0);
        assert!(sent(&mut o).is_empty());
        assert!(
            !o.step(10.0, &mut DriverInput::default()),
            "no inputs after the race"
        );
    }

    #[test]
    fn a_player_back_in_a_running_race_takes_the_servers_car_and_is_not_made_ready() {
        // Regression: a reload mid-race sent Ready ("Ready is not allowed while Racing") and
        // drove a new car from the grid.
        let track = ring();
        let mut o = NetClient::with_session("Ada", "p917", Want::Join("ABCDE".into()), Some(77));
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
        give(&mut o, lobby(1, &[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .all(|m| !matches!(m, ClientMessage::Ready { .. }))
        );
        o.set_track(track.clone()).unwrap();
        // No prediction from the grid slot: it waits for the server's car.
        assert!(!o.step(0.0, &mut DriverInput::default()));
        let off = DVec3::new(0.0, 30.0, 0.0);
        give(&mut o, standing_off(1, 2001, None, off), 0.0);
        assert_eq!(
            (o.phase(), o.resyncs(), o.corrections().0),
            (ClientPhase::Racing, 1, 0)
        );
        // The lap heard before any snapshot counts: best 10 s, the second lap from 1560.
        assert_eq!(o.best_lap(1).map(crate::tick::seconds), Some(10.0));
        let lap_time_s = o.lap_time_s(1, 0.0);
        assert!(
            (lap_time_s - (2001.0 - 1560.0) / 120.0).abs() < 1e-9,
            "{lap_time_s}"
        );
        assert_eq!(o.laps_done(1), 1);
        let slot = track.start_slots[0].position;
        assert!(
            (drawn(&o, 0.0) - (slot + off)).length() < 0.5,
            "{:?}",
            drawn(&o, 0.0)
        );
        assert!(o.step(10.0, &mut DriverInput::default()));
    }

    #[test]
    fn a_dropped_socket_rejoins_the_same_room_with_the_session() {
        let mut o = on_the_grid(&ring());
        give(&mut o, welcome(99), 0.0);
        o.take_outgoing();
        o.disconnected();
        assert!(o.reconnecting());
        assert!(
            !o.step(100.0, &mut DriverInput::default()),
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
        assert!(!o.reconnecting());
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
        let mut o = on_the_grid(&ring());
        assert!(o.step(0.0, &mut DriverInput::default()));
        let first = o.lead();
        // The server is 20 ticks on and has applied nothing of ours; the prediction starts
        // again from there, and still nothing arrives in time.
        give(&mut o, standing(1, 20, None), 0.0);
        assert_eq!(o.lead(), first + 1);
        assert!(o.step(0.0, &mut DriverInput::default()));
        give(&mut o, standing(2, 30, None), 0.0);
        assert_eq!(o.lead(), first + 2, "one more a late snapshot");
    }
}
