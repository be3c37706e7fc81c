//! `hempster bot`: real WebSocket clients that join a room and drive with the autopilot,
//! for load tests and demos. A bot sees only what any client sees: the lobby, the countdown
//! and the snapshots, which it decodes against the baselines it acknowledged as a browser
//! does. Its view of each car (position, heading, velocity, yaw rate) comes from the
//! snapshot's quantized state; its inputs go out stamped a few ticks ahead of the newest
//! snapshot, so they wait in the server's jitter buffer rather than arrive late.
//!
//! The bots join a room a person made ([`run`]), or make one themselves ([`host`]): the
//! first bot creates it and hosts it, the others join its code, and the host starts the
//! race once every bot is in the lobby and ready.

use futures_util::{SinkExt, StreamExt};
use glam::{IVec3, Vec3};
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarLimits, CarView, Traffic, place_on};
use sim_core::blueprint::builtin_car;
use sim_core::progress::DriveLine;
use sim_core::protocol::{
    ClientMessage, InputFrame, MAX_INPUTS_PER_MESSAGE, MAX_LAPS, MAX_PLAYERS, PROTOCOL_VERSION,
    Refusal, ServerMessage, decode_server, encode_client,
};
use sim_core::snapshot::{CLIENT_HISTORY, CarSnapshot, SnapshotHistory};
use sim_core::tick::Tick;
use sim_core::vehicle::Vehicle;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tokio::sync::oneshot;
use tokio::task::JoinSet;
use tokio_tungstenite::tungstenite::Message;

/// Inputs are first stamped this many ticks after the newest snapshot's (25 ms of lead);
/// while the snapshots show them arriving too late the lead grows, up to [`MAX_LEAD`].
pub const INPUT_LEAD: Tick = 3;
pub const MAX_LEAD: Tick = 60;
/// Each input message carries at least this many ticks (a snapshot comes every two), and
/// always the ticks until the next snapshot is due and two more, so a room whose clock runs
/// faster than real time (tests) never holds a stale input between a bot's messages.
pub const INPUT_SPAN: usize = 4;

#[derive(Clone, Debug)]
pub struct BotConfig {
    /// `ws://HOST:PORT/ws`.
    pub url: String,
    /// The code of the room to join ([`host`] does not read it).
    pub room: String,
    pub count: u32,
    /// Stop after this long; `None`: when the race's results arrive.
    pub seconds: Option<f64>,
    /// Built-in car name.
    pub car: String,
    /// Where the bots find the track the room races on.
    pub tracks: PathBuf,
}

/// What one bot saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BotStats {
    pub snapshots: u64,
    pub bytes_received: u64,
    pub inputs_sent: u64,
    /// Snapshots that named a baseline this bot no longer had.
    pub undecoded: u64,
    /// The bot's car took the flag.
    pub finished: bool,
}

/// The room the first bot creates for [`host`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NewRoom {
    /// A track the server offers.
    pub track: String,
    /// 1 to [`MAX_LAPS`].
    pub laps: u8,
}

/// What a bot does in its room besides driving.
enum Role {
    /// Joins `BotConfig::room` and says it is ready.
    Guest,
    /// Creates the room, sends its code on `code` as soon as the lobby shows it, and starts
    /// the race once the lobby lists `expect` players (server autopilots aside), all ready.
    Host {
        room: NewRoom,
        expect: usize,
        code: Option<oneshot::Sender<String>>,
        started: bool,
    },
}

/// Runs `config.count` bots at once in room `config.room`; their stats in order. The first
/// bot to fail stops the others.
pub async fn run(config: BotConfig) -> Result<Vec<BotStats>, String> {
    let mut set = JoinSet::new();
    for k in 0..config.count as usize {
        let bot = bot(config.clone(), format!("bot {}", k + 1), Role::Guest);
        set.spawn(async move { (k, bot.await) });
    }
    gather(set, config.count as usize).await
}

