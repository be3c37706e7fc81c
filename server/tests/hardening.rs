//! The server under a hostile or careless client, over real sockets on loopback: frames too
//! large, floods, stolen tokens, idle and half-open connections, too many rooms, a heavy
//! room beside a light one, bad names, a database it cannot write. Each test fails on the
//! server before issue 12's fixes.

mod common;

use common::*;
use futures_util::{SinkExt, StreamExt};
use hempster::{AppState, Limits};
use sim_core::protocol::{ClientMessage, Notice, PROTOCOL_VERSION, Refusal, ServerMessage};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::Message;

/// The close frame's code and reason (code 1006 when the connection just dropped).
async fn close_of(ws: &mut Ws) -> (u16, String) {
    loop {
        match tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("closed within 10 s")
        {
            Some(Ok(Message::Close(Some(frame)))) => {
                return (frame.code.into(), frame.reason.to_string());
            }
            Some(Ok(Message::Close(None))) => return (1005, String::new()),
            Some(Ok(_)) => continue,
            Some(Err(_)) | None => return (1006, String::new()),
        }
    }
}

fn hello_with(name: &str, session: Option<u64>) -> ClientMessage {
    ClientMessage::Hello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        session,
    }
}

/// Welcomed with `session`: (socket, client id, token).
async fn welcomed_with(
    addr: std::net::SocketAddr,
    name: &str,
    token: Option<u64>,
) -> (Ws, u32, u64) {
    let mut ws = connect(addr).await;
    send(&mut ws, &hello_with(name, token)).await;
    loop {
        match recv(&mut ws).await {
            ServerMessage::Welcome {
                client, session, ..
            } => return (ws, client, session),
            ServerMessage::Notice(_) => continue,
            other => panic!("expected a welcome, got {other:?}"),
        }
    }
}

/// The next message that is not a notice.
async fn next(ws: &mut Ws) -> ServerMessage {
    loop {
        match recv(ws).await {
            ServerMessage::Notice(_) => continue,
            m => return m,
        }
    }
}

/// The next message that is neither a notice nor a lobby (lobbies are coalesced: one may
/// still be on its way from a room just left).
async fn answer(ws: &mut Ws) -> ServerMessage {
    loop {
        match recv(ws).await {
            ServerMessage::Notice(_) | ServerMessage::Lobby { .. } => continue,
            m => return m,
        }
    }
}

/// The lobby of a room not in `seen` (which it joins).
async fn new_lobby(ws: &mut Ws, seen: &mut Vec<String>) -> String {
    loop {
        if let ServerMessage::Lobby { code, .. } = recv(ws).await
            && !seen.contains(&code)
        {
            seen.push(code.clone());
            return code;
        }
    }
}

#[tokio::test]
async fn a_frame_whose_header_is_too_large_is_refused_before_its_payload() {
    let addr = start(Limits::default()).await;
    let mut ws = connect(addr).await;
    // A binary frame whose header says 15 MiB, then 4 KiB of it: the server must not wait
    // for (or hold) the rest.
    let len: u64 = 15 << 20;
    let mut frame = vec![0x82, 0x80 | 127];
    frame.extend_from_slice(&len.to_be_bytes());
    frame.extend_from_slice(&[1, 2, 3, 4]); // the mask
    frame.extend(std::iter::repeat_n(0u8, 4096));
    let tcp = match ws.get_mut() {
        tokio_tungstenite::MaybeTlsStream::Plain(s) => s,
        _ => unreachable!("loopback is plain TCP"),
    };
    tcp.write_all(&frame).await.unwrap();
    let (code, reason) = close_of(&mut ws).await;
    assert_eq!(code, 1009, "{reason}");
    assert!(reason.contains("frame too large"), "{reason}");
}

#[tokio::test]
async fn bytes_after_a_message_close_the_connection_with_the_reason() {
    let addr = start(Limits::default()).await;
    let mut ws = connect(addr).await;
    let mut bytes = sim_core::protocol::encode_client(&hello("Ada"));
    bytes.push(0);
    ws.send(Message::Binary(bytes.into())).await.unwrap();
    let (code, reason) = close_of(&mut ws).await;
    assert_eq!(code, 1008);
    assert!(reason.contains("1 bytes after the message"), "{reason}");
}

