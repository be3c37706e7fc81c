//! Load through real sockets for `cargo xtask bench`: the server in-process on a loopback
//! port, its clients real WebSocket connections that decode and acknowledge every snapshot
//! (sim-core's `NetClient`, as the page and `hempster bot` run it).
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

use hempster::bot::{self, Clock, Socket};
use hempster::catalog::Catalog;
use hempster::metrics::Metrics;
use hempster::{AppState, Limits};
use sim_core::client::{ClientStats, NetClient, Want};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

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

/// A host: creates a room of `cars` on the ring; its socket and client once the lobby
/// gives the room's code.
async fn host(addr: SocketAddr, cars: u8) -> (Socket, NetClient, Clock) {
    let want = Want::Create {
        track: "ring".into(),
        laps: 20,
        max_players: cars,
    };
    let (mut ws, mut client, clock) =
        bot::connect(&format!("ws://{addr}/ws"), "Host", "p917", want)
            .await
            .expect("welcomed");
    until(&mut ws, &mut client, clock, |c| c.room().is_some()).await;
    (ws, client, clock)
}

/// Sends what the client has queued and receives (answering) until `done`.
async fn until(
    ws: &mut Socket,
    client: &mut NetClient,
    clock: Clock,
    done: impl Fn(&NetClient) -> bool,
) {
    loop {
        bot::send(ws, client).await.expect("the server is up");
        if done(client) {
            return;
        }
        assert!(
            bot::receive(ws, client, clock)
                .await
                .expect("a frame the client reads"),
            "the server closed"
        );
    }
}

/// What a host received while racing, from the first snapshot on for `seconds`: (bytes,
/// seconds, snapshots, snapshot bytes, deltas).
async fn watch(
    mut ws: Socket,
    mut client: NetClient,
    clock: Clock,
    seconds: f64,
) -> (u64, f64, u64, u64, u64) {
    // Counted from the first snapshot: the countdown is racing traffic too.
    let mut from: Option<(ClientStats, Instant)> = None;
    while from.is_none_or(|(_, t)| t.elapsed().as_secs_f64() < seconds) {
        // What is queued (the start, the acknowledgements) before waiting for more.
        let _ = bot::send(&mut ws, &mut client).await;
        if !bot::receive(&mut ws, &mut client, clock)
            .await
            .unwrap_or(false)
        {
            break;
        }
        if from.is_none() && client.stats().snapshots > 0 {
            from = Some((client.stats(), Instant::now()));
        }
    }
    let _ = ws.close(None).await;
    let Some((a, t)) = from else {
        return (0, 0.0, 0, 0, 0);
    };
    let b = client.stats();
    (
        b.bytes - a.bytes,
        t.elapsed().as_secs_f64(),
        b.snapshots - a.snapshots,
        b.snapshot_bytes - a.snapshot_bytes,
        b.deltas - a.deltas,
    )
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
        // Every room's host connects from this one address.
        Limits {
            rooms_per_address: usize::MAX,
            ..Limits::default()
        },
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
    let (mut ws, mut client, clock) = host(addr, cars as u8).await;
    let code = client.room().expect("a room").to_string();
    // The bots: this program again, in bot mode.
    let mut bots = std::process::Command::new(std::env::current_exe().expect("this program"))
        .args(["--bots-for", &format!("ws://{addr}/ws"), "--room", &code])
        .args(["--count", &(cars - 1).to_string()])
        .args(["--seconds", &(seconds as u32 + 10).to_string()])
        .spawn()
        .expect("the bot process");
    // Start once every bot is in and ready.
    until(&mut ws, &mut client, clock, |c| {
        c.players().len() == cars as usize
            && c.players().iter().filter(|p| p.ready).count() == cars as usize - 1
    })
    .await;
    client.start(true);
    metrics.tick_log.as_ref().unwrap().lock().unwrap().clear();
    let seen = watch(ws, client, clock, seconds).await;
    let _ = bots.wait();
    report("one_room_sockets", 1, cars, &metrics, &[seen]);

    // 2. Many rooms at once.
    let (addr, metrics) = server().await;
    let mut hosts = Vec::new();
    for _ in 0..rooms {
        let (mut ws, mut client, clock) = host(addr, room_cars as u8).await;
        client.set_bots(room_cars as u8 - 1);
        until(&mut ws, &mut client, clock, |c| {
            c.players().len() == room_cars as usize
        })
        .await;
        hosts.push((ws, client, clock));
    }
    for (ws, client, _) in &mut hosts {
        client.start(true);
        bot::send(ws, client).await.expect("the server is up");
    }
    metrics.tick_log.as_ref().unwrap().lock().unwrap().clear();
    let watchers: Vec<_> = hosts
        .into_iter()
        .map(|(ws, client, clock)| tokio::spawn(watch(ws, client, clock, seconds.min(15.0))))
        .collect();
    let mut seen = Vec::new();
    for w in watchers {
        seen.push(w.await.expect("a watcher"));
    }
    report("many_rooms", rooms, room_cars, &metrics, &seen);
    tokio::time::sleep(Duration::from_millis(100)).await;
}
