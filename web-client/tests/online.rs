//! The online client's state machine against a real `hempster` server in-process, over
//! real WebSockets: a host and a second player race; each sees the other's car move; each
//! predicts its own.

use futures_util::{SinkExt, StreamExt};
use hempster::catalog::Catalog;
use hempster::{AppState, Limits};
use sim_core::client::{NetClient, Want};
use sim_core::input::DriverInput;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use web_client::hud::HudState;
use web_client::online::{hud, sample};
use web_client::telemetry::{CHANNELS, Trace};

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

fn ring() -> sim_core::track::Track {
    sim_core::track::builtin_track("ring").unwrap()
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
    tokio::spawn(async move {
        hempster::listener::serve(listener, state, std::future::pending())
            .await
            .unwrap()
    });
    addr
}

/// Sends what the client queued and hands it what has arrived, for up to `wait`.
async fn pump(ws: &mut Ws, client: &mut NetClient, t0: Instant, wait: Duration) {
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
    let mut host = NetClient::new(
        "Ada",
        "p917",
        Want::Create {
            track: "ring".into(),
            laps: 1,
            max_players: 4,
        },
    );
    let mut ws_a = connect(addr).await;
    while hud(&host, 0.0, None).room.is_none() {
        pump(&mut ws_a, &mut host, t0, short).await;
    }
    let code = hud(&host, 0.0, None).room.unwrap();
    assert!(hud(&host, 0.0, None).host);
    let mut bob = NetClient::new("<b>Bob</b>", "hatch", Want::Join(code.clone()));
    let mut ws_b = connect(addr).await;
    // Bob says he is ready once in the lobby; the host sees both.
    let mut asked = false;
    loop {
        pump(&mut ws_a, &mut host, t0, short).await;
        pump(&mut ws_b, &mut bob, t0, short).await;
        if !asked && bob.you().is_some() {
            asked = true;
            bob.set_ready(true);
        }
        let s = hud(&host, 0.0, None);
        if s.players.len() == 2 && s.players.iter().any(|p| p.name == "<b>Bob</b>" && p.ready) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "{s:?}");
    }
    assert_eq!(bob.track_name(), Some("ring"));
    host.set_track(ring()).unwrap();
    bob.set_track(ring()).unwrap();
    host.start(false);
    // The countdown (3 s) and 4 s of racing, both flat out, at about 120 Hz of page frames.
    let mut full = DriverInput {
        throttle: 1.0,
        ..Default::default()
    };
    let mut start_positions = None;
    // Ada's telemetry of her own car, and of Bob's as her snapshots show it.
    let (mut own, mut seen) = (Trace::default(), Trace::default());
    while t0.elapsed() < Duration::from_secs(30) {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        host.step(now, &mut full);
        bob.step(now, &mut full);
        pump(&mut ws_a, &mut host, t0, Duration::from_millis(4)).await;
        pump(&mut ws_b, &mut bob, t0, Duration::from_millis(4)).await;
        let (a, b) = (hud(&host, now, None), hud(&bob, now, None));
        if a.phase == "racing" && a.cars.len() == 2 {
            sample(&host, now, a.cars[0].id, &mut own);
            sample(&host, now, a.cars[1].id, &mut seen);
        }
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
    let (a, b) = (hud(&host, now, None), hud(&bob, now, None));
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

    // Her own car's telemetry has what she pressed; Bob's, only what a snapshot carries:
    // his speed and his car speeding up (flat out from the grid: well under the tyres'
    // 1.2 g, well over nothing), not his pedals.
    let channel = |t: &Trace, name: &str| {
        let k = CHANNELS.iter().position(|c| c.0 == name).unwrap();
        let rows = t.rows(0);
        rows.chunks(CHANNELS.len())
            .map(|r| r[k])
            .collect::<Vec<f32>>()
    };
    let (n_own, n_seen) = (own.span().1, seen.span().1);
    assert!(n_own > 100 && n_seen > 100, "{n_own} {n_seen}");
    assert!(channel(&own, "throttle").iter().all(|&v| v == 100.0));
    assert!(channel(&seen, "throttle").iter().all(|v| v.is_nan()));
    let speed = channel(&seen, "speed");
    assert!(speed.last().unwrap() > &40.0, "{:?}", speed.last());
    let along = channel(&seen, "accel_long");
    let mean = along.iter().sum::<f32>() / along.len() as f32;
    assert!(
        (0.1..1.2).contains(&mean),
        "Bob's mean acceleration {mean} g"
    );
    // Past the line (the grid is behind it) and on round the lap.
    let distance = channel(&seen, "distance");
    assert!(distance.last().unwrap() > &5.0, "{:?}", distance.last());
    assert!(
        distance.windows(2).all(|w| w[1] >= w[0] - 0.5),
        "{distance:?}"
    );
}

