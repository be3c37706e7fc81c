//! Rooms: a registry of open rooms and one task per room that owns its state. Sockets send
//! a room [`RoomCommand`]s and get [`ServerMessage`]s back on their own outbox; nothing
//! outside the task touches the room.
//!
//! In its lobby, players join with a name and a car or watch as spectators, choose their
//! car, mark themselves ready, say when they have the track loaded, chat, and leave; the
//! host changes the track, laps, player limit and bots and may remove a player; the host's
//! role passes to the longest-present player when the host leaves, and the room closes
//! when the last member goes. When the host starts (once every player has the track
//! loaded, or at once when forced), the room builds a [`Session`] and steps it on its own
//! clock at 120 Hz, hearing inputs and telling everyone the countdown, laps, finishes and
//! results; then it is a lobby again.
//!
//! - this module: the commands, the handle, and the task with its lobby (members, ready,
//!   host, spectators, bots, settings, chat).
//! - `rooms`: the registry ([`Rooms`]) of open rooms and their codes.
//! - `race`: starting a race, its clock and snapshots, catching up, storing results.
//! - `outbox`: a connection's outbox and why it was closed.

use crate::budget::{Budget, Pace, TickStats};
use crate::session::{Entry, Session};
use crate::store::{RaceRecord, ResultRecord, Store};
use sim_core::protocol::{
    CHAT_BURST, CHAT_HISTORY, CHAT_REFILL_MS, DEFAULT_PAINTS, InputFrame, LobbyPlayer, Notice,
    ROOM_CODE_ALPHABET, ROOM_CODE_LEN, Refusal, RoomSummary, ServerMessage, unique_name,
};
use sim_core::replay::TrackRef;
use sim_core::snapshot::{SERVER_HISTORY, SnapshotHistory};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{Notify, mpsc, oneshot, watch};

mod outbox;
mod race;
mod rooms;

pub use outbox::{Closer, Outbox};
use race::bot_name;
pub use rooms::Rooms;

/// Commands queued for a room beyond this are refused (the room is overloaded).
const INBOX: usize = 256;

/// What a socket asks of its room.
#[derive(Debug)]
pub enum RoomCommand {
    /// Join as a player with `car`, or as a spectator when `car` is `None`. The reply is the
    /// car id (`None` for a spectator) or why not.
    Join {
        client: u32,
        name: String,
        car: Option<String>,
        outbox: Outbox,
        /// What the room says of this member to its socket (its car, its removal).
        membership: Arc<Membership>,
        reply: oneshot::Sender<Result<Option<u32>, Refusal>>,
    },
    Ready {
        client: u32,
        ready: bool,
    },
    /// The host starts the race, when every player has loaded the track or at once.
    Start {
        client: u32,
        force: bool,
    },
    /// A player has the track `track` loaded.
    Loaded {
        client: u32,
        track: String,
    },
    /// The host changes the next race's track (one the socket found in the catalogue),
    /// laps and player limit (already within the server's and the track's).
    SetRoom {
        client: u32,
        track: RoomTrack,
        laps: u8,
        max_players: u8,
    },
    /// The host removes the player (or autopilot) with car `id`.
    Remove {
        client: u32,
        id: u32,
    },
    /// A member's chat line, cleaned by the socket.
    Chat {
        client: u32,
        text: String,
    },
    /// The host asks for `count` autopilot drivers.
    SetBots {
        client: u32,
        count: u8,
    },
    /// A driver's inputs for ticks `first..` (dropped when the room is busy: a flood only
    /// loses its own frames).
    Inputs {
        client: u32,
        first: Tick,
        frames: Vec<InputFrame>,
    },
    /// The newest snapshot a client decoded: the baseline for its next ones.
    Ack {
        client: u32,
        seq: u32,
    },
    /// A member marks a moment of the race (see [`sim_core::protocol::ClientMessage::Mark`]).
    Mark {
        client: u32,
        tick: Tick,
        car: u32,
        note: String,
    },
    /// A player's car and paint for the next race (a catalogued car: the socket checked).
    SetCar {
        client: u32,
        car: String,
        paint: [u8; 3],
    },
    /// A player's driver aids, for the race running and the races after.
    SetAids {
        client: u32,
        aids: sim_core::aids::Aids,
    },
    /// The connection with `outbox` leaves (a newer connection of the same client, back
    /// after a reload, stays).
    Leave {
        client: u32,
        outbox: Outbox,
    },
}

