//! Rooms: a registry of open rooms and one task per room that owns its state. Sockets send
//! a room [`RoomCommand`]s and get [`ServerMessage`]s back on their own outbox; nothing
//! outside the task touches the room.
//!
//! In its lobby, players join with a name and a car or watch as spectators, mark themselves
//! ready, and leave; the host's role passes to the longest-present player when the host
//! leaves, and the room closes when the last member goes. When the host starts, the room
//! builds a [`Session`] and steps it on its own clock at 120 Hz, hearing inputs and
//! telling everyone the countdown, laps, finishes and results; then it is a lobby again.

use crate::budget::{Budget, TickStats};
use crate::session::{Driver, Entry, Session};
use crate::store::{RaceRecord, ResultRecord, Store};
use sim_core::protocol::InputFrame;
use sim_core::protocol::{
    LobbyPlayer, Notice, ROOM_CODE_ALPHABET, ROOM_CODE_LEN, Refusal, RoomSummary, ServerMessage,
    unique_name,
};
use sim_core::snapshot::{SERVER_HISTORY, SnapshotHistory};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use std::collections::BTreeMap;
use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{Notify, mpsc, oneshot, watch};

/// Commands queued for a room beyond this are refused (the room is overloaded).
const INBOX: usize = 256;

/// A connection's outbox: what rooms (and the socket itself) queue for that client.
/// Sending never waits: a client whose outbox is full is not reading (a slow consumer) and
/// is closed, so it can never stall a room.
#[derive(Clone, Debug)]
pub struct Outbox {
    tx: mpsc::Sender<ServerMessage>,
    closer: Arc<Closer>,
}

/// How anyone holding an outbox closes its connection, with a reason.
#[derive(Debug, Default)]
pub struct Closer {
    notify: Notify,
    reason: Mutex<Option<String>>,
}

impl Closer {
    /// Resolves once someone asked to close; then [`Closer::reason`] says why.
    pub async fn asked(&self) {
        self.notify.notified().await
    }

    pub fn reason(&self) -> Option<String> {
        self.reason.lock().expect("the close reason").clone()
    }
}

/// How long a connection's own reply may wait for room in its outbox: a client that sends
/// requests and does not read the answers is closed after it.
const REPLY_WAIT: Duration = Duration::from_secs(5);

impl Outbox {
    /// An outbox holding up to `capacity` messages, and the writer's end of it.
    pub fn new(capacity: usize) -> (Outbox, mpsc::Receiver<ServerMessage>, Arc<Closer>) {
        let (tx, rx) = mpsc::channel(capacity);
        let closer = Arc::new(Closer::default());
        (
            Outbox {
                tx,
                closer: closer.clone(),
            },
            rx,
            closer,
        )
    }

    /// Queues `message`; false (and the client closed) when the outbox is full, false when
    /// the connection is gone.
    pub fn send(&self, message: ServerMessage) -> bool {
        match self.tx.try_send(message) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.close("too slow: outbox full");
                false
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        }
    }

    /// Queues the connection's own reply, waiting for room: a burst of requests is answered
    /// at the pace the client reads, and one that does not read is closed.
    pub async fn reply(&self, message: ServerMessage) {
        match tokio::time::timeout(REPLY_WAIT, self.tx.send(message)).await {
            Ok(_) => {}
            Err(_) => self.close("too slow: not reading the replies"),
        }
    }

    /// Closes the connection with `reason` (the first reason given stands).
    pub fn close(&self, reason: &str) {
        let mut r = self.closer.reason.lock().expect("the close reason");
        if r.is_none() {
            *r = Some(reason.to_string());
        }
        drop(r);
        self.closer.notify.notify_one();
    }

    pub fn is_closed(&self) -> bool {
        self.tx.is_closed()
    }

    /// Whether `other` is this very outbox (the same connection), not just the same client.
    pub fn same(&self, other: &Outbox) -> bool {
        self.tx.same_channel(&other.tx)
    }
}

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
        /// Set by the room once this member has a car (at once, or when the race it joined
        /// during ends): the socket's phase follows it.
        seat: Arc<AtomicBool>,
        reply: oneshot::Sender<Result<Option<u32>, Refusal>>,
    },
    Ready {
        client: u32,
        ready: bool,
    },
    Start {
        client: u32,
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
    /// The connection with `outbox` leaves (a newer connection of the same client, back
    /// after a reload, stays).
    Leave {
        client: u32,
        outbox: Outbox,
    },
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
    pub track_name: String,
    pub track: Arc<Track>,
    pub laps: u8,
    pub max_players: u8,
    /// Room clocks run this many times faster than real time (1 in play; tests race in
    /// seconds with more).
    pub time_scale: f64,
    /// Where finished races go.
    pub store: Store,
    /// Where tick durations and snapshot sizes are counted.
    pub metrics: Arc<crate::metrics::Metrics>,
    /// Spectators it admits.
    pub max_spectators: usize,
}