/// A room on the ring with a client a name in `names`, the first hosting, the others
/// ready, the track loaded; the sockets in the same order.
async fn room(
    addr: std::net::SocketAddr,
    t0: Instant,
    names: &[&str],
) -> (Vec<NetClient>, Vec<Ws>, String) {
    let short = Duration::from_millis(20);
    let mut clients = vec![NetClient::new(
        names[0],
        "p917",
        Want::Create {
            track: "ring".into(),
            laps: 3,
            max_players: 8,
        },
    )];
    let mut sockets = vec![connect(addr).await];
    while hud(&clients[0], 0.0, None).room.is_none() {
        pump(&mut sockets[0], &mut clients[0], t0, short).await;
    }
    let code = hud(&clients[0], 0.0, None).room.unwrap();
    for name in &names[1..] {
        clients.push(NetClient::new(name, "p917", Want::Join(code.clone())));
        sockets.push(connect(addr).await);
    }
    let mut asked = vec![false; names.len()];
    loop {
        for (k, (ws, c)) in sockets.iter_mut().zip(clients.iter_mut()).enumerate() {
            pump(ws, c, t0, short).await;
            if k > 0 && !asked[k] && c.you().is_some() {
                asked[k] = true;
                c.set_ready(true);
            }
        }
        let s = hud(&clients[0], 0.0, None);
        if s.players.len() == names.len() && s.players.iter().all(|p| p.ready || p.host) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "{s:?}");
    }
    for c in &mut clients {
        c.set_track(ring()).unwrap();
    }
    (clients, sockets, code)
}

