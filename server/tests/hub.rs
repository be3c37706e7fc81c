//! The server in-process on port 0, driven by real WebSocket clients (tokio-tungstenite) and
//! plain HTTP requests: the handshake, the lobby flow, and the reactions to bad input.

mod common;

use common::*;
use futures_util::SinkExt;
use hempster::{AppState, Limits};
use sim_core::protocol::{
    ClientMessage, InputFrame, MAX_CLIENT_FRAME, PROTOCOL_VERSION, Refusal, ServerMessage,
};
use sim_core::snapshot::{CLIENT_HISTORY, SnapshotCars, SnapshotHistory};
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

#[tokio::test]
async fn a_client_of_this_version_is_welcomed_with_distinct_ids() {
    let addr = start(Limits::default()).await;
    let (_a, id_a) = welcomed(addr, "Ada").await;
    let (_b, id_b) = welcomed(addr, "Bob").await;
    assert_ne!(id_a, id_b);
}

#[tokio::test]
async fn another_protocol_version_is_refused_and_closed_with_the_reason() {
    let addr = start(Limits::default()).await;
    let mut ws = connect(addr).await;
    send(
        &mut ws,
        &ClientMessage::Hello {
            version: PROTOCOL_VERSION + 1,
            name: "Ada".into(),
            session: None,
        },
    )
    .await;
    assert_eq!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::Version {
            server: PROTOCOL_VERSION
        })
    );
    assert!(closed(&mut ws).await.contains("protocol version"));
}

#[tokio::test]
async fn garbage_text_and_oversized_frames_close_the_connection() {
    let addr = start(Limits::default()).await;
    let mut ws = connect(addr).await;
    ws.send(Message::Binary(vec![0xff, 0xff, 0xff].into()))
        .await
        .unwrap();
    assert!(closed(&mut ws).await.contains("not a protocol message"));

    let mut ws = connect(addr).await;
    ws.send(Message::Text("hello?".into())).await.unwrap();
    assert_eq!(closed(&mut ws).await, "binary frames only");

    let mut ws = connect(addr).await;
    let _ = ws
        .send(Message::Binary(vec![0u8; MAX_CLIENT_FRAME + 1].into()))
        .await;
    // Refused by the socket's frame limit before any decoding.
    closed(&mut ws).await;

    // The server is unharmed.
    welcomed(addr, "Ada").await;
}

#[tokio::test]
async fn out_of_phase_and_out_of_range_messages_are_refused_but_the_client_stays() {
    let addr = start(Limits::default()).await;
    let mut ws = connect(addr).await;
    // Inputs before the hello.
    send(
        &mut ws,
        &ClientMessage::Inputs {
            first: 0,
            frames: vec![InputFrame::default()],
        },
    )
    .await;
    assert!(matches!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::Protocol(why)) if why.contains("Inputs")
    ));
    // A name too long.
    send(&mut ws, &hello(&"x".repeat(100))).await;
    assert!(matches!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::Protocol(why)) if why.contains("name")
    ));
    // Still connected: a proper hello is welcomed.
    send(&mut ws, &hello("Ada")).await;
    assert!(matches!(recv(&mut ws).await, ServerMessage::Welcome { .. }));
    // Unknown track and car, unknown room.
    send(
        &mut ws,
        &ClientMessage::CreateRoom {
            track: "nowhere".into(),
            laps: 3,
            max_players: 4,
            car: "p917".into(),
        },
    )
    .await;
    assert_eq!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::UnknownTrack)
    );
    send(&mut ws, &create("tractor")).await;
    assert_eq!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::UnknownCar)
    );
    send(&mut ws, &join("ZZZZZ", "p917")).await;
    assert_eq!(
        recv(&mut ws).await,
        ServerMessage::Refused(Refusal::NoSuchRoom)
    );
    send(&mut ws, &ClientMessage::Ping { nonce: 42 }).await;
    assert!(matches!(
        recv(&mut ws).await,
        ServerMessage::Pong { nonce: 42, .. }
    ));
}