#[tokio::test]
async fn a_burst_of_requests_is_answered_at_the_pace_the_client_reads() {
    let addr = start(Limits::default()).await;
    let (mut ws, _) = welcomed(addr, "Ada").await;
    // Far more than an outbox holds, sent before reading a single answer.
    for nonce in 0..1000 {
        send(&mut ws, &ClientMessage::Ping { nonce }).await;
    }
    for nonce in 0..1000 {
        match recv(&mut ws).await {
            ServerMessage::Pong { nonce: n, .. } => assert_eq!(n, nonce),
            other => panic!("expected pong {nonce}, got {other:?}"),
        }
    }
}

#[tokio::test]
async fn web_files_are_read_with_get_and_head_only() {
    let addr = start(Limits::default()).await;
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    stream
        .write_all(
            b"POST /app.js HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nConnection: close\r\n\r\nhi",
        )
        .await
        .unwrap();
    let mut out = String::new();
    stream.read_to_string(&mut out).await.unwrap();
    assert!(out.starts_with("HTTP/1.1 405"), "{out}");
    assert!(
        out.to_ascii_lowercase().contains("allow: get, head"),
        "{out}"
    );
}

#[tokio::test]
async fn one_player_and_one_address_open_only_so_many_rooms() {
    let addr = start(Limits {
        rooms_per_client: 2,
        rooms_per_address: 3,
        ..Limits::default()
    })
    .await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    // Two rooms Ada opened and left, each kept open by a spectator: both count against her.
    let mut watchers = Vec::new();
    let mut seen = Vec::new();
    for k in 0..2 {
        send(&mut ada, &create("p917")).await;
        let code = new_lobby(&mut ada, &mut seen).await;
        let (mut w, _) = welcomed(addr, &format!("Watcher {k}")).await;
        send(&mut w, &ClientMessage::Spectate { code }).await;
        lobby(&mut w).await;
        send(&mut ada, &ClientMessage::Leave).await;
        watchers.push(w);
    }
    send(&mut ada, &create("p917")).await;
    match answer(&mut ada).await {
        ServerMessage::Refused(Refusal::Limit(why)) => {
            assert!(why.contains("you have 2 rooms open"), "{why}")
        }
        other => panic!("expected the player's limit, got {other:?}"),
    }
    // Another player of the same address opens the address's third room; a fourth is
    // refused.
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &create("p917")).await;
    lobby(&mut bob).await;
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &create("p917")).await;
    match answer(&mut cy).await {
        ServerMessage::Refused(Refusal::Limit(why)) => {
            assert!(why.contains("3 rooms are open from your address"), "{why}")
        }
        other => panic!("expected the address's limit, got {other:?}"),
    }
    // A room that closes frees its place: the watcher of Ada's first room leaves.
    let mut w = watchers.remove(0);
    send(&mut w, &ClientMessage::Leave).await;
    let mut freed = false;
    for _ in 0..50 {
        send(&mut cy, &create("p917")).await;
        if let ServerMessage::Lobby { .. } = next(&mut cy).await {
            freed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(freed, "the closed room still counts");
}

#[tokio::test]
async fn a_hello_with_a_connected_players_token_closes_the_older_connection() {
    let addr = start(Limits::default()).await;
    let (mut ada, ada_id, token) = welcomed_with(addr, "Ada", None).await;
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;
    // Bob keeps the room open while Ada's connections change.
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    lobby(&mut bob).await;
    // The token is the session: whoever presents it is Ada from now on, and the older
    // connection is closed with the reason, so there are never two Adas (nor two hosts).
    let (mut again, id, same) = welcomed_with(addr, "Ada", Some(token)).await;
    assert_eq!((id, same), (ada_id, token));
    let (code_, reason) = close_of(&mut ada).await;
    assert_eq!(code_, 1008);
    assert!(
        reason.contains("replaced by a newer connection"),
        "{reason}"
    );
    send(&mut again, &join(&code, "p917")).await;
    let (_, players, you) = lobby(&mut again).await;
    assert_eq!(players.iter().filter(|p| p.host).count(), 1);
    assert_eq!(
        players.iter().filter(|p| p.name == "Ada").count(),
        1,
        "{players:?}"
    );
    assert!(players.iter().any(|p| Some(p.id) == you && p.name == "Ada"));
}

#[tokio::test]
async fn hellos_past_the_addresss_rate_are_refused_with_the_reason() {
    // 1 a second: a burst of 4, then refused.
    let addr = start(Limits {
        hellos_per_second: 1.0,
        ..Limits::default()
    })
    .await;
    let mut kept = Vec::new();
    for _ in 0..4 {
        kept.push(welcomed(addr, "Ada").await.0);
    }
    let mut ws = connect(addr).await;
    send(&mut ws, &hello("Eve")).await;
    match recv(&mut ws).await {
        ServerMessage::Refused(Refusal::Limit(why)) => {
            assert!(why.contains("a second from your address"), "{why}")
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    let (_, reason) = close_of(&mut ws).await;
    assert!(reason.contains("too many hellos"), "{reason}");
    let metrics = http_get(addr, "/metrics").await;
    assert!(
        metrics.contains("hempster_hellos_refused_total 1\n"),
        "{metrics}"
    );
}

#[tokio::test]
async fn connections_past_the_addresss_cap_are_answered_503_with_the_reason() {
    let addr = start(Limits {
        connections_per_address: 3,
        ..Limits::default()
    })
    .await;
    let mut held = Vec::new();
    for _ in 0..3 {
        held.push(tokio::net::TcpStream::connect(addr).await.unwrap());
    }
    // Give the accept loop the three before the fourth.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut fourth = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut out = String::new();
    tokio::time::timeout(Duration::from_secs(5), fourth.read_to_string(&mut out))
        .await
        .expect("answered at once")
        .unwrap();
    assert!(out.starts_with("HTTP/1.1 503"), "{out}");
    assert!(
        out.contains("3 connections are open from your address"),
        "{out}"
    );
    // One closes: there is room again.
    drop(held.pop());
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(http_get(addr, "/healthz").await.ends_with("ok"));
}

#[tokio::test]
async fn a_request_whose_headers_never_end_is_closed_after_the_header_timeout() {
    let addr = start(Limits {
        header_timeout: Duration::from_secs(1),
        ..Limits::default()
    })
    .await;
    let mut slow = tokio::net::TcpStream::connect(addr).await.unwrap();
    slow.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    let started = std::time::Instant::now();
    let mut out = Vec::new();
    tokio::time::timeout(Duration::from_secs(8), slow.read_to_end(&mut out))
        .await
        .expect("closed by the server")
        .ok();
    assert!(started.elapsed() >= Duration::from_millis(900));
}

#[tokio::test]
async fn a_websocket_that_falls_silent_is_closed_with_the_reason() {
    let addr = start(Limits {
        idle_timeout: Duration::from_secs(3),
        ..Limits::default()
    })
    .await;
    let (mut ws, _) = welcomed(addr, "Ada").await;
    // Not reading: the server's pings go unanswered (a client answers them as it reads).
    tokio::time::sleep(Duration::from_secs(4)).await;
    // What the server sent, read raw (a WebSocket client would answer the pings it reads
    // first, into a closed socket): the close frame, code 1008 and the reason, and then the
    // end of the stream.
    let tcp = match ws.get_mut() {
        tokio_tungstenite::MaybeTlsStream::Plain(s) => s,
        _ => unreachable!("loopback is plain TCP"),
    };
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), tcp.read_to_end(&mut raw))
        .await
        .expect("the server closes the connection")
        .ok();
    let reason = b"idle: nothing heard for 3 s";
    let at = raw
        .windows(reason.len())
        .position(|w| w == reason)
        .unwrap_or_else(|| panic!("no close reason in {raw:?}"));
    assert_eq!(
        &raw[at - 4..at],
        &[0x88, 2 + reason.len() as u8, 0x03, 0xf0]
    );
    // A client that reads (and so answers the pings) stays, though it sends nothing.
    let (mut live, _) = welcomed(addr, "Bob").await;
    let until = tokio::time::Instant::now() + Duration::from_secs(5);
    while let Ok(frame) = tokio::time::timeout_at(until, live.next()).await {
        match frame {
            Some(Ok(Message::Ping(_))) => {}
            other => panic!("a live client was closed: {other:?}"),
        }
    }
}

#[tokio::test]
async fn a_player_joining_during_a_race_watches_it_and_drives_in_the_next() {
    let addr = start(Limits {
        time_scale: 20.0,
        ..Limits::default()
    })
    .await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(
        &mut ada,
        &ClientMessage::CreateRoom {
            track: "ring".into(),
            laps: 1,
            max_players: 3,
            car: "p917".into(),
        },
    )
    .await;
    let (code, ..) = lobby(&mut ada).await;
    // An autopilot to finish the race (Ada stands on the grid).
    send(&mut ada, &ClientMessage::SetBots { count: 1 }).await;
    lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    // Told so, and in the lobby without a car; snapshots come as to a spectator.
    let mut told = false;
    let mut you_during = None;
    let mut snapshots = 0;
    while !(told && you_during.is_some() && snapshots >= 5) {
        match recv(&mut bob).await {
            ServerMessage::Notice(Notice::WatchingUntilRaceEnds) => told = true,
            ServerMessage::Lobby { you, .. } => you_during = Some(you),
            ServerMessage::Snapshot { .. } => snapshots += 1,
            _ => {}
        }
    }
    assert!(told);
    assert_eq!(you_during, Some(None));
    // Ada, the autopilot and Bob's seat for the next race fill the room's three: a fourth
    // player is refused.
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &join(&code, "p917")).await;
    assert_eq!(
        next(&mut cy).await,
        ServerMessage::Refused(Refusal::RoomFull)
    );
    // The autopilot finishes, the race ends, and the next lobby seats Bob.
    let mut seated = None;
    while seated.is_none() {
        let message = tokio::time::timeout(Duration::from_secs(60), bob.next())
            .await
            .expect("the race ends")
            .unwrap()
            .unwrap();
        if let Message::Binary(b) = message
            && let ServerMessage::Lobby { you: Some(id), .. } =
                sim_core::protocol::decode_server(&b).unwrap()
        {
            seated = Some(id);
        }
    }
    // A player now: he may mark himself ready (a spectator is refused that).
    send(&mut bob, &ClientMessage::Ready { ready: true }).await;
    send(&mut bob, &ClientMessage::Ping { nonce: 1 }).await;
    loop {
        match recv(&mut bob).await {
            ServerMessage::Refused(r) => panic!("refused: {r:?}"),
            ServerMessage::Pong { .. } => break,
            _ => {}
        }
    }
}