/// Ada stands on pole; Cy beside her; Bob, on the slot 8 m straight behind Ada, goes flat
/// out into her. The corrections of Ada's and Bob's own cars (count, largest, m) over the
/// countdown and 4 s after Go, with the other cars in each prediction or without.
async fn push(predict_others: bool) -> [(u32, f64); 2] {
    let addr = server().await;
    let t0 = Instant::now();
    let (mut clients, mut sockets, _) = room(addr, t0, &["Ada", "Cy", "Bob"]).await;
    for c in &mut clients {
        c.set_predict_others(predict_others);
    }
    clients[0].start(false);
    let full = DriverInput {
        throttle: 1.0,
        ..Default::default()
    };
    loop {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        for (k, c) in clients.iter_mut().enumerate() {
            c.step(now, &mut if k == 2 { full } else { DriverInput::default() });
        }
        for (ws, c) in sockets.iter_mut().zip(clients.iter_mut()) {
            pump(ws, c, t0, Duration::from_millis(3)).await;
        }
        let s = hud(&clients[0], now, None);
        if s.phase == "racing" && s.tick > 360 + 4 * 120 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "{s:?}");
    }
    let now = t0.elapsed().as_secs_f64() * 1000.0;
    let (ada, bob) = (hud(&clients[0], now, None), hud(&clients[2], now, None));
    // The push happened: Ada, who never touched a pedal, was shoved metres down the road.
    let ada_car = &bob.cars[0];
    let start = ring().start_slots[0].position;
    let shoved =
        ((ada_car.position[0] - start.x).powi(2) + (ada_car.position[1] - start.y).powi(2)).sqrt();
    assert!(shoved > 2.0, "Ada moved {shoved} m");
    [
        (ada.corrections, ada.worst_correction_m),
        (bob.corrections, bob.worst_correction_m),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_push_between_two_cars_is_predicted_with_the_other_cars_in_the_prediction() {
    let without = push(false).await;
    let with = push(true).await;
    println!(
        "own-car corrections in a push (count, largest m): without the others Ada {:?} Bob {:?}; with them Ada {:?} Bob {:?}",
        without[0], without[1], with[0], with[1]
    );
    // Measured here: without, 77-87 corrections each of up to 0.23-0.27 m; with, 5-10 of
    // at most 12 mm. The push needs the other car in the prediction; without it, it
    // arrives as a string of decimetre corrections.
    for k in 0..2 {
        assert!(without[k].1 > 0.05, "without: {without:?}");
        assert!(with[k].1 < 0.05, "with: {with:?}");
        assert!(2 * with[k].0 < without[k].0, "{with:?} vs {without:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_player_who_reloads_mid_race_drives_on_in_the_same_car_and_place() {
    let addr = server().await;
    let t0 = Instant::now();
    let (mut clients, mut sockets, code) = room(addr, t0, &["Ada", "Bob"]).await;
    clients[0].start(false);
    let full = DriverInput {
        throttle: 1.0,
        ..Default::default()
    };
    // Both flat out until 2 s after Go.
    let drive = |clients: &mut Vec<NetClient>, now: f64| {
        for c in clients.iter_mut() {
            c.step(now, &mut { full });
        }
    };
    loop {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        drive(&mut clients, now);
        for (ws, c) in sockets.iter_mut().zip(clients.iter_mut()) {
            pump(ws, c, t0, Duration::from_millis(3)).await;
        }
        if hud(&clients[1], now, None).tick > 360 + 2 * 120 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(20));
    }
    let now = t0.elapsed().as_secs_f64() * 1000.0;
    let before = hud(&clients[1], now, None);
    let token = clients[1].session();
    assert!(token.is_some());
    // The reload: the page and its socket are gone; a new page with the tab's session.
    drop(sockets.pop());
    clients.pop();
    let mut bob = NetClient::with_session("Bob", "p917", Want::Join(code), token);
    let mut ws = connect(addr).await;
    let mut resumed = None;
    let mut loaded = false;
    while t0.elapsed() < Duration::from_secs(30) {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        clients[0].step(now, &mut { full });
        bob.step(now, &mut { full });
        pump(
            &mut sockets[0],
            &mut clients[0],
            t0,
            Duration::from_millis(3),
        )
        .await;
        pump(&mut ws, &mut bob, t0, Duration::from_millis(3)).await;
        if bob.track_name().is_some() && !loaded {
            // The page loads the track the lobby names.
            bob.set_track(ring()).unwrap();
            loaded = true;
        }
        let s = hud(&bob, now, None);
        if resumed.is_none() && s.phase == "racing" && s.predicted_tick > s.tick {
            resumed = Some(s.clone());
        }
        if let Some(r) = &resumed
            && s.tick > r.tick + 2 * 120
        {
            break;
        }
    }
    let now = t0.elapsed().as_secs_f64() * 1000.0;
    let resumed = resumed
        .unwrap_or_else(|| panic!("Bob's page did not race again: {:?}", hud(&bob, now, None)));
    let after = hud(&bob, now, None);
    // The same car, taken from where the server had it (one resync), not from the grid.
    assert_eq!(after.you, before.you);
    assert_eq!(after.resyncs, 1);
    assert!(after.message.is_none(), "{:?}", after.message);
    let me = |s: &HudState| s.cars[s.player.unwrap()].clone();
    let dist = |p: [f64; 3], q: [f64; 3]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    assert!(
        dist(me(&resumed).position, me(&before).position) > 1.0,
        "taken back down the road, not on the grid"
    );
    // And he drives on: 2 s flat out from there.
    assert!(
        dist(me(&after).position, me(&resumed).position) > 10.0,
        "{:?}",
        me(&after)
    );
    assert!(me(&after).speed_kmh > me(&before).speed_kmh);
    // Ada never lost him: still Bob, never "Car 1".
    let ada = hud(&clients[0], now, None);
    assert!(ada.cars.iter().any(|c| c.name == "Bob"), "{:?}", ada.cars);
    assert_eq!(ada.cars.len(), 2);
}

/// A TCP proxy on loopback in front of `server`: every chunk each way is held `delay`, and
/// one in `1 / loss` is held a retransmission timeout (200 ms, Linux's least) and a round
/// trip more, with everything behind it, as TCP delivers a lost segment's bytes: in order,
/// late. Returns the proxy's address.
async fn lossy_link(
    server: std::net::SocketAddr,
    delay: Duration,
    loss: f64,
) -> std::net::SocketAddr {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        while let Ok((client, _)) = listener.accept().await {
            let upstream = tokio::net::TcpStream::connect(server).await.unwrap();
            let (cr, cw) = client.into_split();
            let (ur, uw) = upstream.into_split();
            for (mut from, mut to) in [
                (
                    Box::new(cr) as Box<dyn tokio::io::AsyncRead + Unpin + Send>,
                    Box::new(uw) as Box<dyn tokio::io::AsyncWrite + Unpin + Send>,
                ),
                (Box::new(ur), Box::new(cw)),
            ] {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let mut rng = seed;
                let (tx, mut rx) =
                    tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, Vec<u8>)>();
                tokio::spawn(async move {
                    let mut last = tokio::time::Instant::now();
                    let mut buf = vec![0u8; 64 * 1024];
                    while let Ok(n) = from.read(&mut buf).await {
                        if n == 0 {
                            break;
                        }
                        rng = rng
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        let lost = ((rng >> 11) as f64 / (1u64 << 53) as f64) < loss;
                        let mut at = (tokio::time::Instant::now() + delay).max(last);
                        if lost {
                            at += Duration::from_millis(200) + 2 * delay;
                        }
                        last = at;
                        if tx.send((at, buf[..n].to_vec())).is_err() {
                            break;
                        }
                    }
                });
                tokio::spawn(async move {
                    while let Some((at, bytes)) = rx.recv().await {
                        tokio::time::sleep_until(at).await;
                        if to.write_all(&bytes).await.is_err() {
                            break;
                        }
                    }
                });
            }
        }
    });
    addr
}

