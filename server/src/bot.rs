//! `hempster bot`: real WebSocket clients that join a room and drive with the autopilot,
//! for load tests and demos. A bot sees only what any client sees: the lobby, the countdown
//! and the snapshots, which it decodes against the baselines it acknowledged as a browser
//! does. Its view of each car (position, heading, velocity, yaw rate) comes from the
//! snapshot's quantized state; its inputs go out stamped a few ticks ahead of the newest
//! snapshot, so they wait in the server's jitter buffer rather than arrive late.

use futures_util::{SinkExt, StreamExt};
use glam::{IVec3, Vec3};
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarLimits, CarView, Traffic, place_on};
use sim_core::blueprint::{BUILTIN_CARS, builtin_source, load_assembly};
use sim_core::progress::DriveLine;
use sim_core::protocol::{
    ClientMessage, InputFrame, MAX_INPUTS_PER_MESSAGE, PROTOCOL_VERSION, ServerMessage,
    decode_server, encode_client,
};
use sim_core::snapshot::{CLIENT_HISTORY, CarSnapshot, SnapshotHistory};
use sim_core::tick::Tick;
use sim_core::vehicle::Vehicle;
use std::path::PathBuf;
use std::time::{Duration, Instant};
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

/// Runs `config.count` bots at once; their stats in order.
pub async fn run(config: BotConfig) -> Result<Vec<BotStats>, String> {
    let tasks: Vec<_> = (0..config.count)
        .map(|k| tokio::spawn(bot(config.clone(), format!("bot {}", k + 1))))
        .collect();
    let mut out = Vec::new();
    for t in tasks {
        out.push(t.await.map_err(|e| e.to_string())??);
    }
    Ok(out)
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

async fn bot(config: BotConfig, name: String) -> Result<BotStats, String> {
    let deadline = config
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let (mut ws, _) = tokio_tungstenite::connect_async(&config.url)
        .await
        .map_err(|e| format!("{}: {e}", config.url))?;
    let mut stats = BotStats::default();
    let hello = ClientMessage::Hello {
        version: PROTOCOL_VERSION,
        name,
        session: None,
    };
    let join = ClientMessage::JoinRoom {
        code: config.room.clone(),
        car: config.car.clone(),
    };
    for m in [hello, join] {
        ws.send(Message::Binary(encode_client(&m).into()))
            .await
            .map_err(|e| e.to_string())?;
    }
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
            ServerMessage::Refused(r) => return Err(format!("refused: {r:?}")),
            ServerMessage::Lobby { track, you: me, .. } => {
                you = me;
                track_name = track;
                if ready_sent {
                    vec![]
                } else {
                    ready_sent = true;
                    vec![ClientMessage::Ready { ready: true }]
                }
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
    let path = BUILTIN_CARS
        .iter()
        .find(|(n, _)| *n == car)
        .map(|(_, p)| *p)
        .ok_or_else(|| format!("no built-in car `{car}`"))?;
    let assembly = load_assembly(&builtin_source(), path)
        .map_err(|e| format!("{car}: {} errors", e.len()))?
        .assembly;
    Ok(CarLimits::of(&Vehicle::of_assembly(&assembly)))
}

fn load_line(dir: &std::path::Path, track: &str) -> Result<DriveLine, String> {
    let path = dir.join(format!("{track}.glb"));
    let bytes = match std::fs::read(&path) {
        Ok(bytes) => bytes,
        // A shipped track is in the binary too.
        Err(e) => crate::catalog::BUILTIN_TRACKS
            .iter()
            .find(|(name, _)| *name == track)
            .map(|(_, bytes)| bytes.to_vec())
            .ok_or_else(|| format!("{}: {e}", path.display()))?,
    };
    let (track, _) = sim_core::track::glb::read(track, &bytes)?;
    Ok(DriveLine::new(track.drive_line))
}