#[tokio::test]
async fn names_are_cleaned_of_invisible_characters_and_told_apart_in_a_room() {
    let addr = start(Limits::default()).await;
    let mut ada = connect(addr).await;
    send(&mut ada, &hello("\u{202e}Ada\u{200b}")).await;
    assert!(matches!(
        recv(&mut ada).await,
        ServerMessage::Welcome { .. }
    ));
    assert_eq!(
        recv(&mut ada).await,
        ServerMessage::Notice(Notice::Renamed { name: "Ada".into() })
    );
    send(&mut ada, &create("p917")).await;
    let (code, players, _) = lobby(&mut ada).await;
    assert_eq!(players[0].name, "Ada");
    let (mut other, _) = welcomed(addr, "ada").await;
    send(&mut other, &join(&code, "hatch")).await;
    assert_eq!(
        recv(&mut other).await,
        ServerMessage::Notice(Notice::Renamed {
            name: "ada (2)".into()
        })
    );
    let (_, players, _) = lobby(&mut other).await;
    let names: Vec<&str> = players.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["Ada", "ada (2)"]);
    // Nothing visible left: refused.
    let mut ghost = connect(addr).await;
    send(&mut ghost, &hello("\u{200b}\u{202e}\u{e0041}")).await;
    match recv(&mut ghost).await {
        ServerMessage::Refused(Refusal::Protocol(why)) => assert!(why.contains("empty"), "{why}"),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[tokio::test]
async fn spectators_past_the_rooms_cap_are_refused() {
    let addr = start(Limits {
        max_spectators: 2,
        ..Limits::default()
    })
    .await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;
    let mut watchers = Vec::new();
    for k in 0..2 {
        let (mut w, _) = welcomed(addr, &format!("W{k}")).await;
        send(&mut w, &ClientMessage::Spectate { code: code.clone() }).await;
        lobby(&mut w).await;
        watchers.push(w);
    }
    let (mut third, _) = welcomed(addr, "W2").await;
    send(&mut third, &ClientMessage::Spectate { code }).await;
    match next(&mut third).await {
        ServerMessage::Refused(Refusal::Limit(why)) => {
            assert!(why.contains("2 spectators"), "{why}")
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[tokio::test]
async fn a_flood_of_ready_toggles_reaches_the_others_as_a_few_lobbies_a_second() {
    let addr = start(Limits::default()).await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    let (code, ..) = lobby(&mut ada).await;
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    lobby(&mut bob).await;
    lobby(&mut ada).await;
    let started = std::time::Instant::now();
    // 2000 toggles, ending ready.
    for k in 0..2000 {
        send(&mut bob, &ClientMessage::Ready { ready: k % 2 == 1 }).await;
    }
    let mut lobbies = 0;
    loop {
        let (_, players, _) = lobby(&mut ada).await;
        lobbies += 1;
        if players.iter().any(|p| p.name == "Bob" && p.ready) {
            // The last change is the one heard; give any stragglers a period to arrive.
            break;
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let bound = (seconds / hempster::room::LOBBY_PERIOD.as_secs_f64()).ceil() as usize + 2;
    assert!(lobbies <= bound, "{lobbies} lobbies in {seconds:.2} s");
}

#[tokio::test]
async fn room_codes_are_drawn_at_random_not_in_a_sequence() {
    // Two fresh servers: with codes in a fixed sequence their first codes are the same.
    let mut codes = Vec::new();
    for _ in 0..2 {
        let addr = start(Limits::default()).await;
        let (mut ada, _) = welcomed(addr, "Ada").await;
        send(&mut ada, &create("p917")).await;
        codes.push(lobby(&mut ada).await.0);
    }
    assert_ne!(codes[0], codes[1]);
}

/// A scratch folder for a database.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hempster-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[tokio::test]
async fn healthz_and_metrics_say_when_results_cannot_be_stored() {
    let dir = scratch("health");
    let store = hempster::store::Store::open(&dir).unwrap();
    let state = AppState::new(catalog(), Limits::default(), store.clone());
    let addr = start_state(state).await;
    assert!(http_get(addr, "/healthz").await.ends_with("ok"));
    // Another program holds the database locked while a race ends.
    let other = rusqlite::Connection::open(dir.join("hempster.sqlite")).unwrap();
    other.execute_batch("BEGIN EXCLUSIVE").unwrap();
    let race = hempster::store::RaceRecord {
        room: "ABCDE".into(),
        track: "ring".into(),
        laps: 1,
        ended_at: 0,
        results: Vec::new(),
    };
    let failed = tokio::task::spawn_blocking(move || store.record(&race))
        .await
        .unwrap();
    assert!(failed.is_err());
    let health = http_get(addr, "/healthz").await;
    assert!(health.starts_with("HTTP/1.1 503"), "{health}");
    assert!(
        health.contains("storing results fails: database is locked"),
        "{health}"
    );
    assert!(
        http_get(addr, "/metrics")
            .await
            .contains("hempster_store_ok 0\n")
    );
    other.execute_batch("ROLLBACK").unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_database_that_cannot_be_written_stops_the_server_at_start_with_the_reason() {
    let dir = scratch("locked");
    hempster::store::Store::open(&dir).unwrap();
    // Held by another program (a read-only folder would do as well, but root, as CI runs,
    // writes through any permission).
    let other = rusqlite::Connection::open(dir.join("hempster.sqlite")).unwrap();
    other.execute_batch("BEGIN EXCLUSIVE").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hempster"))
        .args(["serve", "--bind", "127.0.0.1", "--port", "0", "--no-mdns"])
        .arg("--data-dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot be opened for writing"), "{err}");
    assert!(err.contains("database is locked"), "{err}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("serving"));
    other.execute_batch("ROLLBACK").unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// A race's countdown, ticks (the rules' default).
const COUNTDOWN_TICKS: u64 = 3 * 120;

#[tokio::test]
async fn a_heavy_room_runs_slow_past_the_budget_and_the_light_room_beside_it_does_not() {
    // A budget this machine's two rooms are sure to exceed: 2 % of a core.
    let mut state = AppState::new(
        catalog(),
        Limits {
            max_players: 24,
            ..Limits::default()
        },
        hempster::store::Store::in_memory().unwrap(),
    );
    state.rooms = hempster::room::Rooms::new(hempster::budget::Budget::new(0.02));
    let addr = start_state(state).await;
    for (name, bots) in [("Light", 0u8), ("Heavy", 23)] {
        let (mut ws, _) = welcomed(addr, name).await;
        send(
            &mut ws,
            &ClientMessage::CreateRoom {
                track: "ring".into(),
                laps: 50,
                max_players: 24,
                car: "p917".into(),
            },
        )
        .await;
        lobby(&mut ws).await;
        if bots > 0 {
            send(&mut ws, &ClientMessage::SetBots { count: bots }).await;
            lobby(&mut ws).await;
        }
        send(&mut ws, &ClientMessage::Start { force: true }).await;
        // Read all it is sent, so it is never closed as a slow client.
        tokio::spawn(async move { while let Some(Ok(_)) = ws.next().await {} });
    }
    // The ticks each room has stepped, by its player count (1 and 24), from /api/rooms.
    let stepped = || async {
        let api = http_get(addr, "/api/rooms").await;
        let rooms: serde_json::Value =
            serde_json::from_str(&api[api.find('[').unwrap()..]).unwrap();
        let of = |players: u64| {
            rooms
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["players"] == players)
                .map_or(0, |r| r["ticks"].as_u64().unwrap())
        };
        [of(1), of(24)]
    };
    // Over 4 s once both rooms race: cars standing through the countdown cost far less
    // than racing ones, so a heavy room still on the grid asks little and runs near full
    // speed (regression: measured from 2 s after the start, the heavy room was still in
    // its countdown for most of the window, and ran at 80 % of the light room's rate).
    let racing = COUNTDOWN_TICKS + 40;
    let until = std::time::Instant::now() + Duration::from_secs(60);
    while stepped().await.iter().any(|&t| t < racing) {
        assert!(
            std::time::Instant::now() < until,
            "both rooms past their countdown within a minute: {:?}",
            stepped().await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let before = stepped().await;
    tokio::time::sleep(Duration::from_secs(4)).await;
    let after = stepped().await;
    let (light, heavy) = (after[0] - before[0], after[1] - before[1]);
    println!("over 4 s the light room stepped {light} ticks, the heavy one {heavy}");
    // The budget shares 2 % of a core equally between two rooms that each want more: the
    // 24-car room gets as much CPU as the 1-car room, so far fewer ticks.
    assert!(
        light > 2 * heavy,
        "the light room stepped {light} ticks, the heavy one {heavy}"
    );
    let metrics = http_get(addr, "/metrics").await;
    assert!(
        !metrics.contains("hempster_ticks_deferred_total 0\n"),
        "{metrics}"
    );
    let api = http_get(addr, "/api/rooms").await;
    assert!(api.contains("\"tick_p99_ms\":"), "{api}");
}

/// The server's resident memory, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

#[tokio::test]
async fn many_clients_fetching_a_large_web_file_share_one_copy_of_it() {
    let web = scratch("bigweb");
    std::fs::create_dir_all(web.join("pkg")).unwrap();
    // 8 MiB that gzip cannot shrink much (it is not asked to anyway).
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let big: Vec<u8> = (0..8 << 20)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    std::fs::write(web.join("pkg/big.wasm"), &big).unwrap();
    let data = scratch("bigweb-data");
    let (server, addr) = serve_process(&[
        "--web".as_ref(),
        web.as_os_str(),
        "--data-dir".as_ref(),
        data.as_os_str(),
    ]);
    let pid = server.0.id();
    // Read once, whole.
    let mut first = tokio::net::TcpStream::connect(addr).await.unwrap();
    first
        .write_all(b"GET /pkg/big.wasm HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .await
        .unwrap();
    let mut whole = Vec::new();
    first.read_to_end(&mut whole).await.unwrap();
    assert!(whole.len() > 8 << 20);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let before = rss_kib(pid);
    // 40 clients ask for it and read only the headers.
    let mut held = Vec::new();
    for _ in 0..40 {
        let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
        s.write_all(b"GET /pkg/big.wasm HTTP/1.1\r\nHost: x\r\n\r\n")
            .await
            .unwrap();
        let mut head = vec![0u8; 256];
        let n = s.read(&mut head).await.unwrap();
        assert!(head[..n].starts_with(b"HTTP/1.1 200"));
        held.push(s);
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let grown_mib = rss_kib(pid).saturating_sub(before) as f64 / 1024.0;
    let health = std::time::Instant::now();
    assert!(http_get(addr, "/healthz").await.ends_with("ok"));
    let health_ms = health.elapsed().as_millis();
    drop(server);
    // A copy each would be 40 × 8 MiB = 320 MiB (and twice that with the read's own
    // copy); shared, what grows is the sockets' buffers.
    assert!(grown_mib < 64.0, "the server grew by {grown_mib:.0} MiB");
    assert!(health_ms < 500, "/healthz took {health_ms} ms");
    std::fs::remove_dir_all(web).unwrap();
    std::fs::remove_dir_all(data).unwrap();
}

/// The load, measured: five rooms of 64 cars racing 50 laps on this machine's real
/// budget, and one bystander room of one player. Prints the bystander's snapshots and ticks
/// a second and the heavy rooms' speed; the bystander must keep 50 snapshots and 110 ticks
/// a second. Ignored: it takes every core for half a minute, and its figures are the
/// machine's. `cargo test -p hempster --test hardening -- --ignored five_heavy --nocapture`;
/// `HEMPSTER_HEAVY_ROOMS=N` races N heavy rooms instead of five.
#[tokio::test(flavor = "multi_thread")]
#[ignore = "a measurement: half a minute of every core"]
async fn five_heavy_rooms_leave_a_bystander_at_full_speed() {
    let heavy_rooms: usize = std::env::var("HEMPSTER_HEAVY_ROOMS")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(5);
    let addr = start(Limits {
        rooms_per_address: heavy_rooms + 1,
        max_rooms: heavy_rooms + 1,
        ..Limits::default()
    })
    .await;
    let mut hosts = Vec::new();
    for k in 0..heavy_rooms {
        let (mut ws, _) = welcomed(addr, &format!("Heavy {k}")).await;
        send(
            &mut ws,
            &ClientMessage::CreateRoom {
                track: "ring".into(),
                laps: 50,
                max_players: 64,
                car: "p917".into(),
            },
        )
        .await;
        lobby(&mut ws).await;
        send(&mut ws, &ClientMessage::SetBots { count: 63 }).await;
        send(&mut ws, &ClientMessage::Start { force: true }).await;
        // Read everything it is sent, so it is never closed as a slow client.
        hosts.push(tokio::spawn(async move {
            while let Some(Ok(_)) = ws.next().await {}
        }));
    }
    tokio::time::sleep(Duration::from_secs(5)).await;
    let heavy_ticks = |api: &str| -> u64 {
        let body = &api[api.find('[').unwrap()..];
        let rooms: serde_json::Value = serde_json::from_str(body).unwrap();
        rooms
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["players"] == 64)
            .map(|r| r["ticks"].as_u64().unwrap())
            .sum()
    };
    let (mut me, _) = welcomed(addr, "Bystander").await;
    send(&mut me, &create_laps("p917", 50)).await;
    lobby(&mut me).await;
    send(&mut me, &ClientMessage::Start { force: true }).await;
    // Past the countdown's first second.
    let mut first = None;
    while first.is_none() {
        if let ServerMessage::Snapshot { tick, .. } = recv(&mut me).await
            && tick > 120
        {
            first = Some(tick);
        }
    }
    let before = heavy_ticks(&http_get(addr, "/api/rooms").await);
    let started = std::time::Instant::now();
    let (mut snapshots, mut last) = (0u32, first.unwrap());
    while started.elapsed() < Duration::from_secs(20) {
        if let ServerMessage::Snapshot { tick, .. } = recv(&mut me).await {
            snapshots += 1;
            last = tick;
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let heavy = (heavy_ticks(&http_get(addr, "/api/rooms").await) - before) as f64
        / seconds
        / heavy_rooms as f64;
    let snapshot_rate = f64::from(snapshots) / seconds;
    let tick_rate = (last - first.unwrap()) as f64 / seconds;
    let metrics = http_get(addr, "/metrics").await;
    let deferred = metrics
        .lines()
        .find(|l| l.starts_with("hempster_ticks_deferred_total "))
        .unwrap_or_default()
        .to_string();
    println!(
        "{heavy_rooms} heavy rooms; bystander: {snapshot_rate:.1} snapshots/s, \
         {tick_rate:.1} ticks/s; heavy rooms: {heavy:.1} ticks/s each ({:.0} % speed); \
         {deferred}",
        heavy / 1.2
    );
    assert!(snapshot_rate >= 50.0 && tick_rate >= 110.0);
}
