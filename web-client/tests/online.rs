//! The online client's state machine against a real `hempster` server in-process, over
//! real WebSockets: a host and a second player race; each sees the other's car move; each
//! predicts its own.

use futures_util::{SinkExt, StreamExt};
use hempster::catalog::Catalog;
use hempster::{AppState, Limits, app};
use sim_core::input::DriverInput;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use web_client::online::{Online, Want};

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

fn ring() -> sim_core::track::Track {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
    sim_core::track::glb::read("ring", &std::fs::read(path).unwrap())
        .unwrap()
        .0
}

async fn server() -> std::net::SocketAddr {
    let mut catalog = Catalog::default();
    catalog.add_track("ring".into(), ring());
    catalog.add_builtin_cars();
    let state = AppState::new(
        catalog,
        Limits::default(),
        hempster::store::Store::in_memory().unwrap(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { axum::serve(listener, app(state)).await.unwrap() });
    addr
}

/// Sends what the client queued and hands it what has arrived, for up to `wait`.
async fn pump(ws: &mut Ws, client: &mut Online, t0: Instant, wait: Duration) {
    for frame in client.take_outgoing() {
        ws.send(Message::Binary(frame.into())).await.unwrap();
    }
    let until = tokio::time::Instant::now() + wait;
    while let Ok(Some(Ok(frame))) = tokio::time::timeout_at(until, ws.next()).await {
        if let Message::Binary(bytes) = frame {
            let now = t0.elapsed().as_secs_f64() * 1000.0;
            client.receive(&bytes, now).unwrap();
        }
    }
    for frame in client.take_outgoing() {
        ws.send(Message::Binary(frame.into())).await.unwrap();
    }
}

async fn connect(addr: std::net::SocketAddr) -> Ws {
    tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .unwrap()
        .0
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_players_each_see_the_other_drive_and_predict_their_own_car() {
    let addr = server().await;
    let t0 = Instant::now();
    let short = Duration::from_millis(20);
    let mut host = Online::new(
        "Ada",
        "p917",
        Want::Create {
            track: "ring".into(),
            laps: 1,
            max_players: 4,
        },
    );
    let mut ws_a = connect(addr).await;
    while host.state(0.0).room.is_none() {
        pump(&mut ws_a, &mut host, t0, short).await;
    }
    let code = host.state(0.0).room.unwrap();
    assert!(host.state(0.0).host);
    let mut bob = Online::new("<b>Bob</b>", "hatch", Want::Join(code.clone()));
    let mut ws_b = connect(addr).await;
    // Bob is made ready by his client; the host sees both.
    loop {
        pump(&mut ws_a, &mut host, t0, short).await;
        pump(&mut ws_b, &mut bob, t0, short).await;
        let s = host.state(0.0);
        if s.players.len() == 2 && s.players.iter().any(|p| p.name == "<b>Bob</b>" && p.ready) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "{s:?}");
    }
    assert_eq!(bob.track_name(), Some("ring"));
    host.set_track(ring());
    bob.set_track(ring());
    host.start();
    // The countdown (3 s) and 4 s of racing, both flat out, at about 120 Hz of page frames.
    let full = DriverInput {
        throttle: 1.0,
        ..Default::default()
    };
    let mut start_positions = None;
    while t0.elapsed() < Duration::from_secs(30) {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        host.step(now, full);
        bob.step(now, full);
        pump(&mut ws_a, &mut host, t0, Duration::from_millis(4)).await;
        pump(&mut ws_b, &mut bob, t0, Duration::from_millis(4)).await;
        let (a, b) = (host.state(now), bob.state(now));
        // The countdown counts down from 3 s.
        assert!((0.0..=3.05).contains(&a.countdown_s), "{}", a.countdown_s);
        if start_positions.is_none() && a.cars.len() == 2 && b.cars.len() == 2 {
            start_positions = Some((a.cars[1].position, b.cars[0].position));
        }
        // A room's race clock starts at 0 with the countdown: Go is tick 360.
        if a.phase == "racing" && a.tick > 360 + 4 * 120 {
            break;
        }
    }
    let now = t0.elapsed().as_secs_f64() * 1000.0;
    let (a, b) = (host.state(now), bob.state(now));
    assert_eq!((a.phase, b.phase), ("racing", "racing"), "{a:?}");
    let (bob_start, ada_start) = start_positions.expect("both saw both cars");
    let moved = |p: [f64; 3], q: [f64; 3]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    // Each sees the other car well down the road (4 s flat out: tens of metres).
    assert!(
        moved(a.cars[1].position, bob_start) > 20.0,
        "Ada sees Bob at {:?}",
        a.cars[1]
    );
    assert!(
        moved(b.cars[0].position, ada_start) > 20.0,
        "Bob sees Ada at {:?}",
        b.cars[0]
    );
    // Each predicts its own car ahead of the server's clock, and the corrections are small.
    for s in [&a, &b] {
        assert!(s.predicted_tick > s.tick, "{} {}", s.predicted_tick, s.tick);
        assert!(s.worst_correction_m < 0.5, "{} m", s.worst_correction_m);
    }
    println!(
        "corrections: Ada {} (worst {:.4} m), Bob {} (worst {:.4} m); lead {} and {} ticks",
        a.corrections,
        a.worst_correction_m,
        b.corrections,
        b.worst_correction_m,
        host.lead(),
        bob.lead()
    );
    // Both rank the cars alike, the pole sitter (same car, same throttle) still ahead; the
    // lap clock runs from Go on the server's clock.
    for s in [&a, &b] {
        let ranks: Vec<u32> = s.cars.iter().map(|c| c.rank).collect();
        assert_eq!(ranks, [1, 2], "{:?}", s.cars);
        assert_eq!(s.laps, 1);
        assert_eq!(s.best_lap_s, None);
        let since_go = (s.tick as f64 - 360.0) / 120.0;
        assert!(
            (s.lap_time_s - since_go).abs() < 0.1,
            "{} s vs {since_go} s",
            s.lap_time_s
        );
    }
    assert_eq!((a.player, b.player), (Some(0), Some(1)));
    // Names are data: Bob's markup arrives as he typed it, for the page to show as text.
    assert!(a.cars.iter().any(|c| c.name == "<b>Bob</b>"));
}
