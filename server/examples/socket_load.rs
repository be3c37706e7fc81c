//! Load through real sockets for `cargo xtask bench`: the server in-process on a loopback
//! port, its clients real WebSocket connections that decode and acknowledge every snapshot.
//!
//! 1. One room of `--cars` (16): a host and `cars - 1` `hempster bot` clients, autopilots
//!    driving from the snapshots, in a process of their own as real clients would be (in
//!    the server's process their work on the same two runtime threads tripled the rooms'
//!    p99); `--seconds` (20) of racing after the countdown.
//! 2. `--rooms` (8) rooms of `--room-cars` (8) at once: a host client each (standing on its
//!    grid, acknowledging), the other cars the server's own autopilots.
//!
//! For each: the rooms' tick durations (physics, rules, snapshots encoded and queued; the
//! sockets' writers run on other tasks), exact p50 and p99, and what a client received: bytes
//! a second (WebSocket payloads; add 2 to 4 bytes of framing a frame) and the mean snapshot.
//! One JSON line each: `{"test","rooms","cars_per_room","p50_us","p99_us",
//! "kbit_per_s_down_per_client","snapshot_bytes","deltas"}`.
//!
//! Usage: `cargo run --release -p hempster --example socket_load -- [--cars 16]
//! [--seconds 20] [--rooms 8] [--room-cars 8]`

use futures_util::{SinkExt, StreamExt};
use hempster::catalog::Catalog;
use hempster::metrics::Metrics;
use hempster::{AppState, Limits};
use sim_core::protocol::{
    ClientMessage, PROTOCOL_VERSION, ServerMessage, decode_server, encode_client,
};
use sim_core::snapshot::{CLIENT_HISTORY, SnapshotHistory};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

fn arg_str(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1).cloned())
}

fn arg(name: &str, default: u32) -> u32 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1))
        .map_or(default, |v| v.parse().expect("a whole number"))
}

async fn send(ws: &mut Ws, m: &ClientMessage) {
    ws.send(Message::Binary(encode_client(m).into()))
        .await
        .expect("the server is up");
}

async fn next(ws: &mut Ws) -> Option<(ServerMessage, usize)> {
    loop {
        match ws.next().await? {
            Ok(Message::Binary(b)) => return Some((decode_server(&b).ok()?, b.len())),
            Ok(_) => continue,
            Err(_) => return None,
        }
    }
}

/// A host: creates a room of `cars` on the ring and returns its socket and code.
async fn host(addr: SocketAddr, cars: u8) -> (Ws, String) {
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .expect("connects");
    send(
        &mut ws,
        &ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: "Host".into(),
            session: None,
        },
    )
    .await;
    send(
        &mut ws,
        &ClientMessage::CreateRoom {
            track: "ring".into(),
            laps: 20,
            max_players: cars,
            car: "p917".into(),
        },
    )
    .await;
    loop {
        if let Some((ServerMessage::Lobby { code, .. }, _)) = next(&mut ws).await {
            return (ws, code);
        }
    }
}

/// What a host received while racing: (bytes, seconds, snapshots, snapshot bytes, deltas).
async fn watch(mut ws: Ws, seconds: f64) -> (u64, f64, u64, u64, u64) {
    let mut history = SnapshotHistory::new(CLIENT_HISTORY);
    let mut grid = Vec::new();
    let (mut bytes, mut snapshots, mut snapshot_bytes, mut deltas) = (0u64, 0u64, 0u64, 0u64);
    let mut since: Option<Instant> = None;
    while since.is_none_or(|t| t.elapsed().as_secs_f64() < seconds) {
        let Some((message, size)) = next(&mut ws).await else {
            break;
        };
        match message {
            ServerMessage::Countdown { grid: g, .. } => grid = g,
            ServerMessage::CarRemoved { id } => grid.retain(|&c| c != id),
            ServerMessage::Snapshot {
                seq,
                tick,
                baseline,
                reference,
                cars,
                ..
            } => {
                let reference = glam::IVec3::from_array(reference);
                if history
                    .receive(seq, tick, baseline, reference, &cars, &grid)
                    .is_some()
                {
                    send(&mut ws, &ClientMessage::Ack { snapshot: seq }).await;
                }
                // Count from the first snapshot: the countdown is racing traffic too.
                if since.is_none() {
                    since = Some(Instant::now());
                    continue;
                }
                snapshots += 1;
                snapshot_bytes += size as u64;
                deltas += u64::from(baseline.is_some());
            }
            _ => {}
        }
        if since.is_some() {
            bytes += size as u64;
        }
    }
    let elapsed = since.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let _ = ws.close(None).await;
    (bytes, elapsed, snapshots, snapshot_bytes, deltas)
}

fn percentiles(metrics: &Metrics) -> (f64, f64) {
    let mut log = std::mem::take(&mut *metrics.tick_log.as_ref().unwrap().lock().unwrap());
    if let Ok(skip) = std::env::var("SKIP") {
        let k: usize = skip.parse().unwrap();
        let w: Vec<f32> = log.iter().skip(k).cloned().collect();
        let mut m = w.clone();
        m.sort_by(f32::total_cmp);
        eprintln!(
            "after {k}: p99 {} max {} first-k max {}",
            m[(m.len() - 1) * 99 / 100] * 1e6,
            m[m.len() - 1] * 1e6,
            log.iter().take(k).cloned().fold(0.0f32, f32::max) * 1e6
        );
    }
    log.sort_by(f32::total_cmp);
    let at = |q: f64| f64::from(log[((log.len() - 1) as f64 * q) as usize]) * 1e6;
    if log.is_empty() {
        (0.0, 0.0)
    } else {
        (at(0.5), at(0.99))
    }
}

