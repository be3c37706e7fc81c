//! `hempster serve` as a real process, killed with SIGKILL mid-race: the races already
//! finished are in the database and the replay folder, whole, and the server starts again
//! on them.

mod common;

use common::*;
use sim_core::protocol::{ClientMessage, ServerMessage};
use std::net::SocketAddr;
use std::time::Duration;

/// Starts the server on a free loopback port with its database in `dir`, 16 times real time
/// (a 917's lap of the ring in about 5 s); returns it and its address.
fn serve(dir: &std::path::Path) -> (Server, SocketAddr) {
    let dir = dir.display().to_string();
    serve_process(&[
        "--time-scale",
        "16",
        "--tracks",
        "assets/tracks",
        "--data-dir",
        &dir,
    ])
}

/// Host and one autopilot on the ring, 1 lap: starts the race; the host stands on the grid.
async fn race(ws: &mut Ws, code: &mut Option<String>) {
    if code.is_none() {
        send(ws, &create_laps("hatch", 1)).await;
        *code = Some(lobby(ws).await.0);
        send(ws, &ClientMessage::SetBots { count: 1 }).await;
        lobby(ws).await;
    }
    send(ws, &ClientMessage::Start { force: true }).await;
    loop {
        if let ServerMessage::Countdown { .. } = recv(ws).await {
            return;
        }
    }
}

#[tokio::test]
async fn a_server_killed_mid_race_keeps_every_finished_race() {
    let dir = std::env::temp_dir().join(format!("hempster-crash-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (mut server, addr) = serve(&dir);
    let (mut host, _) = welcomed(addr, "Host").await;
    let mut code = None;
    // Race 1: the autopilot finishes, the host's standing car is classified after the
    // finish timeout (120 s of race time, 7.5 s here).
    race(&mut host, &mut code).await;
    let results = loop {
        match tokio::time::timeout(Duration::from_secs(60), recv(&mut host)).await {
            Ok(ServerMessage::Results(r)) => break r,
            Ok(_) => {}
            Err(_) => panic!("race 1 ended within a minute"),
        }
    };
    assert_eq!(results.len(), 2);
    assert!(results[0].finished && !results[1].finished, "{results:?}");
    // Race 2 starts, runs for a second, and the server is killed outright.
    race(&mut host, &mut code).await;
    let mut snapshots = 0;
    while snapshots < 30 {
        if let ServerMessage::Snapshot { .. } = recv(&mut host).await {
            snapshots += 1;
        }
    }
    server.0.kill().expect("SIGKILL");
    server.0.wait().unwrap();

    // The database holds race 1 whole (its results, laps and best lap), nothing of race 2,
    // and passes SQLite's integrity check.
    let db = rusqlite::Connection::open(dir.join("hempster.sqlite")).unwrap();
    let check: String = db
        .query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .unwrap();
    assert_eq!(check, "ok");
    let store = hempster::store::Store::open(&dir).unwrap();
    let races = store.recent(10).unwrap();
    assert_eq!(races.len(), 1, "{races:?}");
    assert_eq!(races[0].results.len(), 2);
    let winner = &races[0].results[0];
    assert!(winner.finished && winner.lap_ticks.len() == 1, "{winner:?}");
    assert_eq!(winner.best_lap_ticks, Some(winner.lap_ticks[0]));
    assert_eq!(store.best_laps().unwrap().len(), 1);

    // Race 1's replay is whole and indexed; race 2 left no file, half or whole.
    let files: Vec<String> = std::fs::read_dir(dir.join("replays"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().into_string().unwrap())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    assert!(files[0].ends_with(".hrp"), "{files:?}");
    let bytes = std::fs::read(dir.join("replays").join(&files[0])).unwrap();
    let replay = sim_core::replay::Replay::decode(&bytes).unwrap();
    assert_eq!(replay.results.len(), 2);
    hempster::replays::verify(&catalog(), &replay).unwrap();
    let indexed = store.replays(10, None).unwrap();
    assert_eq!(indexed.len(), 1);
    assert_eq!(indexed[0].file, files[0]);

    // The server comes back on the same database and serves that race and its replay.
    let (mut again, addr) = serve(&dir);
    let body = http_get(addr, "/api/results").await;
    assert!(body.starts_with("HTTP/1.1 200"), "{body}");
    assert!(body.contains(code.as_deref().unwrap()), "{body}");
    let (head, served) = http_get_bytes(addr, &format!("/replays/{}.hrp", indexed[0].id)).await;
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert_eq!(served, bytes);
    again.0.kill().unwrap();
    again.0.wait().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