/// The open rooms, and the CPU budget their races share.
#[derive(Clone)]
pub struct Rooms {
    open: Arc<Mutex<BTreeMap<String, RoomHandle>>>,
    pub budget: Budget,
}

impl Default for Rooms {
    fn default() -> Self {
        Rooms::new(Budget::of_this_machine())
    }
}

/// How many rooms may be open: in all, by one client, by one address.
#[derive(Clone, Copy, Debug)]
pub struct RoomLimits {
    pub total: usize,
    pub per_client: usize,
    pub per_address: usize,
}

impl Rooms {
    pub fn new(budget: Budget) -> Self {
        Rooms {
            open: Arc::default(),
            budget,
        }
    }

    /// Opens a room for `owner` and starts its task; the owner joins it next (as its host).
    pub fn create(
        &self,
        config: RoomConfig,
        limits: RoomLimits,
        owner: Owner,
    ) -> Result<RoomHandle, Refusal> {
        let mut open = self.open.lock().expect("the room registry");
        if open.len() >= limits.total {
            return Err(Refusal::TooManyRooms);
        }
        let mine = open
            .values()
            .filter(|h| h.owner.client == owner.client)
            .count();
        if mine >= limits.per_client {
            return Err(Refusal::Limit(format!(
                "you have {mine} rooms open, the most one player may have; \
                 a room closes when its last player has left"
            )));
        }
        let here = open.values().filter(|h| h.owner.ip == owner.ip).count();
        if here >= limits.per_address {
            return Err(Refusal::Limit(format!(
                "{here} rooms are open from your address, the most it may have"
            )));
        }
        let code = loop {
            let code = room_code(crate::sessions::random_u64());
            if !open.contains_key(&code) {
                break code;
            }
        };
        let summary = RoomSummary {
            code: code.clone(),
            track: config.track_name.clone(),
            laps: config.laps,
            players: 0,
            max_players: config.max_players,
            racing: false,
        };
        let (summary_tx, summary_rx) = watch::channel(summary.clone());
        let (tx, rx) = mpsc::channel(INBOX);
        let stats = Arc::new(Mutex::new(RaceStats::default()));
        let handle = RoomHandle {
            code: code.clone(),
            commands: tx,
            summary: summary_rx,
            owner,
            stats: stats.clone(),
        };
        open.insert(code.clone(), handle.clone());
        let room = Room {
            summary,
            summary_tx,
            members: Vec::new(),
            next_car: 0,
            rooms: self.clone(),
            config,
            race: None,
            bots: Vec::new(),
            seq: 0,
            stats,
            lobby_sent: None,
            lobby_due: false,
            empty_since: None,
        };
        tokio::spawn(room.run(rx));
        Ok(handle)
    }

    pub fn get(&self, code: &str) -> Option<RoomHandle> {
        self.open
            .lock()
            .expect("the room registry")
            .get(code)
            .cloned()
    }

    pub fn summaries(&self) -> Vec<RoomSummary> {
        let open = self.open.lock().expect("the room registry");
        open.values().map(|h| h.summary.borrow().clone()).collect()
    }

    /// Every open room's handle.
    pub fn handles(&self) -> Vec<RoomHandle> {
        let open = self.open.lock().expect("the room registry");
        open.values().cloned().collect()
    }

    pub fn count(&self) -> usize {
        self.open.lock().expect("the room registry").len()
    }

    fn remove(&self, code: &str) {
        self.open.lock().expect("the room registry").remove(code);
    }
}

/// The lobby name of the `k`th autopilot driver.
fn bot_name(k: usize) -> String {
    format!("Autopilot {}", k + 1)
}

/// A room code from 64 random bits, written in [`ROOM_CODE_ALPHABET`] (31^5, 28.6
/// million codes; the registry draws again on a code in use).
fn room_code(random: u64) -> String {
    let mut z = random;
    let alphabet = ROOM_CODE_ALPHABET.as_bytes();
    (0..ROOM_CODE_LEN)
        .map(|_| {
            let c = alphabet[(z % alphabet.len() as u64) as usize] as char;
            z /= alphabet.len() as u64;
            c
        })
        .collect()
}

