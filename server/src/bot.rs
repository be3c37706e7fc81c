//! `hempster bot`: real WebSocket clients that join a room and drive with the autopilot,
//! for load tests and demos. A bot sees only what any client sees: the lobby, the countdown
//! and the snapshots, which it decodes against the baselines it acknowledged as a browser
//! does: each bot is sim-core's [`NetClient`], as the page is, over a tokio-tungstenite
//! socket ([`connect`], [`receive`], [`send`]; the load test uses them too). Its view of
//! each car (position, heading, velocity, yaw rate) comes from the snapshot's quantized
//! state; its inputs go out stamped the client's lead ahead of the server's clock, so they
//! wait in the server's jitter buffer rather than arrive late. A bot predicts nothing.
//!
//! The bots join a room a person made ([`run`]), or make one themselves ([`host`]): the
//! first bot creates it and hosts it, the others join its code, and the host starts the
//! race once every bot is in the lobby and ready.

use futures_util::{SinkExt, StreamExt};
use glam::Vec3;
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarLimits, CarView, Traffic, place_on};
use sim_core::blueprint::builtin_car;
use sim_core::client::{ClientPhase, NetClient, Told, Want};
use sim_core::input::DriverInput;
use sim_core::progress::DriveLine;
use sim_core::protocol::{MAX_LAPS, MAX_PLAYERS, Refusal};
use sim_core::snapshot::CarSnapshot;
use sim_core::vehicle::Vehicle;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tokio::sync::oneshot;
use tokio::task::JoinSet;
use tokio_tungstenite::tungstenite::Message;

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
        // Snapshots carry no pedals.
        braking: false,
    }
}

/// What the autopilot of car `me` does, seeing every car in `client`'s newest snapshots
/// (`None` before its own car is in one).
fn drive(
    client: &NetClient,
    me: u32,
    autopilot: &mut Autopilot,
    line: &DriveLine,
) -> Option<DriverInput> {
    let mut mine = None;
    let mut traffic = Vec::new();
    for (id, _) in client.grid() {
        let Some(snapshot) = client.latest(id) else {
            continue;
        };
        let view = view_of(snapshot);
        if id == me {
            mine = Some(view);
        } else {
            let (s, lateral) = place_on(line, line.project(view.position), view.position);
            traffic.push(Traffic {
                s,
                lateral,
                speed: view.velocity.length(),
                braking: view.braking,
            });
        }
    }
    Some(autopilot.drive_in_traffic(&mine?, &traffic))
}

async fn bot(config: BotConfig, name: String, mut role: Role) -> Result<BotStats, String> {
    let deadline = config
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let want = match &role {
        Role::Guest => Want::Join(config.room.clone()),
        Role::Host { room, expect, .. } => Want::Create {
            track: room.track.clone(),
            laps: room.laps,
            max_players: u8::try_from(*expect).unwrap_or(MAX_PLAYERS),
        },
    };
    let limits = car_limits(&config.car)?;
    let (mut ws, mut client, clock) = connect(&config.url, &name, &config.car, want).await?;
    let mut pilot: Option<(Autopilot, DriveLine)> = None;
    let mut asked_ready = false;
    let mut decoded = 0;
    loop {
        let wait = deadline.map_or(Duration::from_secs(3600), |d| {
            d.saturating_duration_since(Instant::now())
        });
        match tokio::time::timeout(wait, receive(&mut ws, &mut client, clock)).await {
            Err(_) | Ok(Ok(false)) => break,
            Ok(Err(e)) => return Err(format!("{name}: {e}")),
            Ok(Ok(true)) => {}
        }
        if let Some(Told::Refused(r)) = client.message()
            && client.phase() == ClientPhase::Refused
        {
            return Err(format!("{name}: refused: {}", refused(r)));
        }
        if let Role::Host {
            expect,
            code: tell,
            started,
            ..
        } = &mut role
            && client.phase() == ClientPhase::Lobby
            && let Some(code) = client.room()
        {
            if let Some(tell) = tell.take() {
                let _ = tell.send(code.to_string());
            }
            // The host starts once the others are in and ready (a host is never "ready").
            let people = || client.players().iter().filter(|p| !p.bot);
            if !*started
                && people().count() >= *expect
                && people().filter(|p| !p.host).all(|p| p.ready)
            {
                *started = true;
                client.start(false);
            }
        }
        // The room's track (again when its host changes it): the autopilot's line, and the
        // room hears the bot has it loaded.
        if let Some(track) = client.wanted_track().map(str::to_string) {
            let line = load_line(&config.tracks, &track)?;
            let autopilot = Autopilot::new(line.clone(), limits, AutopilotTuning::default());
            pilot = Some((autopilot, line));
            client.mark_loaded();
        }
        // A guest is ready in every lobby (the room forgets it after each race).
        if let Role::Guest = role
            && client.phase() == ClientPhase::Lobby
        {
            let me = client.players().iter().find(|p| Some(p.id) == client.you());
            if me.is_some_and(|p| !p.ready) && !asked_ready {
                asked_ready = true;
                client.set_ready(true);
            }
        }
        if client.phase().in_race() {
            asked_ready = false;
        }
        // A new snapshot: the autopilot drives from it.
        let stats = client.stats();
        if stats.snapshots - stats.undecoded > decoded {
            decoded = stats.snapshots - stats.undecoded;
            if let (Some(me), Some((autopilot, line))) = (client.you(), pilot.as_mut())
                && let Some(input) = drive(&client, me, autopilot, line)
            {
                client.step(clock.ms(), &mut { input });
            }
        }
        send(&mut ws, &mut client).await?;
        if client.phase() == ClientPhase::Results && deadline.is_none() {
            break;
        }
    }
    let _ = ws.close(None).await;
    let stats = client.stats();
    Ok(BotStats {
        snapshots: stats.snapshots,
        bytes_received: stats.bytes,
        inputs_sent: stats.inputs_sent,
        undecoded: stats.undecoded,
        finished: client.you().and_then(|me| client.place(me)).is_some(),
    })
}