/// Two players race the ring, each driven by an autopilot reading its own prediction,
/// through a link that adds 50 ms each way and loses 1 % of its segments; the corrections
/// of each one's own car per minute (count, largest). For the note on the netcode, not
/// for CI: `cargo test -p web-client --test online -- --ignored lossy --nocapture`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn own_car_corrections_per_minute_over_a_lossy_link() {
    for predict_others in [false, true] {
        println!("the other car in the prediction: {predict_others}");
        corrections_over_a_lossy_link(predict_others).await;
    }
}

async fn corrections_over_a_lossy_link(predict_others: bool) {
    use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView};
    use sim_core::progress::DriveLine;
    let server = server().await;
    let addr = lossy_link(server, Duration::from_millis(50), 0.01).await;
    let t0 = Instant::now();
    let (mut clients, mut sockets, _) = room(addr, t0, &["Ada", "Bob"]).await;
    for c in &mut clients {
        c.set_predict_others(predict_others);
    }
    clients[0].start(false);
    let mut pilots: Vec<Option<Autopilot>> = vec![None, None];
    let line = DriveLine::new(ring().drive_line.clone());
    let minute = 60.0;
    let mut go_at = None;
    loop {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        for (c, pilot) in clients.iter_mut().zip(pilots.iter_mut()) {
            let input = match c.prediction() {
                Some((world, me)) => {
                    let p = pilot.get_or_insert_with(|| {
                        Autopilot::for_car(world, me, line.clone(), AutopilotTuning::default())
                    });
                    CarView::of(world, me).map_or_else(DriverInput::default, |v| p.drive(&v))
                }
                None => DriverInput::default(),
            };
            c.step(now, &mut { input });
        }
        for (ws, c) in sockets.iter_mut().zip(clients.iter_mut()) {
            pump(ws, c, t0, Duration::from_millis(3)).await;
        }
        let s = hud(&clients[0], now, None);
        if s.phase == "racing" && go_at.is_none() {
            go_at = Some(now);
        }
        if go_at.is_some_and(|g| now - g > minute * 1000.0) || s.phase == "results" {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120));
    }
    let now = t0.elapsed().as_secs_f64() * 1000.0;
    let raced = (now - go_at.unwrap()) / 1000.0;
    for c in &clients {
        let s = hud(c, now, None);
        let me = &s.cars[s.player.unwrap()];
        println!(
            "{}: {:.0} corrections a minute, largest {:.3} m, {} resyncs, lead {} ticks, {:.0} s raced, {:.0} km/h at the end",
            me.name,
            f64::from(s.corrections) * 60.0 / raced,
            s.worst_correction_m,
            s.resyncs,
            c.lead(),
            raced,
            me.speed_kmh
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_player_sees_the_other_cars_brake_lights_light_while_its_driver_brakes() {
    use web_client::online::lights;
    let addr = server().await;
    let t0 = Instant::now();
    let (mut clients, mut sockets, _) = room(addr, t0, &["Ada", "Bob"]).await;
    clients[0].start(false);
    let ada = clients[0].you().unwrap();
    // Ada drives 2 s after Go, then brakes; Bob coasts. What Bob's page lights on Ada's car,
    // on the throttle and on the brake.
    let (mut driving, mut braking) = (Vec::new(), Vec::new());
    while t0.elapsed() < Duration::from_secs(40) {
        let now = t0.elapsed().as_secs_f64() * 1000.0;
        let tick = hud(&clients[1], now, None).tick;
        let on_brake = tick > 360 + 2 * 120;
        let mut ada_input = DriverInput {
            throttle: if on_brake { 0.0 } else { 1.0 },
            brake: if on_brake { 1.0 } else { 0.0 },
            ..Default::default()
        };
        clients[0].step(now, &mut ada_input);
        clients[1].step(now, &mut DriverInput::default());
        for (ws, c) in sockets.iter_mut().zip(clients.iter_mut()) {
            pump(ws, c, t0, Duration::from_millis(4)).await;
        }
        if clients[1].latest(ada).is_some() && tick > 360 + 60 {
            let lit = lights(&clients[1], ada).brake;
            // A snapshot's worth of slack either side of the change.
            if tick < 360 + 2 * 120 - 30 {
                driving.push(lit);
            } else if tick > 360 + 2 * 120 + 30 {
                braking.push(lit);
            }
        }
        if braking.len() > 50 {
            break;
        }
    }
    assert!(
        driving.len() > 20 && driving.iter().all(|&lit| !lit),
        "{driving:?}"
    );
    assert!(
        braking.len() > 50 && braking.iter().all(|&lit| lit),
        "{braking:?}"
    );
    // Ada's own page lights hers from her prediction.
    assert!(lights(&clients[0], ada).brake);
}