/// What a room tells a member's socket outside its messages, read before each frame:
/// whether it has a car (its phase follows it: a player who joined during a race gets one
/// when it ends) and whether the host removed it (it is then in no room).
#[derive(Debug, Default)]
pub struct Membership {
    seated: AtomicBool,
    removed: AtomicBool,
}

impl Membership {
    pub fn seated(&self) -> bool {
        self.seated.load(Ordering::Relaxed)
    }

    pub fn removed(&self) -> bool {
        self.removed.load(Ordering::Relaxed)
    }

    fn seat(&self, seated: bool) {
        self.seated.store(seated, Ordering::Relaxed);
    }

    fn remove(&self) {
        self.removed.store(true, Ordering::Relaxed);
    }
}

/// A track a room races on: its name, the track, and its file's digest (as replays name
/// it).
#[derive(Clone, Debug)]
pub struct RoomTrack {
    pub name: String,
    pub track: Arc<Track>,
    pub digest: u64,
}

/// How many chat lines a member may still send: [`CHAT_BURST`] at most, one more every
/// [`CHAT_REFILL_MS`].
#[derive(Clone, Copy, Debug)]
struct ChatAllowance {
    lines: u32,
    since: Instant,
}

impl ChatAllowance {
    fn new() -> ChatAllowance {
        ChatAllowance {
            lines: CHAT_BURST,
            since: Instant::now(),
        }
    }

    /// Takes one line if one is left now.
    fn take(&mut self, now: Instant) -> bool {
        let refill = Duration::from_millis(CHAT_REFILL_MS);
        let earned =
            (now.saturating_duration_since(self.since).as_millis() / refill.as_millis()) as u32;
        if earned > 0 {
            self.lines = (self.lines + earned).min(CHAT_BURST);
            self.since += refill * earned;
        }
        if self.lines == CHAT_BURST {
            self.since = now;
        }
        if self.lines == 0 {
            return false;
        }
        self.lines -= 1;
        true
    }
}

/// The paint of car `id` until its player chooses one.
fn paint_of(id: u32) -> [u8; 3] {
    DEFAULT_PAINTS[id as usize % DEFAULT_PAINTS.len()]
}

/// A room's address.
#[derive(Clone, Debug)]
pub struct RoomHandle {
    pub code: String,
    pub commands: mpsc::Sender<RoomCommand>,
    summary: watch::Receiver<RoomSummary>,
    /// Who opened it: it counts against their room limits while it is open.
    pub owner: Owner,
    /// Its current (or last) race's figures.
    pub stats: Arc<Mutex<RaceStats>>,
}

/// What a room's current (or last) race has cost, for `/api/rooms`.
#[derive(Clone, Debug, Default)]
pub struct RaceStats {
    /// How long its ticks took.
    pub ticks: TickStats,
    /// Bytes of its input log (which grows with the race's length and its people).
    pub input_log_bytes: usize,
}

/// The client that opened a room, and its address.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Owner {
    pub client: u32,
    pub ip: IpAddr,
}

impl RoomHandle {
    /// Whether a race is running (the sockets switch their players' phase by it).
    pub fn racing(&self) -> bool {
        self.summary.borrow().racing
    }

    pub fn summary(&self) -> RoomSummary {
        self.summary.borrow().clone()
    }
}

/// How a room is set up.
#[derive(Clone)]
pub struct RoomConfig {
    /// The track it races on (the host may change it between races).
    pub track: RoomTrack,
    pub laps: u8,
    pub max_players: u8,
    /// Room clocks run this many times faster than real time (1 in play; tests race in
    /// seconds with more).
    pub time_scale: f64,
    /// Where finished races go.
    pub store: Store,
    /// Where every race's replay goes.
    pub archive: crate::replays::Archive,
    /// Where tick durations and snapshot sizes are counted.
    pub metrics: Arc<crate::metrics::Metrics>,
    /// Spectators it admits.
    pub max_spectators: usize,
}