/// Runs `config.count` bots in a room they make (`hempster bot --room new`): bot 1 creates
/// it on `room.track` for `config.count` players and hosts it; `on_code` hears its code as
/// soon as the server has given it, then the other bots join that code, and bot 1 starts
/// the race when the lobby lists all of them ready. Returns the code and the bots' stats in
/// order; `config.room` is not read. The first bot to fail stops the others.
pub async fn host(
    config: BotConfig,
    room: NewRoom,
    on_code: impl FnOnce(&str),
) -> Result<(String, Vec<BotStats>), String> {
    let count = config.count as usize;
    if !(1..=usize::from(MAX_PLAYERS)).contains(&count) {
        return Err(format!(
            "a room holds 1 to {MAX_PLAYERS} players, not {count}"
        ));
    }
    if !(1..=MAX_LAPS).contains(&room.laps) {
        return Err(format!("laps must be 1 to {MAX_LAPS}, not {}", room.laps));
    }
    // The bots steer along the track's drive line: say now if they cannot find it.
    load_line(&config.tracks, &room.track)?;
    let (tx, rx) = oneshot::channel();
    let role = Role::Host {
        room,
        expect: count,
        code: Some(tx),
        started: false,
    };
    let mut set = JoinSet::new();
    let first = bot(config.clone(), "bot 1".into(), role);
    set.spawn(async move { (0, first.await) });
    let code = match rx.await {
        Ok(code) => code,
        // The host stopped before the server gave it a room: its error says why.
        Err(_) => {
            return Err(match set.join_next().await {
                Some(Ok((_, Err(e)))) => e,
                Some(Err(e)) => e.to_string(),
                _ => "bot 1 stopped before it had a room".into(),
            });
        }
    };
    on_code(&code);
    let guests = BotConfig {
        room: code.clone(),
        ..config
    };
    for k in 1..count {
        let bot = bot(guests.clone(), format!("bot {}", k + 1), Role::Guest);
        set.spawn(async move { (k, bot.await) });
    }
    Ok((code, gather(set, count).await?))
}

/// The stats of `n` bots in order, or the first error (the others are stopped).
async fn gather(
    mut set: JoinSet<(usize, Result<BotStats, String>)>,
    n: usize,
) -> Result<Vec<BotStats>, String> {
    let mut out = vec![None; n];
    while let Some(joined) = set.join_next().await {
        match joined {
            Ok((k, Ok(stats))) => out[k] = Some(stats),
            Ok((_, Err(e))) => return Err(e),
            Err(e) => return Err(e.to_string()),
        }
    }
    // Dropping the set (on an error above) aborts the bots still running.
    Ok(out.into_iter().flatten().collect())
}

/// The autopilot's view of a car from its snapshot.
fn view_of(car: &CarSnapshot) -> CarView {
    let forward = car.rotation() * Vec3::Y;
    CarView {
        position: car.position().to_world(),
        forward,
        velocity: car.linvel(),
        yaw_rate: car.angvel().z,
        drive_slip: None,
        brake_slip: None,
    }
}