#[tokio::test]
async fn players_create_join_ready_and_the_host_role_passes_on() {
    let addr = start(Limits::default()).await;
    let (mut ada, _) = welcomed(addr, "<b>Ada</b>").await;
    send(&mut ada, &create("p917")).await;
    let (code, players, you) = lobby(&mut ada).await;
    assert_eq!(players.len(), 1);
    assert_eq!(you, Some(players[0].id));
    assert!(players[0].host);
    // The name is kept as the text it is.
    assert_eq!(players[0].name, "<b>Ada</b>");

    // The room is listed, over the protocol and over HTTP.
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &ClientMessage::ListRooms).await;
    match recv(&mut bob).await {
        ServerMessage::Rooms(rooms) => {
            assert_eq!(rooms.len(), 1);
            assert_eq!(
                (rooms[0].code.as_str(), rooms[0].players),
                (code.as_str(), 1)
            );
        }
        other => panic!("{other:?}"),
    }
    let api = http_get(addr, "/api/rooms").await;
    assert!(api.contains(&code), "{api}");

    send(&mut bob, &join(&code, "hatch")).await;
    let (_, players, bob_id) = lobby(&mut bob).await;
    assert_eq!(players.len(), 2);
    assert_eq!(lobby(&mut ada).await.1.len(), 2);

    send(&mut bob, &ClientMessage::Ready { ready: true }).await;
    let (_, players, _) = lobby(&mut ada).await;
    let bob_row = players.iter().find(|p| Some(p.id) == bob_id).unwrap();
    assert!(bob_row.ready && !bob_row.host && bob_row.car == "hatch");
    lobby(&mut bob).await;

    // Each car has the room's paint for its id until its player chooses; Bob chooses the
    // 917 in green, and Ada's lobby says so. An unknown car is refused, his kept.
    let bob_row = |players: &[sim_core::protocol::LobbyPlayer]| {
        players
            .iter()
            .find(|p| Some(p.id) == bob_id)
            .cloned()
            .unwrap()
    };
    let defaults = sim_core::protocol::DEFAULT_PAINTS;
    assert_eq!(
        bob_row(&players).paint,
        defaults[bob_id.unwrap() as usize % 8]
    );
    let green = ClientMessage::SetCar {
        car: "p917".into(),
        paint: [0, 255, 0],
    };
    send(&mut bob, &green).await;
    let row = bob_row(&lobby(&mut ada).await.1);
    assert_eq!((row.car.as_str(), row.paint), ("p917", [0, 255, 0]));
    lobby(&mut bob).await;
    let unknown = ClientMessage::SetCar {
        car: "tractor".into(),
        paint: [1, 2, 3],
    };
    send(&mut bob, &unknown).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::UnknownCar)
    );

    // Only the host starts.
    send(&mut bob, &ClientMessage::Start { force: true }).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::NotHost)
    );

    // A spectator sees the players and is none of them.
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &ClientMessage::Spectate { code: code.clone() }).await;
    let (_, players, you) = lobby(&mut cy).await;
    assert_eq!((players.len(), you), (2, None));
    lobby(&mut ada).await;
    lobby(&mut bob).await;

    // The host goes: Bob is host now.
    drop(ada);
    let (_, players, _) = lobby(&mut bob).await;
    assert_eq!(players.len(), 1);
    assert!(players[0].host && Some(players[0].id) == bob_id);
}

#[tokio::test]
async fn a_full_room_and_the_room_limit_refuse_more() {
    let addr = start(Limits {
        max_rooms: 1,
        max_players: 1,
        ..Limits::default()
    })
    .await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::RoomFull)
    );
    send(&mut bob, &create("hatch")).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::TooManyRooms)
    );
}