#[derive(Clone, Copy, Debug)]
pub struct RoomLimits {
    pub total: usize,
    pub per_client: usize,
    pub per_address: usize,
}

struct Member {
    client: u32,
    name: String,
    /// Car id and blueprint; `None` for a spectator.
    car: Option<(u32, String)>,
    /// The car a player who joined during a race drives in the next one; meanwhile a
    /// spectator.
    waiting: Option<String>,
    /// What its socket reads of its membership.
    membership: Arc<Membership>,
    ready: bool,
    /// Whether it has the room's current track loaded.
    loaded: bool,
    chat: ChatAllowance,
    outbox: Outbox,
    /// The newest snapshot of this race the client acknowledged.
    acked: Option<u32>,
    /// The driver aids this player asked for (None: none asked, the blueprint's gearbox).
    aids: Option<sim_core::aids::Aids>,
    /// The paint this player chose (None: the room's for the car's id).
    paint: Option<[u8; 3]>,
}

struct Room {
    summary: RoomSummary,
    summary_tx: watch::Sender<RoomSummary>,
    /// In joining order: the first player is the host.
    members: Vec<Member>,
    next_car: u32,
    rooms: Rooms,
    config: RoomConfig,
    race: Option<Running>,
    /// Autopilot drivers on the grid after the people: (car id, blueprint).
    bots: Vec<(u32, String)>,
    /// The last snapshot's sequence number; it runs on across races, so an
    /// acknowledgement from an earlier race never names a baseline of this one.
    seq: u32,
    /// This race's figures, shared with the handle (`/api/rooms`).
    stats: Arc<Mutex<RaceStats>>,
    /// When the lobby last went out, and whether a change since waits for the next turn.
    lobby_sent: Option<Instant>,
    lobby_due: bool,
    /// Since when no member has been here (parked cars or bots may still race).
    empty_since: Option<Instant>,
    /// The host started; the race waits for every player's track.
    starting: bool,
    /// Clients the host removed: they may not join again.
    removed: BTreeSet<u32>,
    /// The latest chat lines, told to whoever joins.
    chat: VecDeque<ServerMessage>,
}

/// The lobby goes out at most this often: a flood of ready toggles costs its members a few
/// messages a second, not one each.
pub const LOBBY_PERIOD: Duration = Duration::from_millis(250);

/// A race being stepped on the room's clock.
struct Running {
    session: Session,
    /// The room's clock: it runs at the room's rate times the share of the CPU the budget
    /// allows it.
    pace: Pace,
    /// Car id to (driver's name, blueprint) as the grid formed: drivers may leave.
    grid: BTreeMap<u32, (String, String)>,
    /// When the next snapshot is due.
    next_snapshot: Instant,
    /// Markers each member has dropped in this race (at most
    /// [`sim_core::protocol::MAX_MARKS_PER_RACE`]).
    marks: BTreeMap<u32, u32>,
    /// What the last snapshots carried, by sequence number: the baselines of the deltas.
    history: SnapshotHistory,
}

/// Snapshots go out this often in wall-clock time, whatever the room's time scale (60 Hz).
const SNAPSHOT_PERIOD: Duration = Duration::from_micros(16_667);

/// Most ticks stepped in one wake-up when the room has fallen behind its clock (100 ms of
/// play): past that it runs slow rather than spiral.
const MAX_CATCH_UP: usize = 12;

