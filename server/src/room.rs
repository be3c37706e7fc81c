//! Rooms: a registry of open rooms and one task per room that owns its state. Sockets send
//! a room [`RoomCommand`]s and get [`ServerMessage`]s back on their own outbox; nothing
//! outside the task touches the room.
//!
//! In its lobby, players join with a name and a car or watch as spectators, mark themselves
//! ready, and leave; the host's role passes to the longest-present player when the host
//! leaves, and the room closes when the last member goes. When the host starts, the room
//! builds a [`Session`] and steps it on its own clock at 120 Hz, hearing inputs and
//! telling everyone the countdown, laps, finishes and results; then it is a lobby again.

use crate::session::{Driver, Entry, Session};
use crate::store::{RaceRecord, ResultRecord, Store};
use sim_core::protocol::InputFrame;
use sim_core::protocol::{
    LobbyPlayer, ROOM_CODE_ALPHABET, ROOM_CODE_LEN, Refusal, RoomSummary, ServerMessage,
};
use sim_core::snapshot::{SERVER_HISTORY, SnapshotHistory};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::Track;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{Notify, mpsc, oneshot, watch};

/// Commands queued for a room beyond this are refused (the room is overloaded).
const INBOX: usize = 256;

/// A connection's outbox: what rooms (and the socket itself) queue for that client.
/// Sending never waits: a client whose outbox is full is not reading (a slow consumer) and
/// is kicked, so it can never stall a room.
#[derive(Clone, Debug)]
pub struct Outbox {
    tx: mpsc::Sender<ServerMessage>,
    kick: Arc<Notify>,
}

impl Outbox {
    /// An outbox holding up to `capacity` messages, and the writer's end of it.
    pub fn new(capacity: usize) -> (Outbox, mpsc::Receiver<ServerMessage>, Arc<Notify>) {
        let (tx, rx) = mpsc::channel(capacity);
        let kick = Arc::new(Notify::new());
        (
            Outbox {
                tx,
                kick: kick.clone(),
            },
            rx,
            kick,
        )
    }

    /// Queues `message`; false (and the client kicked) when the outbox is full, false when
    /// the connection is gone.
    pub fn send(&self, message: ServerMessage) -> bool {
        match self.tx.try_send(message) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.kick.notify_one();
                false
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        }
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
}

impl RoomHandle {
    /// Whether a race is running (the sockets switch their players' phase by it).
    pub fn racing(&self) -> bool {
        self.summary.borrow().racing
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
}

/// The open rooms.
#[derive(Clone, Default)]
pub struct Rooms {
    open: Arc<Mutex<BTreeMap<String, RoomHandle>>>,
    created: Arc<AtomicU64>,
}

impl Rooms {
    /// Opens a room and starts its task; the creator joins it next (as its host).
    pub fn create(&self, config: RoomConfig, max_rooms: usize) -> Result<RoomHandle, Refusal> {
        let mut open = self.open.lock().expect("the room registry");
        if open.len() >= max_rooms {
            return Err(Refusal::TooManyRooms);
        }
        let code = loop {
            let n = self.created.fetch_add(1, Ordering::Relaxed);
            let code = room_code(n);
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
        let handle = RoomHandle {
            code: code.clone(),
            commands: tx,
            summary: summary_rx,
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

/// splitmix64's finalizer: a bijection of u64 that scatters consecutive inputs.
pub(crate) fn mix(n: u64) -> u64 {
    let mut z = n.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The `n`th room code: `n` scrambled by a bijective mix (splitmix64), so codes do not
/// count up visibly, then written in [`ROOM_CODE_ALPHABET`].
fn room_code(n: u64) -> String {
    let mut z = mix(n);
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
}

/// A race being stepped, and the wall-clock instant its tick 0 stood for.
struct Running {
    session: Session,
    started: Instant,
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
            if self.abandoned() {
                break;
            }
            if changed {
                self.summary.players = self.players() as u8;
                self.summary_tx.send_replace(self.summary.clone());
                self.broadcast_lobby();
            }
        }
        self.rooms.remove(&self.summary.code);
    }

    /// Nobody is here, and no parked car is waiting for its driver to come back.
    fn abandoned(&self) -> bool {
        self.members.is_empty()
            && !self
                .race
                .as_ref()
                .is_some_and(|r| r.session.awaits_anyone())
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
        let due = (running.started.elapsed().as_secs_f64()
            * TICK_HZ as f64
            * self.config.time_scale) as Tick;
        let mut messages = Vec::new();
        let mut steps = 0;
        let mut durations = Vec::new();
        while running.session.tick() < due && steps < MAX_CATCH_UP && !running.session.is_over() {
            let t0 = Instant::now();
            messages.extend(running.session.step());
            durations.push(t0.elapsed().as_secs_f64());
            steps += 1;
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
        for d in durations {
            self.config.metrics.tick(d);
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
            tokio::task::spawn_blocking(move || {
                if let Err(e) = store.record(&record) {
                    eprintln!("warning: race in room {} not stored: {e}", record.room);
                }
            });
        }
        self.summary.racing = false;
        self.summary_tx.send_replace(self.summary.clone());
        for m in &mut self.members {
            m.ready = false;
        }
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
        self.race = Some(Running {
            session,
            started: Instant::now(),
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
                reply,
            } => {
                // The same client on a new connection before its old one closed (a quick
                // reload): the new one takes over the member, car and all.
                if let Some(m) = self.members.iter_mut().find(|m| m.client == client)
                    && m.car.is_some() == car.is_some()
                {
                    m.outbox = outbox;
                    m.name = name;
                    m.acked = None;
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
                let result = match car {
                    Some(_) if reclaimed.is_some() => {
                        let id = reclaimed.expect("just checked");
                        self.members.push(Member {
                            client,
                            name,
                            car: Some((id, blueprint.unwrap_or_default())),
                            ready: true,
                            outbox,
                            acked: None,
                        });
                        Ok(Some(id))
                    }
                    Some(_) if self.players() >= self.summary.max_players as usize => {
                        Err(Refusal::RoomFull)
                    }
                    Some(car) => {
                        let id = self.next_car;
                        self.next_car += 1;
                        self.members.push(Member {
                            client,
                            name,
                            car: Some((id, car)),
                            ready: false,
                            outbox,
                            acked: None,
                        });
                        Ok(Some(id))
                    }
                    None => {
                        self.members.push(Member {
                            client,
                            name,
                            car: None,
                            ready: false,
                            outbox,
                            acked: None,
                        });
                        Ok(None)
                    }
                };
                let joined = result.is_ok();
                let _ = reply.send(result);
                if joined {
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

    /// Everyone gets the lobby with their own `you`.
    fn broadcast_lobby(&mut self) {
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
    fn room_codes_are_distinct_and_from_the_alphabet() {
        // 31^5 = 28.6 million codes: among 1000 rooms a repeat is unlikely (and the registry
        // skips a code in use anyway); these first thousand are all distinct.
        let codes: std::collections::BTreeSet<String> = (0..1000).map(room_code).collect();
        assert_eq!(codes.len(), 1000);
        assert!(codes.iter().all(
            |c| c.len() == ROOM_CODE_LEN && c.chars().all(|ch| ROOM_CODE_ALPHABET.contains(ch))
        ));
    }
}