/// Hellos refused for the server's rate limit on one address are tried again this many
/// times: bots connect from one address, many at once.
pub const HELLO_TRIES: u32 = 30;

/// A client's WebSocket to the server.
pub type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The clock a [`NetClient`] over a socket reads: milliseconds since it connected.
#[derive(Clone, Copy, Debug)]
pub struct Clock(Instant);

impl Clock {
    pub fn ms(&self) -> f64 {
        self.0.elapsed().as_secs_f64() * 1000.0
    }
}

/// A [`NetClient`] named `name` driving `car` that wants `want`, connected to `url` and
/// welcomed (its request for the room sent). A hello refused for a limit of the server
/// (too many connections a second from this address) is tried again on a new connection
/// after a while, up to [`HELLO_TRIES`] times.
pub async fn connect(
    url: &str,
    name: &str,
    car: &str,
    want: Want,
) -> Result<(Socket, NetClient, Clock), String> {
    let mut attempt = 0;
    loop {
        attempt += 1;
        let mut client = NetClient::new(name, car, want.clone());
        let clock = Clock(Instant::now());
        let (mut ws, _) = tokio_tungstenite::connect_async(url)
            .await
            .map_err(|e| format!("{name}: {url}: {e}"))?;
        send(&mut ws, &mut client).await?;
        let why = loop {
            let got = tokio::time::timeout(
                Duration::from_secs(10),
                receive(&mut ws, &mut client, clock),
            )
            .await
            .map_err(|_| format!("{name}: no welcome within 10 s"))?;
            if !got.map_err(|e| format!("{name}: {e}"))? {
                return Err(format!("{name}: the server closed before its welcome"));
            }
            if client.session().is_some() {
                send(&mut ws, &mut client).await?;
                return Ok((ws, client, clock));
            }
            match client.message() {
                Some(Told::Refused(Refusal::Limit(why))) => break why.clone(),
                Some(Told::Refused(r)) => return Err(format!("{name}: refused: {}", refused(r))),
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

/// Waits for the server's next binary frame and gives it to `client`: false once the
/// socket has closed.
pub async fn receive(
    ws: &mut Socket,
    client: &mut NetClient,
    clock: Clock,
) -> Result<bool, String> {
    loop {
        match ws.next().await {
            None | Some(Err(_)) => return Ok(false),
            Some(Ok(Message::Binary(bytes))) => {
                client.receive(&bytes, clock.ms())?;
                return Ok(true);
            }
            Some(Ok(_)) => {}
        }
    }
}

/// Sends what `client` has queued.
pub async fn send(ws: &mut Socket, client: &mut NetClient) -> Result<(), String> {
    for frame in client.take_outgoing() {
        ws.send(Message::Binary(frame.into()))
            .await
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A refusal as a bot's error says it.
fn refused(r: &Refusal) -> String {
    match r {
        Refusal::Limit(why) => why.clone(),
        other => format!("{other:?}"),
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