struct Member {
    client: u32,
    name: String,
    /// Car id and blueprint; `None` for a spectator.
    car: Option<(u32, String)>,
    /// The car a player who joined during a race drives in the next one; meanwhile a
    /// spectator.
    waiting: Option<String>,
    /// Whether this member has a car: the socket's phase follows it.
    seat: Arc<AtomicBool>,
    ready: bool,
    outbox: Outbox,
    /// The newest snapshot of this race the client acknowledged.
    acked: Option<u32>,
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
}

/// The lobby goes out at most this often: a flood of ready toggles costs its members a few
/// messages a second, not one each.
pub const LOBBY_PERIOD: Duration = Duration::from_millis(250);

/// Ticks at the start of a race left out of its cost (the world's first steps build its
/// acceleration structures).
const WARM_UP_TICKS: u32 = 10;

/// Weight of the newest tick in a room's cost estimate: raising it follows changes in the
/// race faster, and lets single slow ticks (a collision pile-up) swing the room's share.
const COST_SMOOTHING: f64 = 0.1;

/// How often a room logs that it overruns its ticks or its share of the CPU.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// A race being stepped on the room's clock.
struct Running {
    session: Session,
    /// The tick the room's clock has reached (fractional): it runs at the room's rate times
    /// the share of the CPU the budget allows it.
    clock: f64,
    /// When the clock was last advanced.
    woke: Instant,
    /// A tick's recent cost, s (a moving average): what the room asks of the budget.
    cost: f64,
    /// Ticks stepped in this race.
    stepped: u32,
    /// Ticks held back by the budget, not yet counted in the metrics.
    deferred: f64,
    /// When an overrun or a slowdown was last logged.
    logged: Option<Instant>,
    /// Car id to (driver's name, blueprint) as the grid formed: drivers may leave.
    grid: BTreeMap<u32, (String, String)>,
    /// When the next snapshot is due.
    next_snapshot: Instant,
    /// What the last snapshots carried, by sequence number: the baselines of the deltas.
    history: SnapshotHistory,
}

/// Snapshots go out this often in wall-clock time, whatever the room's time scale (60 Hz).
const SNAPSHOT_PERIOD: Duration = Duration::from_micros(16_667);