#[tokio::test]
async fn a_room_closes_when_its_last_member_leaves() {
    let addr = start(Limits::default()).await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    lobby(&mut ada).await;
    assert!(
        http_get(addr, "/metrics")
            .await
            .contains("hempster_rooms 1")
    );
    send(&mut ada, &ClientMessage::Leave).await;
    // The room task ends once it has handled the leave.
    for _ in 0..50 {
        if http_get(addr, "/metrics")
            .await
            .contains("hempster_rooms 0")
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("the room is still open");
}

#[tokio::test]
async fn the_http_api_lists_tracks_cars_and_health() {
    let addr = start(Limits::default()).await;
    assert!(http_get(addr, "/healthz").await.ends_with("ok"));
    let tracks = http_get(addr, "/api/tracks").await;
    assert!(
        tracks.contains("\"name\":\"ring\"") && tracks.contains("\"grid_slots\":64"),
        "{tracks}"
    );
    let cars = http_get(addr, "/api/cars").await;
    assert!(cars.contains("p917") && cars.contains("hatch"), "{cars}");
    let metrics = http_get(addr, "/metrics").await;
    assert!(
        metrics.contains("# TYPE hempster_clients gauge"),
        "{metrics}"
    );
}

/// A bare HTTP/1.1 GET: the response, headers and body.
#[tokio::test]
async fn a_client_that_never_reads_is_dropped_and_the_room_goes_on() {
    let addr = start_with_small_buffers();
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;

    // A spectator on a socket with a tiny receive window, which then stops reading.
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let stream = socket.connect(addr).await.unwrap();
    let stream = tokio_tungstenite::MaybeTlsStream::Plain(stream);
    let (mut slow, _) = tokio_tungstenite::client_async(format!("ws://{addr}/ws"), stream)
        .await
        .unwrap();
    send(&mut slow, &hello("Slow")).await;
    recv(&mut slow).await;
    send(&mut slow, &ClientMessage::Spectate { code }).await;
    lobby(&mut ada).await;

    // The race sends everyone 60 snapshots a second, the slow one included. Ada's own
    // snapshots must keep flowing all along.
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
    while tokio::time::Instant::now() < deadline {
        for _ in 0..30 {
            recv(&mut ada).await;
        }
        if http_get(addr, "/metrics")
            .await
            .contains("hempster_clients 1\n")
        {
            drop(slow);
            return;
        }
    }
    panic!(
        "the slow client is still connected: {}",
        http_get(addr, "/metrics").await
    );
}

#[tokio::test]
async fn a_race_runs_from_the_hosts_start_to_results_for_everyone_watching() {
    // A hundred times real time: a lap of the ring in about a second.
    let addr = start(Limits {
        time_scale: 100.0,
        ..Limits::default()
    })
    .await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create_laps("p917", 1)).await;
    let (code, ..) = lobby(&mut ada).await;
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    lobby(&mut bob).await;
    lobby(&mut ada).await;
    // One autopilot driver to race.
    send(&mut ada, &ClientMessage::SetBots { count: 1 }).await;
    lobby(&mut ada).await;
    lobby(&mut bob).await;
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &ClientMessage::Spectate { code }).await;
    lobby(&mut cy).await;
    lobby(&mut ada).await;
    lobby(&mut bob).await;

    send(&mut ada, &ClientMessage::Start { force: true }).await;
    for ws in [&mut ada, &mut bob, &mut cy] {
        assert_eq!(
            recv(ws).await,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![0, 1, 2]
            }
        );
    }
    // Racing now: inputs are taken (a refusal would arrive first otherwise).
    send(
        &mut ada,
        &ClientMessage::Inputs {
            first: 0,
            frames: vec![InputFrame::default(); 10],
        },
    )
    .await;
    send(&mut ada, &ClientMessage::Ping { nonce: 1 }).await;
    let mut ada_last_input = None;
    loop {
        match recv(&mut ada).await {
            ServerMessage::Pong { nonce: 1, .. } => break,
            ServerMessage::Snapshot { last_input, .. } => {
                ada_last_input = last_input.or(ada_last_input)
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    // Her snapshots name the newest of her inputs applied: one of ticks 0..10 by now, or
    // none yet if the snapshots so far went out before them.
    assert!(ada_last_input.is_none_or(|t| t < 10), "{ada_last_input:?}");
    // Both people walk away: their cars pull over, and leave the race when nobody comes
    // back for them within the grace period; the bot races on.
    drop(ada);
    drop(bob);
    let mut grid = vec![0u32, 1, 2];
    let mut removed = Vec::new();
    let mut laps = Vec::new();
    let mut finished = Vec::new();
    let mut snapshots = 0;
    let mut last_tick = 0;
    let results = loop {
        match tokio::time::timeout(Duration::from_secs(60), recv(&mut cy))
            .await
            .expect("the race ends within a minute")
        {
            ServerMessage::Lap { id, .. } => laps.push(id),
            ServerMessage::Finished { id, place, .. } => finished.push((id, place)),
            ServerMessage::CarRemoved { id } => {
                removed.push(id);
                grid.retain(|&c| c != id);
            }
            ServerMessage::Results(results) => break results,
            ServerMessage::Lobby { .. } => {}
            ServerMessage::Snapshot {
                tick,
                baseline,
                reference,
                last_input,
                cars,
                ..
            } => {
                // Cy never acknowledges: every snapshot is absolute, a car for every car still
                // on the grid, on the ring, time moving on.
                assert_eq!(baseline, None);
                let reference = glam::IVec3::from_array(reference);
                let decoded =
                    SnapshotCars::decode(&cars, reference, None, tick, &grid).expect("whole cars");
                for (_, car) in &decoded.cars {
                    assert!(car.position().to_world().length() < 1500.0);
                }
                assert_eq!(decoded.encode(reference, None), cars, "nothing left over");
                assert!(tick > last_tick && last_input.is_none());
                last_tick = tick;
                snapshots += 1;
            }
            other => panic!("unexpected {other:?}"),
        }
    };
    assert!(snapshots > 10, "{snapshots} snapshots");
    removed.sort();
    assert_eq!(removed, [0, 1]);
    // The room timed its ticks and sized its snapshots for /metrics.
    let metrics = http_get(addr, "/metrics").await;
    let count = |name: &str| -> u64 {
        metrics
            .lines()
            .find_map(|l| l.strip_prefix(&format!("hempster_{name}_count ")))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0)
    };
    assert!(count("tick_seconds") > 10_000, "{metrics}");
    assert!(count("snapshot_bytes") >= snapshots, "{metrics}");
    // The bot (car 2) laps and wins; the parked cars are classified as not finished.
    assert_eq!(laps, [2]);
    assert_eq!(finished, [(2, 1)]);
    assert_eq!(results.len(), 3);
    assert!(results[0].car == 2 && results[0].finished && results[0].laps == 1);
    assert!(results[1..].iter().all(|r| !r.finished));
    // Then the room is a lobby again, for Cy alone (and the bot).
    let (_, players, you) = lobby(&mut cy).await;
    assert_eq!((players.len(), you), (1, None));
    // And the race is in the database, names, cars and lap times with it.
    for _ in 0..100 {
        let body = http_get(addr, "/api/results").await;
        let Some(json) = body.split("\r\n\r\n").nth(1) else {
            continue;
        };
        let json: serde_json::Value = serde_json::from_str(json).unwrap();
        if let Some(race) = json["races"].as_array().and_then(|r| r.first()) {
            assert_eq!(race["track"], "ring");
            let rows = race["results"].as_array().unwrap();
            assert_eq!(rows.len(), 3);
            assert_eq!(
                (&rows[0]["name"], &rows[0]["blueprint"]),
                (&"Autopilot 1".into(), &"p917".into())
            );
            assert_eq!(rows[0]["lap_ticks"].as_array().unwrap().len(), 1);
            assert_eq!(rows[0]["total_ticks"], results[0].total.unwrap());
            let names: Vec<&str> = rows[1..]
                .iter()
                .map(|r| r["name"].as_str().unwrap())
                .collect();
            assert!(
                names.contains(&"Ada") && names.contains(&"Bob"),
                "{names:?}"
            );
            assert_eq!(json["best_laps"].as_array().unwrap().len(), 1);
            return;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("the race never reached the database");
}

#[tokio::test]
async fn a_driver_who_reconnects_with_the_session_token_gets_the_car_back() {
    let addr = start(Limits {
        time_scale: 4.0,
        ..Limits::default()
    })
    .await;
    let mut ada = connect(addr).await;
    send(&mut ada, &hello("Ada")).await;
    let (client, token) = match recv(&mut ada).await {
        ServerMessage::Welcome {
            client, session, ..
        } => (client, session),
        other => panic!("{other:?}"),
    };
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::SetBots { count: 1 }).await;
    lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    assert!(matches!(
        recv(&mut ada).await,
        ServerMessage::Countdown { .. }
    ));
    // The connection drops mid-countdown.
    drop(ada);
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Back with the token: the same client, and joining the room takes car 0 again.
    let mut ada = connect(addr).await;
    send(
        &mut ada,
        &ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: "Ada".into(),
            session: Some(token),
        },
    )
    .await;
    match recv(&mut ada).await {
        ServerMessage::Welcome {
            client: again,
            session,
            ..
        } => assert_eq!((again, session), (client, token)),
        other => panic!("{other:?}"),
    }
    send(&mut ada, &join(&code, "p917")).await;
    // Her inputs count again: the snapshots report them applied.
    let mut applied = None;
    for _ in 0..400 {
        match recv(&mut ada).await {
            ServerMessage::Lobby { you, .. } => assert_eq!(you, Some(0)),
            ServerMessage::Snapshot {
                tick, last_input, ..
            } => {
                applied = last_input;
                if applied.is_some() {
                    break;
                }
                // Well ahead of the room's clock, which runs four times real time here.
                send(
                    &mut ada,
                    &ClientMessage::Inputs {
                        first: tick + 40,
                        frames: vec![InputFrame::default(); 8],
                    },
                )
                .await;
            }
            ServerMessage::CarRemoved { id } => panic!("car {id} removed"),
            _ => {}
        }
    }
    assert!(applied.is_some(), "her inputs were never applied");
}

#[tokio::test]
async fn bots_join_over_the_network_and_drive_from_snapshots() {
    // Four times real time: a 917's lap of the ring takes about 20 s of the test's clock.
    let addr = start(Limits {
        time_scale: 4.0,
        ..Limits::default()
    })
    .await;
    let (mut host, _) = welcomed(addr, "Host").await;
    send(&mut host, &create_laps("hatch", 1)).await;
    let (code, ..) = lobby(&mut host).await;
    let bots = tokio::spawn(hempster::bot::run(hempster::bot::BotConfig {
        url: format!("ws://{addr}/ws"),
        room: code,
        count: 2,
        seconds: Some(9.0),
        car: "p917".into(),
        tracks: concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks").into(),
    }));
    // Both bots join and are ready.
    loop {
        let (_, players, _) = lobby(&mut host).await;
        if players.len() == 3 && players.iter().filter(|p| p.ready).count() == 2 {
            break;
        }
    }
    send(&mut host, &ClientMessage::Start { force: true }).await;
    let grid = match recv(&mut host).await {
        ServerMessage::Countdown { grid, .. } => grid,
        other => panic!("{other:?}"),
    };
    // The host stands on the grid; the bots drive off. Watch 8 s of wall clock (32 s of
    // racing less the countdown).
    let line = {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
        let (ring, _) = sim_core::track::glb::read("ring", &std::fs::read(path).unwrap()).unwrap();
        sim_core::progress::DriveLine::new(ring.drive_line)
    };
    let until = tokio::time::Instant::now() + Duration::from_secs(8);
    let mut last = Vec::new();
    // The host acknowledges what it decodes, as a browser does: after the first few, every
    // snapshot is a delta against one of its acknowledgements.
    let mut history = SnapshotHistory::new(CLIENT_HISTORY);
    let (mut deltas, mut total) = (0, 0);
    let mut host_start = None;
    while tokio::time::Instant::now() < until {
        if let ServerMessage::Snapshot {
            seq,
            tick,
            baseline,
            reference,
            cars,
            ..
        } = recv(&mut host).await
        {
            let reference = glam::IVec3::from_array(reference);
            let decoded = history
                .receive(seq, tick, baseline, reference, &cars, &grid)
                .expect("every baseline named is one the host kept");
            last = decoded
                .cars
                .iter()
                .map(|(_, c)| c.position().to_world())
                .collect();
            host_start = host_start.or(Some(last[0]));
            total += 1;
            deltas += usize::from(baseline.is_some());
            send(&mut host, &ClientMessage::Ack { snapshot: seq }).await;
        }
    }
    assert!(
        total > 100 && deltas + 5 >= total,
        "{deltas} deltas of {total}"
    );
    // The host's car (first on the grid) is where it started: standing idle, it is parked,
    // not reset, and the bot behind it has not pushed it away. Each bot is on its way and
    // on the road (within 8 m of the line): the one beside the host a kilometre and more,
    // the one behind it less, as it stands behind the host until the stuck rule puts it on
    // the line (about 10 s). Off the grid is all that is certain of that one: under load
    // its inputs, worked out from snapshots, arrive late and it gets going later
    // (regression: a CI run found it 119 m along, under the 200 m this asked).
    let progress: Vec<(f64, f64)> = last
        .iter()
        .map(|&p| {
            let proj = line.project(p);
            (proj.s, proj.distance)
        })
        .collect();
    let stats = bots.await.unwrap().unwrap();
    let host_moved = (last[0] - host_start.expect("snapshots")).length();
    assert!(host_moved < 0.5, "{host_moved} m {progress:?}");
    assert!(progress[1].0 > 1000.0, "{progress:?}");
    for &(s, distance) in &progress[1..] {
        assert!(
            (50.0..3000.0).contains(&s) && distance < 8.0,
            "{progress:?} {stats:?}"
        );
    }
    assert!(
        stats
            .iter()
            .all(|s| s.snapshots > 100 && s.inputs_sent > 100 && s.undecoded == 0),
        "{stats:?}"
    );
}

#[tokio::test]
async fn the_host_fills_empty_slots_with_autopilot_drivers() {
    let addr = start(Limits::default()).await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await; // at most 4 players
    let (code, ..) = lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::SetBots { count: 10 }).await;
    let (_, players, _) = lobby(&mut ada).await;
    // Capped by the room: Ada and three bots, ready, never the host.
    assert_eq!(players.len(), 4);
    let bots: Vec<_> = players.iter().filter(|p| p.bot).collect();
    assert_eq!(bots.len(), 3);
    assert!(
        bots.iter()
            .all(|b| b.ready && !b.host && b.name.starts_with("Autopilot"))
    );
    // A bot's slot is a player's: the room is full for Bob.
    let (mut bob, _) = welcomed(addr, "Bob").await;
    let request = join(&code, "hatch");
    send(&mut bob, &request).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::RoomFull)
    );
    send(&mut ada, &ClientMessage::SetBots { count: 1 }).await;
    assert_eq!(lobby(&mut ada).await.1.len(), 2);
    send(&mut bob, &request).await;
    lobby(&mut bob).await;
    lobby(&mut ada).await;
    // Only the host sets bots.
    send(&mut bob, &ClientMessage::SetBots { count: 2 }).await;
    assert_eq!(
        recv(&mut bob).await,
        ServerMessage::Refused(Refusal::NotHost)
    );
    // The bot races: people first on the grid, then the bot.
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    match recv(&mut ada).await {
        ServerMessage::Countdown { grid, .. } => assert_eq!(grid.len(), 3),
        other => panic!("{other:?}"),
    }
}