async fn bot(config: BotConfig, name: String, mut role: Role) -> Result<BotStats, String> {
    let deadline = config
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let mut ws = welcomed(&config.url, &name).await?;
    let mut stats = BotStats::default();
    let join = match &role {
        Role::Guest => ClientMessage::JoinRoom {
            code: config.room.clone(),
            car: config.car.clone(),
        },
        Role::Host { room, expect, .. } => ClientMessage::CreateRoom {
            track: room.track.clone(),
            laps: room.laps,
            max_players: u8::try_from(*expect).unwrap_or(MAX_PLAYERS),
            car: config.car.clone(),
        },
    };
    send(&mut ws, &[join]).await?;
    let limits = car_limits(&config.car)?;
    let mut you = None;
    let mut track_name = String::new();
    let mut ready_sent = false;
    let mut pilot: Option<(Autopilot, DriveLine)> = None;
    let mut grid: Vec<u32> = Vec::new();
    let mut history = SnapshotHistory::new(CLIENT_HISTORY);
    let mut lead = INPUT_LEAD;
    let mut last_tick: Option<Tick> = None;
    loop {
        let wait = deadline.map_or(Duration::from_secs(3600), |d| {
            d.saturating_duration_since(Instant::now())
        });
        let frame = match tokio::time::timeout(wait, ws.next()).await {
            Err(_) => break,
            Ok(None) | Ok(Some(Err(_))) => break,
            Ok(Some(Ok(frame))) => frame,
        };
        let Message::Binary(bytes) = frame else {
            continue;
        };
        stats.bytes_received += bytes.len() as u64;
        let replies = match decode_server(&bytes).map_err(|e| e.to_string())? {
            ServerMessage::Refused(Refusal::Limit(why)) => {
                return Err(format!("{name}: refused: {why}"));
            }
            ServerMessage::Refused(r) => return Err(format!("{name}: refused: {r:?}")),
            ServerMessage::Lobby {
                code,
                track,
                players,
                you: me,
                ..
            } => {
                you = me;
                track_name = track;
                let mut replies = Vec::new();
                if !ready_sent {
                    ready_sent = true;
                    replies.push(ClientMessage::Ready { ready: true });
                }
                if let Role::Host {
                    expect,
                    code: tell,
                    started,
                    ..
                } = &mut role
                {
                    if let Some(tell) = tell.take() {
                        let _ = tell.send(code);
                    }
                    let people = || players.iter().filter(|p| !p.bot);
                    if !*started && people().count() >= *expect && people().all(|p| p.ready) {
                        *started = true;
                        replies.push(ClientMessage::Start);
                    }
                }
                replies
            }
            ServerMessage::Countdown { grid: g, .. } => {
                grid = g;
                let line = load_line(&config.tracks, &track_name)?;
                let autopilot = Autopilot::new(line.clone(), limits, AutopilotTuning::default());
                pilot = Some((autopilot, line));
                history.clear();
                vec![]
            }
            ServerMessage::Snapshot {
                seq,
                tick,
                baseline,
                reference,
                cars,
                last_input,
            } => {
                stats.snapshots += 1;
                let gap = last_tick.map_or(2, |t| tick.saturating_sub(t));
                last_tick = Some(tick);
                // Our newest applied input should be about as new as the snapshot.
                if stats.inputs_sent > 0 && last_input.is_none_or(|t| t + 4 < tick) {
                    lead = (lead + 1).min(MAX_LEAD);
                }
                let reference = IVec3::from_array(reference);
                let Some(decoded) = history.receive(seq, tick, baseline, reference, &cars, &grid)
                else {
                    // A baseline we no longer have: say nothing, the server goes absolute.
                    stats.undecoded += 1;
                    continue;
                };
                let mut replies = vec![ClientMessage::Ack { snapshot: seq }];
                let (Some(me), Some((autopilot, line))) = (you, pilot.as_mut()) else {
                    send(&mut ws, &replies).await?;
                    continue;
                };
                let mut mine = None;
                let mut traffic = Vec::with_capacity(grid.len());
                for (car, snapshot) in &decoded.cars {
                    let view = view_of(snapshot);
                    if *car == me {
                        mine = Some(view);
                    } else {
                        let (s, lateral) =
                            place_on(line, line.project(view.position), view.position);
                        traffic.push(Traffic {
                            s,
                            lateral,
                            speed: view.velocity.length(),
                        });
                    }
                }
                if let Some(view) = mine {
                    let input = autopilot.drive_in_traffic(&view, &traffic);
                    stats.inputs_sent += 1;
                    replies.push(ClientMessage::Inputs {
                        first: tick + lead,
                        frames: vec![
                            InputFrame::from_input(input);
                            (gap as usize + 2).clamp(INPUT_SPAN, MAX_INPUTS_PER_MESSAGE)
                        ],
                    });
                }
                replies
            }
            ServerMessage::CarRemoved { id } => {
                grid.retain(|&c| c != id);
                vec![]
            }
            ServerMessage::Finished { id, .. } if Some(id) == you => {
                stats.finished = true;
                vec![]
            }
            ServerMessage::Results(_) if deadline.is_none() => break,
            _ => vec![],
        };
        send(&mut ws, &replies).await?;
    }
    let _ = ws.close(None).await;
    Ok(stats)
}