fn report(
    test: &str,
    rooms: u32,
    cars: u32,
    metrics: &Metrics,
    seen: &[(u64, f64, u64, u64, u64)],
) {
    let (p50, p99) = percentiles(metrics);
    let bytes: f64 =
        seen.iter().map(|s| s.0 as f64 / s.1.max(1e-9)).sum::<f64>() / seen.len() as f64;
    let snapshots: u64 = seen.iter().map(|s| s.2).sum();
    let snapshot_bytes: u64 = seen.iter().map(|s| s.3).sum();
    let deltas: u64 = seen.iter().map(|s| s.4).sum();
    println!(
        "{}",
        serde_json::json!({
            "test": test,
            "rooms": rooms,
            "cars_per_room": cars,
            "p50_us": (p50 * 10.0).round() / 10.0,
            "p99_us": (p99 * 10.0).round() / 10.0,
            "kbit_per_s_down_per_client": (bytes * 8.0 / 100.0).round() / 10.0,
            "snapshot_bytes": (snapshot_bytes as f64 / snapshots.max(1) as f64 * 10.0).round() / 10.0,
            "deltas": (deltas as f64 / snapshots.max(1) as f64 * 1000.0).round() / 1000.0,
        })
    );
}

async fn server() -> (SocketAddr, Arc<Metrics>) {
    let mut catalog = Catalog::default();
    let (ring, _) = sim_core::track::glb::read(
        "ring",
        &std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/tracks/ring.glb"
        ))
        .expect("the ring"),
    )
    .expect("a track");
    catalog.add_track("ring".into(), ring);
    catalog.add_builtin_cars();
    let mut state = AppState::new(
        catalog,
        Limits::default(),
        hempster::store::Store::in_memory().expect("a database"),
    );
    state.metrics = Arc::new(Metrics::recording());
    let metrics = state.metrics.clone();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("a port");
    let addr = listener.local_addr().expect("bound");
    tokio::spawn(async move {
        hempster::listener::serve(listener, state, std::future::pending())
            .await
            .expect("serving")
    });
    (addr, metrics)
}

#[tokio::main]
async fn main() {
    if let Some(url) = arg_str("--bots-for") {
        let stats = hempster::bot::run(hempster::bot::BotConfig {
            url,
            room: arg_str("--room").expect("--room"),
            count: arg("--count", 15),
            seconds: Some(f64::from(arg("--seconds", 30))),
            car: "p917".into(),
            tracks: concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks").into(),
        })
        .await
        .expect("bots ran");
        let undecoded: u64 = stats.iter().map(|s| s.undecoded).sum();
        assert_eq!(undecoded, 0, "every snapshot decoded");
        return;
    }
    let cars = arg("--cars", 16);
    let seconds = f64::from(arg("--seconds", 20));
    let rooms = arg("--rooms", 8);
    let room_cars = arg("--room-cars", 8);

    // 1. One room, every car a real client.
    let (addr, metrics) = server().await;
    let (mut ws, code) = host(addr, cars as u8).await;
    // The bots: this program again, in bot mode.
    let mut bots = std::process::Command::new(std::env::current_exe().expect("this program"))
        .args(["--bots-for", &format!("ws://{addr}/ws"), "--room", &code])
        .args(["--count", &(cars - 1).to_string()])
        .args(["--seconds", &(seconds as u32 + 10).to_string()])
        .spawn()
        .expect("the bot process");
    // Start once every bot is in and ready.
    loop {
        if let Some((ServerMessage::Lobby { players, .. }, _)) = next(&mut ws).await
            && players.len() == cars as usize
            && players.iter().filter(|p| p.ready).count() == cars as usize - 1
        {
            break;
        }
    }
    send(&mut ws, &ClientMessage::Start).await;
    metrics.tick_log.as_ref().unwrap().lock().unwrap().clear();
    let seen = watch(ws, seconds).await;
    let _ = bots.wait();
    report("one_room_sockets", 1, cars, &metrics, &[seen]);

    // 2. Many rooms at once.
    let (addr, metrics) = server().await;
    let mut hosts = Vec::new();
    for _ in 0..rooms {
        let (mut ws, _) = host(addr, room_cars as u8).await;
        send(
            &mut ws,
            &ClientMessage::SetBots {
                count: room_cars as u8 - 1,
            },
        )
        .await;
        loop {
            if let Some((ServerMessage::Lobby { players, .. }, _)) = next(&mut ws).await
                && players.len() == room_cars as usize
            {
                break;
            }
        }
        hosts.push(ws);
    }
    for ws in &mut hosts {
        send(ws, &ClientMessage::Start).await;
    }
    metrics.tick_log.as_ref().unwrap().lock().unwrap().clear();
    let watchers: Vec<_> = hosts
        .into_iter()
        .map(|ws| tokio::spawn(watch(ws, seconds.min(15.0))))
        .collect();
    let mut seen = Vec::new();
    for w in watchers {
        seen.push(w.await.expect("a watcher"));
    }
    report("many_rooms", rooms, room_cars, &metrics, &seen);
    tokio::time::sleep(Duration::from_millis(100)).await;
}