#[tokio::test]
async fn two_servers_on_the_lan_find_each_other_and_list_each_other() {
    // mDNS on a port of this test's own, so it meets neither a real server nor another
    // test run's.
    let mdns_port = 45_000 + (std::process::id() % 10_000) as u16;
    let mut addrs = Vec::new();
    for name in ["Garage", "Pit lane"] {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let mut state = AppState::new(
            catalog(),
            Limits::default(),
            hempster::store::Store::in_memory().unwrap(),
        );
        let discovery = hempster::discovery::Discovery::start(name, addr.port(), mdns_port)
            .expect("an mDNS daemon");
        state.discovery = Some(std::sync::Arc::new(discovery));
        tokio::spawn(async move {
            hempster::listener::serve(listener, state, std::future::pending())
                .await
                .unwrap()
        });
        addrs.push(addr);
    }
    // Each lists the other (and not itself), with its port and protocol version, within a
    // few seconds of announcing.
    let listed = |body: &str| -> Vec<serde_json::Value> {
        let json = body.split("\r\n\r\n").nth(1).unwrap_or("[]");
        serde_json::from_str(json).unwrap_or_default()
    };
    let deadline = tokio::time::Instant::now() + Duration::from_secs(15);
    loop {
        let a = listed(&http_get(addrs[0], "/api/servers").await);
        let b = listed(&http_get(addrs[1], "/api/servers").await);
        let sees = |list: &[serde_json::Value], name: &str, port: u16| {
            list.iter().any(|p| {
                p["name"] == name
                    && p["port"] == port
                    && p["version"] == sim_core::protocol::PROTOCOL_VERSION
            })
        };
        if sees(&a, "Pit lane", addrs[1].port()) && sees(&b, "Garage", addrs[0].port()) {
            assert_eq!(a.len(), 1, "{a:?}");
            assert_eq!(b.len(), 1, "{b:?}");
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "not heard within 15 s: {a:?} {b:?}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test]
async fn snapshots_go_out_sixty_times_a_second_not_forty() {
    // Regression: the room waited a whole period after each snapshot, so with one wake-up a
    // tick most snapshots slipped to the next tick: about 43 a second.
    let addr = start(Limits::default()).await;
    let (mut host, _) = welcomed(addr, "Host").await;
    send(&mut host, &create("hatch")).await;
    lobby(&mut host).await;
    send(&mut host, &ClientMessage::Start { force: true }).await;
    loop {
        if let ServerMessage::Countdown { .. } = recv(&mut host).await {
            break;
        }
    }
    let from = tokio::time::Instant::now();
    let mut snapshots = 0;
    while from.elapsed() < Duration::from_secs(2) {
        if let ServerMessage::Snapshot { .. } = recv(&mut host).await {
            snapshots += 1;
        }
    }
    assert!(
        (110..=125).contains(&snapshots),
        "{snapshots} snapshots in 2 s"
    );
}

#[tokio::test]
async fn track_files_go_out_gzipped_to_clients_that_take_gzip() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let addr = start(Limits::default()).await;
    let get = |gzip: bool| async move {
        let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
        let accept = if gzip {
            "Accept-Encoding: gzip, br\r\n"
        } else {
            ""
        };
        let request = format!(
            "GET /tracks/ring.glb HTTP/1.1\r\nHost: x\r\n{accept}Connection: close\r\n\r\n"
        );
        stream.write_all(request.as_bytes()).await.unwrap();
        let mut answer = Vec::new();
        stream.read_to_end(&mut answer).await.unwrap();
        let split = answer.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
        let head = String::from_utf8_lossy(&answer[..split]).to_lowercase();
        (head, answer[split + 4..].to_vec())
    };
    let file = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/tracks/ring.glb"
    ))
    .unwrap();
    let (head, body) = get(false).await;
    assert!(
        head.starts_with("http/1.1 200") && !head.contains("content-encoding"),
        "{head}"
    );
    assert_eq!(body, file);
    let (head, body) = get(true).await;
    assert!(head.contains("content-encoding: gzip"), "{head}");
    let mut back = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&body[..]), &mut back).unwrap();
    assert_eq!(back, file);
    println!("ring.glb: {} bytes, {} gzipped", file.len(), body.len());
}