impl Room {
    async fn run(mut self, mut commands: mpsc::Receiver<RoomCommand>) {
        let mut clock = tokio::time::interval(Duration::from_millis(1).max(
            Duration::from_secs_f64(1.0 / (TICK_HZ as f64 * self.config.time_scale.max(1e-3))),
        ));
        clock.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            let lobby_at = self
                .lobby_sent
                .map_or_else(Instant::now, |t| t + LOBBY_PERIOD);
            let command = tokio::select! {
                command = commands.recv() => match command {
                    Some(command) => command,
                    None => break,
                },
                _ = clock.tick(), if self.race.is_some() => {
                    if self.advance() {
                        self.finish_race();
                        self.broadcast_lobby();
                    }
                    if self.abandoned() {
                        break;
                    }
                    continue;
                }
                _ = tokio::time::sleep_until(lobby_at.into()), if self.lobby_due => {
                    self.send_lobby();
                    continue;
                }
            };
            let mut changed = self.handle(command);
            // Members whose connection is gone: out of the lobby, their cars to the autopilot.
            let gone: Vec<u32> = self
                .members
                .iter()
                .filter(|m| m.outbox.is_closed())
                .map(|m| m.client)
                .collect();
            for client in &gone {
                if let Some(running) = self.race.as_mut() {
                    running.session.park(*client);
                }
            }
            self.members.retain(|m| !m.outbox.is_closed());
            changed |= !gone.is_empty();
            // The start waited for a player who has the track now, or left.
            changed |= self.start_when_loaded();
            if self.members.is_empty() {
                self.empty_since.get_or_insert_with(Instant::now);
            } else {
                self.empty_since = None;
            }
            if self.abandoned() {
                break;
            }
            if changed {
                self.summary.players = self.players() as u8;
                self.summary_tx.send_replace(self.summary.clone());
                self.broadcast_lobby();
            }
        }
        // A race its room left unfinished is kept as far as it ran.
        self.save_replay();
        self.rooms.budget.leave(&self.summary.code);
        self.rooms.remove(&self.summary.code);
    }

    /// Nobody is here, and no parked car is waiting for its driver to come back, or the
    /// drivers' grace has passed on the wall clock (a room slowed by the budget counts its
    /// grace in ticks, which would keep it longer): bots and parked cars alone do not keep a
    /// room open.
    fn abandoned(&self) -> bool {
        let grace = Duration::from_secs_f64(
            crate::session::GRACE as f64 / TICK_HZ as f64 / self.config.time_scale.max(1e-3),
        );
        self.members.is_empty()
            && (!self
                .race
                .as_ref()
                .is_some_and(|r| r.session.awaits_anyone())
                || self.empty_since.is_some_and(|t| t.elapsed() > grace))
    }

    /// People with cars, and bots: what the player limit counts.
    fn players(&self) -> usize {
        self.members.iter().filter(|m| m.car.is_some()).count() + self.bots.len()
    }

    fn host(&self) -> Option<u32> {
        self.members
            .iter()
            .find(|m| m.car.is_some())
            .map(|m| m.client)
    }

    /// Acts on one command; true when the lobby changed.
    fn handle(&mut self, command: RoomCommand) -> bool {
        match command {
            RoomCommand::Join {
                client,
                name,
                car,
                outbox,
                membership,
                reply,
            } => {
                if self.removed.contains(&client) {
                    let _ = reply.send(Err(Refusal::Removed));
                    return false;
                }
                // The same client on a new connection before its old one closed (a quick
                // reload): the new one takes over the member, car and all.
                if let Some(m) = self.members.iter_mut().find(|m| m.client == client)
                    && m.car.is_some() == car.is_some()
                {
                    m.outbox = outbox;
                    m.acked = None;
                    membership.seat(m.car.is_some());
                    m.membership = membership;
                    let id = m.car.as_ref().map(|(id, _)| *id);
                    let _ = reply.send(Ok(id));
                    self.catch_up(client);
                    return true;
                }
                // A driver back within the grace period gets the parked car again.
                let reclaimed = match (&car, self.race.as_mut()) {
                    (Some(_), Some(running)) => running.session.reclaim(client),
                    _ => None,
                };
                let blueprint = reclaimed.and_then(|id| {
                    self.race
                        .as_ref()
                        .and_then(|r| r.grid.get(&id))
                        .map(|(_, b)| b.clone())
                });
                // Names are told apart in a room: a second "Ada" is "Ada (2)".
                let bots: Vec<String> = (0..self.bots.len()).map(bot_name).collect();
                let taken: Vec<&str> = self
                    .members
                    .iter()
                    .filter(|m| m.client != client)
                    .map(|m| m.name.as_str())
                    .chain(bots.iter().map(String::as_str))
                    .collect();
                let unique = unique_name(&name, &taken);
                let renamed = unique != name;
                let member = |car, waiting| Member {
                    client,
                    name: unique.clone(),
                    car,
                    waiting,
                    membership: membership.clone(),
                    ready: false,
                    loaded: false,
                    chat: ChatAllowance::new(),
                    outbox: outbox.clone(),
                    acked: None,
                    // The client says again after joining.
                    aids: None,
                    paint: None,
                };
                let waiting = self.members.iter().filter(|m| m.waiting.is_some()).count();
                let spectators = self
                    .members
                    .iter()
                    .filter(|m| m.car.is_none() && m.waiting.is_none())
                    .count();
                let result = match car {
                    Some(_) if reclaimed.is_some() => {
                        let id = reclaimed.expect("just checked");
                        let mut m = member(Some((id, blueprint.unwrap_or_default())), None);
                        m.ready = true;
                        self.members.push(m);
                        Ok(Some(id))
                    }
                    Some(_) if self.players() + waiting >= self.summary.max_players as usize => {
                        Err(Refusal::RoomFull)
                    }
                    // A race is running: watch it, and drive in the next one.
                    Some(car) if self.race.is_some() => {
                        self.members.push(member(None, Some(car)));
                        Ok(None)
                    }
                    Some(car) => {
                        let id = self.next_car;
                        self.next_car += 1;
                        self.members.push(member(Some((id, car)), None));
                        Ok(Some(id))
                    }
                    None if spectators >= self.config.max_spectators => Err(Refusal::Limit(
                        format!("the room has {spectators} spectators, the most it takes",),
                    )),
                    None => {
                        self.members.push(member(None, None));
                        Ok(None)
                    }
                };
                let joined = result.is_ok();
                membership.seat(matches!(result, Ok(Some(_))));
                let waits = self
                    .members
                    .last()
                    .is_some_and(|m| m.client == client && m.waiting.is_some());
                let _ = reply.send(result);
                if joined {
                    if renamed {
                        self.send_to(
                            client,
                            ServerMessage::Notice(Notice::Renamed { name: unique }),
                        );
                    }
                    if waits {
                        self.send_to(client, ServerMessage::Notice(Notice::WatchingUntilRaceEnds));
                    }
                    for line in self.chat.clone() {
                        self.send_to(client, line);
                    }
                    self.catch_up(client);
                }
                joined
            }
            RoomCommand::Ready { client, ready } => {
                match self.members.iter_mut().find(|m| m.client == client) {
                    Some(m) if m.ready != ready => {
                        m.ready = ready;
                        true
                    }
                    _ => false,
                }
            }
            RoomCommand::Start { client, force } => {
                if let Err(refusal) = self.lobby_host(client) {
                    self.send_to(client, ServerMessage::Refused(refusal));
                    return false;
                }
                // Started once every player has the track (see `start_when_loaded`), or now.
                self.starting = !force;
                if force && let Err(refusal) = self.start_race() {
                    self.send_to(client, ServerMessage::Refused(refusal));
                }
                true
            }
            RoomCommand::Loaded { client, track } => {
                let ours = track == self.config.track.name;
                match self.members.iter_mut().find(|m| m.client == client) {
                    Some(m) if ours && !m.loaded => {
                        m.loaded = true;
                        true
                    }
                    _ => false,
                }
            }
            RoomCommand::SetRoom {
                client,
                track,
                laps,
                max_players,
            } => {
                if let Err(refusal) = self.lobby_host(client) {
                    self.send_to(client, ServerMessage::Refused(refusal));
                    return false;
                }
                if track.name != self.config.track.name {
                    // Nobody has this one loaded yet.
                    for m in &mut self.members {
                        m.loaded = false;
                    }
                    self.summary.track = track.name.clone();
                    self.config.track = track;
                }
                self.config.laps = laps;
                self.summary.laps = laps;
                // Never fewer seats than people seated: the autopilots give theirs up.
                let people = self.players() - self.bots.len();
                let max = (max_players as usize).max(people);
                self.summary.max_players = max as u8;
                self.bots.truncate(max - people);
                // The host starts again under the new settings.
                self.starting = false;
                true
            }
            RoomCommand::Remove { client, id } => {
                if let Err(refusal) = self.lobby_host(client) {
                    self.send_to(client, ServerMessage::Refused(refusal));
                    return false;
                }
                let bots = self.bots.len();
                self.bots.retain(|(car, _)| *car != id);
                let Some(k) = self.members.iter().position(|m| {
                    m.client != client && m.car.as_ref().is_some_and(|(car, _)| *car == id)
                }) else {
                    return self.bots.len() != bots;
                };
                let m = self.members.remove(k);
                m.outbox.send(ServerMessage::Notice(Notice::Removed));
                m.membership.remove();
                self.removed.insert(m.client);
                true
            }
            RoomCommand::Chat { client, text } => {
                let now = Instant::now();
                let Some(m) = self.members.iter_mut().find(|m| m.client == client) else {
                    return false;
                };
                if !m.chat.take(now) {
                    let why = format!(
                        "at most {CHAT_BURST} chat lines at once, then one every {} s",
                        CHAT_REFILL_MS / 1000
                    );
                    m.outbox.send(ServerMessage::Refused(Refusal::Limit(why)));
                    return false;
                }
                let line = ServerMessage::Chat {
                    from: m.name.clone(),
                    text,
                };
                for m in &self.members {
                    m.outbox.send(line.clone());
                }
                if self.chat.len() >= CHAT_HISTORY {
                    self.chat.pop_front();
                }
                self.chat.push_back(line);
                false
            }
            RoomCommand::SetBots { client, count } => {
                if self.host() != Some(client) {
                    self.send_to(client, ServerMessage::Refused(Refusal::NotHost));
                    return false;
                }
                let people = self.players() - self.bots.len();
                let room = (self.summary.max_players as usize).saturating_sub(people);
                let want = (count as usize).min(room);
                let before = self.bots.len();
                self.bots.truncate(want);
                while self.bots.len() < want {
                    // Bots alternate the two built-in cars.
                    let car = if self.bots.len().is_multiple_of(2) {
                        "p917"
                    } else {
                        "hatch"
                    };
                    self.bots.push((self.next_car, car.to_string()));
                    self.next_car += 1;
                }
                self.bots.len() != before
            }
            RoomCommand::Inputs {
                client,
                first,
                frames,
            } => {
                if let Some(running) = self.race.as_mut() {
                    running.session.push_inputs(client, first, &frames);
                }
                false
            }
            RoomCommand::Ack { client, seq } => {
                // Only a snapshot already sent can be a baseline (the history check at the
                // next snapshot drops the rest).
                if let Some(m) = self.members.iter_mut().find(|m| m.client == client)
                    && seq <= self.seq
                    && m.acked.is_none_or(|a| seq > a)
                {
                    m.acked = Some(seq);
                }
                false
            }
            RoomCommand::Mark {
                client,
                tick,
                car,
                note,
            } => {
                self.mark(client, tick, car, &note);
                false
            }
            RoomCommand::SetCar { client, car, paint } => {
                let racing = self.race.is_some();
                match self.members.iter_mut().find(|m| m.client == client) {
                    Some(m) => {
                        m.paint = Some(paint);
                        match (&mut m.car, &mut m.waiting) {
                            // A player waiting out a race drives it in the next.
                            (_, Some(waiting)) => *waiting = car,
                            // The car of a race running stays as it is.
                            (Some((_, now)), None) if !racing => *now = car,
                            _ => {}
                        }
                        true
                    }
                    None => false,
                }
            }
            RoomCommand::SetAids { client, aids } => {
                if let Some(m) = self.members.iter_mut().find(|m| m.client == client) {
                    m.aids = Some(aids);
                    if let Some(running) = self.race.as_mut() {
                        running.session.set_aids(client, aids);
                    }
                }
                false
            }
            RoomCommand::Leave { client, outbox } => {
                let before = self.members.len();
                self.members
                    .retain(|m| !(m.client == client && m.outbox.same(&outbox)));
                let left = self.members.len() != before;
                if left && let Some(running) = self.race.as_mut() {
                    running.session.park(client);
                }
                left
            }
        }
    }

    /// Keeps `client`'s marker in the race's replay and tells the room's spectators and
    /// the one who marked it; past the limit, says so instead. Nothing outside a race.
    fn mark(&mut self, client: u32, tick: Tick, car: u32, note: &str) {
        let (Some(running), Some(author)) = (
            self.race.as_mut(),
            self.members
                .iter()
                .find(|m| m.client == client)
                .map(|m| m.name.clone()),
        ) else {
            return;
        };
        let count = running.marks.entry(client).or_insert(0);
        if *count >= sim_core::protocol::MAX_MARKS_PER_RACE {
            let why = format!(
                "at most {} markers a race",
                sim_core::protocol::MAX_MARKS_PER_RACE
            );
            self.send_to(client, ServerMessage::Refused(Refusal::Limit(why)));
            return;
        }
        let Some(tick) = running.session.mark(tick, car, &author, note) else {
            return;
        };
        *count += 1;
        let marked = ServerMessage::Marked {
            tick,
            car,
            author,
            note: note.to_string(),
        };
        for m in &self.members {
            if m.client == client || m.car.is_none() {
                m.outbox.send(marked.clone());
            }
        }
    }

    /// Whether `client` may change the lobby: the host, between races.
    fn lobby_host(&self, client: u32) -> Result<(), Refusal> {
        if self.host() != Some(client) {
            Err(Refusal::NotHost)
        } else if self.race.is_some() {
            Err(Refusal::RaceRunning)
        } else {
            Ok(())
        }
    }

    /// The host started and every player has the track now: the race begins (a refusal,
    /// such as the server's tick budget, goes to the host).
    fn start_when_loaded(&mut self) -> bool {
        let waiting = self.members.iter().any(|m| m.car.is_some() && !m.loaded);
        if !self.starting || self.race.is_some() || waiting {
            return false;
        }
        self.starting = false;
        if let Err(refusal) = self.start_race()
            && let Some(host) = self.host()
        {
            self.send_to(host, ServerMessage::Refused(refusal));
        }
        true
    }

    fn send_to(&mut self, client: u32, message: ServerMessage) {
        if let Some(m) = self.members.iter().find(|m| m.client == client) {
            m.outbox.send(message);
        }
    }

    /// The lobby changed: everyone hears it now, or at the next [`LOBBY_PERIOD`] when it
    /// went out less than that ago (the changes between are one message).
    fn broadcast_lobby(&mut self) {
        if self.lobby_sent.is_some_and(|t| t.elapsed() < LOBBY_PERIOD) {
            self.lobby_due = true;
        } else {
            self.send_lobby();
        }
    }

    /// Everyone gets the lobby with their own `you`.
    fn send_lobby(&mut self) {
        self.lobby_due = false;
        self.lobby_sent = Some(Instant::now());
        let host = self.host();
        let players: Vec<LobbyPlayer> = self
            .members
            .iter()
            .filter_map(|m| {
                m.car.as_ref().map(|(id, car)| LobbyPlayer {
                    id: *id,
                    name: m.name.clone(),
                    car: car.clone(),
                    ready: m.ready,
                    host: host == Some(m.client),
                    bot: false,
                    paint: m.paint.unwrap_or(paint_of(*id)),
                    loaded: m.loaded,
                })
            })
            .chain(
                self.bots
                    .iter()
                    .enumerate()
                    .map(|(k, (id, car))| LobbyPlayer {
                        id: *id,
                        name: bot_name(k),
                        car: car.clone(),
                        ready: true,
                        host: false,
                        bot: true,
                        paint: paint_of(*id),
                        loaded: true,
                    }),
            )
            .collect();
        for m in &self.members {
            m.outbox.send(ServerMessage::Lobby {
                code: self.summary.code.clone(),
                track: self.summary.track.clone(),
                laps: self.summary.laps,
                max_players: self.summary.max_players,
                players: players.clone(),
                you: m.car.as_ref().map(|(id, _)| *id),
                starting: self.starting,
            });
        }
    }
}