/// Most ticks stepped in one wake-up when the room has fallen behind its clock (100 ms of
/// play): past that it runs slow rather than spiral.
const MAX_CATCH_UP: u32 = 12;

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

    /// Steps the race up to where the room's clock says it should be; true when it is over.
    fn advance(&mut self) -> bool {
        let Some(running) = self.race.as_mut() else {
            return false;
        };
        let now = Instant::now();
        let rate = TICK_HZ as f64 * self.config.time_scale;
        let share = self
            .rooms
            .budget
            .ask(&self.summary.code, running.cost * rate);
        let wanted = now.duration_since(running.woke).as_secs_f64() * rate;
        running.woke = now;
        running.clock += wanted * share;
        running.deferred += wanted * (1.0 - share);
        if running.deferred >= 1.0 {
            let whole = running.deferred.floor();
            self.config.metrics.ticks_deferred.inc_by(whole as u64);
            running.deferred -= whole;
        }
        let due = running.clock as Tick;
        let mut messages = Vec::new();
        let mut steps = 0;
        let mut durations = Vec::new();
        while running.session.tick() < due && steps < MAX_CATCH_UP && !running.session.is_over() {
            let t0 = Instant::now();
            messages.extend(running.session.step());
            let d = t0.elapsed().as_secs_f64();
            // The first ticks pay for building the world's acceleration structures: they
            // say nothing of what the race costs to run.
            running.stepped += 1;
            if running.stepped > WARM_UP_TICKS {
                running.cost = if running.cost == 0.0 {
                    d
                } else {
                    (1.0 - COST_SMOOTHING) * running.cost + COST_SMOOTHING * d
                };
            }
            durations.push(d);
            steps += 1;
        }
        let period = 1.0 / rate;
        let overran = durations.iter().filter(|&&d| d > period).count();
        if (overran > 0 || share < 1.0) && running.logged.is_none_or(|t| t.elapsed() > LOG_EVERY) {
            running.logged = Some(now);
            let cars = running.grid.len();
            if share < 1.0 {
                eprintln!(
                    "warning: room {}: {cars} cars ask for {:.2} CPU-s a second, more than \
                     their share of the {:.2} budget: running at {:.0} % speed",
                    self.summary.code,
                    running.cost * rate,
                    self.rooms.budget.capacity(),
                    share * 100.0
                );
            } else {
                eprintln!(
                    "warning: room {}: a tick of {cars} cars took {:.1} ms, over its {:.1} ms \
                     period",
                    self.summary.code,
                    durations.iter().copied().fold(0.0, f64::max) * 1e3,
                    period * 1e3
                );
            }
        }
        let over = running.session.is_over();
        for message in messages {
            for m in &self.members {
                m.outbox.send(message.clone());
            }
        }
        let due = Instant::now() >= running.next_snapshot;
        if steps > 0 && due && !over {
            let t0 = Instant::now();
            // On a fixed schedule, not a period after the last one: the room wakes once a
            // tick, and waiting a whole period from a late wake-up would send at 40 Hz.
            running.next_snapshot += SNAPSHOT_PERIOD;
            if running.next_snapshot <= t0 {
                running.next_snapshot = t0 + SNAPSHOT_PERIOD;
            }
            self.seq = self.seq.wrapping_add(1);
            let seq = self.seq;
            let (reference, cars) = running.session.cars();
            // One encoding per baseline in use: on a LAN every client acknowledged the same.
            let mut packed: Vec<(Option<u32>, Vec<u8>)> = Vec::new();
            for m in &self.members {
                let baseline = m.acked.filter(|&b| running.history.get(b).is_some());
                let bytes = match packed.iter().find(|(b, _)| *b == baseline) {
                    Some((_, bytes)) => bytes.clone(),
                    None => {
                        let bytes =
                            cars.encode(reference, baseline.and_then(|b| running.history.get(b)));
                        packed.push((baseline, bytes.clone()));
                        bytes
                    }
                };
                m.outbox.send(ServerMessage::Snapshot {
                    seq,
                    tick: running.session.tick(),
                    baseline,
                    reference: reference.to_array(),
                    last_input: running.session.last_input(m.client),
                    cars: bytes,
                });
            }
            running.history.push(seq, cars);
            // The snapshot belongs to the tick it follows.
            if let Some(last) = durations.last_mut() {
                *last += t0.elapsed().as_secs_f64();
            }
        }
        let mut stats = self.stats.lock().expect("the room's race stats");
        if let Some(running) = &self.race {
            stats.input_log_bytes = running.session.input_log().coded_bytes();
        }
        for d in durations {
            self.config.metrics.tick(d);
            stats.ticks.record(d);
            if d > period {
                stats.ticks.overruns += 1;
                self.config.metrics.tick_overruns.inc();
            }
        }
        over
    }

    /// Stores the race (one transaction, off the room's thread) and goes back to the lobby,
    /// where nobody is ready for the next race yet.
    fn finish_race(&mut self) {
        if let Some(running) = self.race.take() {
            let record = RaceRecord {
                room: self.summary.code.clone(),
                track: self.config.track_name.clone(),
                laps: u32::from(self.config.laps),
                ended_at: std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs() as i64),
                results: running
                    .session
                    .lap_results()
                    .into_iter()
                    .map(|(r, lap_ticks)| {
                        let (name, blueprint) =
                            running.grid.get(&r.id).cloned().unwrap_or_default();
                        ResultRecord {
                            car: r.id,
                            name,
                            blueprint,
                            place: r.place,
                            finished: r.finished,
                            laps: r.laps,
                            total_ticks: r.total,
                            best_lap_ticks: r.best,
                            lap_ticks,
                        }
                    })
                    .collect(),
            };
            let store = self.config.store.clone();
            let metrics = self.config.metrics.clone();
            tokio::task::spawn_blocking(move || {
                if let Err(e) = store.record(&record) {
                    metrics.store_failures.inc();
                    eprintln!("warning: race in room {} not stored: {e}", record.room);
                }
            });
        }
        self.rooms.budget.leave(&self.summary.code);
        self.summary.racing = false;
        for m in &mut self.members {
            m.ready = false;
        }
        // Who joined during the race drives in the next one, as far as the seats go.
        let mut players = self.players();
        for m in &mut self.members {
            if m.waiting.is_some() && players < self.summary.max_players as usize {
                let car = m.waiting.take().expect("just checked");
                m.car = Some((self.next_car, car));
                self.next_car += 1;
                m.seat.store(true, Ordering::Relaxed);
                players += 1;
            }
        }
        self.summary.players = self.players() as u8;
        self.summary_tx.send_replace(self.summary.clone());
    }

    fn start_race(&mut self) -> Result<(), Refusal> {
        let entries: Vec<Entry> = self
            .members
            .iter()
            .filter_map(|m| {
                m.car.as_ref().map(|(id, car)| Entry {
                    car: *id,
                    blueprint: car.clone(),
                    driver: Driver::Person(m.client),
                })
            })
            .chain(self.bots.iter().map(|(id, car)| Entry {
                car: *id,
                blueprint: car.clone(),
                driver: Driver::Autopilot,
            }))
            .collect();
        let session = Session::new(&self.config.track, u32::from(self.config.laps), &entries)
            .map_err(Refusal::Protocol)?;
        // Everyone knows the grid's names before the countdown names its cars.
        if self.lobby_due {
            self.send_lobby();
        }
        let countdown = ServerMessage::Countdown {
            now: session.tick(),
            go: session.go(),
            grid: session.grid(),
        };
        for m in &self.members {
            m.outbox.send(countdown.clone());
        }
        let grid = self
            .members
            .iter()
            .filter_map(|m| {
                m.car
                    .as_ref()
                    .map(|(id, car)| (*id, (m.name.clone(), car.clone())))
            })
            .chain(
                self.bots
                    .iter()
                    .enumerate()
                    .map(|(k, (id, car))| (*id, (bot_name(k), car.clone()))),
            )
            .collect();
        *self.stats.lock().expect("the room's race stats") = RaceStats::default();
        self.race = Some(Running {
            clock: session.tick() as f64,
            session,
            woke: Instant::now(),
            cost: 0.0,
            stepped: 0,
            deferred: 0.0,
            logged: None,
            grid,
            next_snapshot: Instant::now(),
            history: SnapshotHistory::new(SERVER_HISTORY),
        });
        for m in &mut self.members {
            m.acked = None;
        }
        self.summary.racing = true;
        self.summary_tx.send_replace(self.summary.clone());
        Ok(())
    }

    /// Acts on one command; true when the lobby changed.
    fn handle(&mut self, command: RoomCommand) -> bool {
        match command {
            RoomCommand::Join {
                client,
                name,
                car,
                outbox,
                seat,
                reply,
            } => {
                // The same client on a new connection before its old one closed (a quick
                // reload): the new one takes over the member, car and all.
                if let Some(m) = self.members.iter_mut().find(|m| m.client == client)
                    && m.car.is_some() == car.is_some()
                {
                    m.outbox = outbox;
                    m.acked = None;
                    seat.store(m.car.is_some(), Ordering::Relaxed);
                    m.seat = seat;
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
                    seat: seat.clone(),
                    ready: false,
                    outbox: outbox.clone(),
                    acked: None,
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
                seat.store(matches!(result, Ok(Some(_))), Ordering::Relaxed);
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
            RoomCommand::Start { client } => {
                let result = if self.host() != Some(client) {
                    Err(Refusal::NotHost)
                } else if self.race.is_some() {
                    Err(Refusal::RaceRunning)
                } else {
                    self.start_race()
                };
                if let Err(refusal) = result {
                    self.send_to(client, ServerMessage::Refused(refusal));
                }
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

    /// A member joining a running race (a reload, a reconnection, a spectator) hears what
    /// the others heard since the start: the countdown with the grid, every lap and every
    /// finish so far, so its HUD and results start right.
    fn catch_up(&mut self, client: u32) {
        let Some(running) = self.race.as_ref() else {
            return;
        };
        let mut messages = vec![ServerMessage::Countdown {
            now: running.session.tick(),
            go: running.session.go(),
            grid: running.session.grid(),
        }];
        for (entry, laps) in running.session.lap_results() {
            let mut best: Option<Tick> = None;
            for (k, &time) in laps.iter().enumerate() {
                messages.push(ServerMessage::Lap {
                    id: entry.id,
                    lap: k as u32 + 1,
                    time,
                    best: best.is_none_or(|b| time < b),
                });
                best = Some(best.map_or(time, |b| b.min(time)));
            }
            if let (true, Some(total)) = (entry.finished, entry.total) {
                messages.push(ServerMessage::Finished {
                    id: entry.id,
                    place: entry.place,
                    total,
                });
            }
        }
        for m in messages {
            self.send_to(client, m);
        }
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
                    }),
            )
            .collect();
        for m in &self.members {
            m.outbox.send(ServerMessage::Lobby {
                code: self.summary.code.clone(),
                track: self.summary.track.clone(),
                laps: self.summary.laps,
                players: players.clone(),
                you: m.car.as_ref().map(|(id, _)| *id),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn room_codes_are_random_and_from_the_alphabet() {
        // 31^5 = 28.6 million codes: among 1000 random ones a repeat has a chance of about
        // 1.7 % (the registry draws again on a code in use): allow one.
        let codes: std::collections::BTreeSet<String> = (0..1000)
            .map(|_| room_code(crate::sessions::random_u64()))
            .collect();
        assert!(codes.len() >= 999);
        assert!(codes.iter().all(
            |c| c.len() == ROOM_CODE_LEN && c.chars().all(|ch| ROOM_CODE_ALPHABET.contains(ch))
        ));
    }
}