#[tokio::test]
async fn inputs_and_acks_in_a_rooms_lobby_are_dropped_without_a_word() {
    // Regression: "Ack is not allowed while Player" reached the player after a race: its
    // last acks and inputs crossed the results on the wire, which no client can avoid.
    let addr = start(Limits::default()).await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::Ack { snapshot: 7 }).await;
    send(
        &mut ada,
        &ClientMessage::Inputs {
            first: 100,
            frames: vec![InputFrame::default()],
        },
    )
    .await;
    send(&mut ada, &ClientMessage::Ping { nonce: 9 }).await;
    // The next thing she hears is the pong: no refusal came before it.
    assert!(matches!(
        recv(&mut ada).await,
        ServerMessage::Pong { nonce: 9, .. }
    ));
}

#[tokio::test]
async fn a_driver_back_mid_race_hears_the_grid_and_the_laps_so_far_and_keeps_the_car() {
    // A reload is quicker than the old socket's close: the new connection takes the member
    // over at once, and the old one going does not park the car.
    let addr = start(Limits {
        time_scale: 20.0,
        ..Limits::default()
    })
    .await;
    let mut ada = connect(addr).await;
    send(&mut ada, &hello("Ada")).await;
    let token = match recv(&mut ada).await {
        ServerMessage::Welcome { session, .. } => session,
        other => panic!("{other:?}"),
    };
    send(&mut ada, &create_laps("p917", 5)).await;
    let (code, ..) = lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::SetBots { count: 1 }).await;
    lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    let (go, grid) = match recv(&mut ada).await {
        ServerMessage::Countdown { go, grid, .. } => (go, grid),
        other => panic!("{other:?}"),
    };
    // The bot's first lap (the ring takes it about a minute; the room runs 20 times real
    // time). Ada's page keeps acknowledging, as a page does.
    let bot_lap = loop {
        match recv(&mut ada).await {
            ServerMessage::Lap {
                id, lap: 1, time, ..
            } => break (id, time),
            ServerMessage::Snapshot { seq, .. } => {
                send(&mut ada, &ClientMessage::Ack { snapshot: seq }).await;
            }
            _ => {}
        }
    };
    // The reload: a new socket with the token while the old one is still open.
    let mut again = connect(addr).await;
    send(
        &mut again,
        &ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: "Ada".into(),
            session: Some(token),
        },
    )
    .await;
    assert!(matches!(
        recv(&mut again).await,
        ServerMessage::Welcome { .. }
    ));
    send(&mut again, &join(&code, "p917")).await;
    match recv(&mut again).await {
        ServerMessage::Countdown {
            now,
            go: g,
            grid: gr,
        } => {
            assert_eq!((g, &gr), (go, &grid));
            assert!(now > go + bot_lap.1, "the race is a lap in: {now}");
        }
        other => panic!("expected the countdown first, got {other:?}"),
    }
    assert_eq!(
        recv(&mut again).await,
        ServerMessage::Lap {
            id: bot_lap.0,
            lap: 1,
            time: bot_lap.1,
            best: true
        }
    );
    // Then the lobby, with her car as before (car 0, the host's).
    loop {
        if let ServerMessage::Lobby { you, players, .. } = recv(&mut again).await {
            assert_eq!(you, Some(0));
            assert!(players.iter().any(|p| p.id == 0 && p.name == "Ada"));
            break;
        }
    }
    // The old socket goes: the car stays hers, never removed, her inputs applied.
    drop(ada);
    let mut applied = None;
    for _ in 0..600 {
        match recv(&mut again).await {
            ServerMessage::Snapshot {
                seq,
                tick,
                last_input,
                ..
            } => {
                send(&mut again, &ClientMessage::Ack { snapshot: seq }).await;
                if last_input.is_some() {
                    applied = last_input;
                    break;
                }
                send(
                    &mut again,
                    &ClientMessage::Inputs {
                        first: tick + 80,
                        frames: vec![InputFrame::default(); 8],
                    },
                )
                .await;
            }
            ServerMessage::CarRemoved { id } => panic!("car {id} removed"),
            ServerMessage::Lobby { you, .. } => assert_eq!(you, Some(0)),
            _ => {}
        }
    }
    assert!(applied.is_some(), "her inputs were never applied");
}