/// Hellos refused for the server's rate limit on one address are tried again this many
/// times: bots connect from one address, many at once.
pub const HELLO_TRIES: u32 = 30;

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Connects and says hello; the socket once the server has welcomed it. A hello refused for
/// a limit of the server (too many connections a second from this address) is tried again
/// on a new connection after a while, up to [`HELLO_TRIES`] times.
async fn welcomed(url: &str, name: &str) -> Result<Socket, String> {
    let hello = ClientMessage::Hello {
        version: PROTOCOL_VERSION,
        name: name.to_string(),
        session: None,
    };
    let mut attempt = 0;
    loop {
        attempt += 1;
        let (mut ws, _) = tokio_tungstenite::connect_async(url)
            .await
            .map_err(|e| format!("{name}: {url}: {e}"))?;
        send(&mut ws, std::slice::from_ref(&hello)).await?;
        let why = loop {
            let frame = tokio::time::timeout(Duration::from_secs(10), ws.next())
                .await
                .map_err(|_| format!("{name}: no welcome within 10 s"))?;
            let Some(Ok(frame)) = frame else {
                return Err(format!("{name}: the server closed before its welcome"));
            };
            let Message::Binary(bytes) = frame else {
                continue;
            };
            match decode_server(&bytes).map_err(|e| format!("{name}: {e}"))? {
                ServerMessage::Welcome { .. } => return Ok(ws),
                ServerMessage::Refused(Refusal::Limit(why)) => break why,
                ServerMessage::Refused(r) => return Err(format!("{name}: refused: {r:?}")),
                _ => {}
            }
        };
        let _ = ws.close(None).await;
        if attempt >= HELLO_TRIES {
            return Err(format!("{name}: refused {attempt} times: {why}"));
        }
        // Up to 2 s apart, spread at random so a crowd of bots does not come back at once.
        let base = 0.1 * f64::from(attempt.min(20));
        tokio::time::sleep(Duration::from_secs_f64(base * (0.5 + jitter()))).await;
    }
}

/// A random number in [0, 1) (std's per-process random hash keys: enough to spread bots).
fn jitter() -> f64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64),
    );
    (h.finish() >> 11) as f64 / (1u64 << 53) as f64
}

async fn send<S>(ws: &mut S, messages: &[ClientMessage]) -> Result<(), String>
where
    S: futures_util::Sink<Message, Error = tokio_tungstenite::tungstenite::Error> + Unpin,
{
    for m in messages {
        ws.send(Message::Binary(encode_client(m).into()))
            .await
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The autopilot's limits for a built-in car (from a car spawned in a scratch world).
fn car_limits(car: &str) -> Result<CarLimits, String> {
    let assembly = builtin_car(car)?;
    Ok(CarLimits::of(&Vehicle::of_assembly(&assembly)))
}

fn load_line(dir: &std::path::Path, track: &str) -> Result<DriveLine, String> {
    let path = dir.join(format!("{track}.glb"));
    let track = match std::fs::read(&path) {
        Ok(bytes) => sim_core::track::glb::read(track, &bytes)?.0,
        // A shipped track is in the binary too.
        Err(e) => sim_core::track::builtin_track(track)
            .map_err(|unknown| format!("{}: {e}; {unknown}", path.display()))?,
    };
    Ok(DriveLine::new(track.drive_line))
}
