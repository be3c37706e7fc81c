//! Every race a room runs is kept as a replay, listed and downloadable; a replay raced
//! elsewhere is uploaded, raced again and counted on the leaderboard only when it verifies;
//! the archive keeps within its retention and heals itself after a crash.

mod common;

use common::*;
use hempster::replays::{Archive, Retention};
use hempster::store::Store;
use hempster::{AppState, Limits};
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView};
use sim_core::blueprint::builtin_car;
use sim_core::progress::DriveLine;
use sim_core::protocol::{ClientMessage, InputFrame, ServerMessage};
use sim_core::race::{Driver, Grid, Phase};
use sim_core::replay::{Recorder, Replay, TrackRef};
use std::path::PathBuf;
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hempster-replays-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A server 100 times real time keeping its replays in `dir`.
async fn server(dir: PathBuf) -> std::net::SocketAddr {
    let limits = Limits {
        time_scale: 100.0,
        ..Limits::default()
    };
    let mut state = AppState::new(catalog(), limits, Store::in_memory().unwrap());
    state.keep_replays(dir, Retention::default()).unwrap();
    start_state(state).await
}

fn ring_ref() -> TrackRef {
    let (_, bytes) = sim_core::track::BUILTIN_TRACKS
        .iter()
        .find(|(n, _)| *n == "ring")
        .unwrap();
    TrackRef {
        name: "ring".into(),
        digest: sim_core::track::file_digest(bytes),
    }
}

/// A browser's local race as the web client runs it: one person at this machine in a 917
/// (driven by a driver of its own through the controls), one lap of the ring, to the flag.
fn local_race() -> Replay {
    let track = sim_core::track::builtin_track("ring").unwrap();
    let car = builtin_car("p917").unwrap();
    let mut grid = Grid::new(&track, 1, &[(&car, Driver::Controls(Default::default()))]).unwrap();
    let me = grid.cars()[0].id;
    let line = DriveLine::new(track.drive_line.clone());
    let mut pilot = Autopilot::for_car(grid.world(), me, line, AutopilotTuning::default());
    let mut recorder = Recorder::new(&grid, ring_ref(), vec!["Ada".into()], 1_800_000_000);
    while grid.race().phase() != Phase::Over {
        let input = pilot.drive(&CarView::of(grid.world(), me).unwrap());
        grid.set_driver(me, Driver::Controls(input));
        grid.step();
        recorder.stepped(&grid);
    }
    recorder.replay(&grid)
}

#[tokio::test]
async fn every_race_a_room_runs_is_kept_listed_and_verifies_when_downloaded() {
    let dir = scratch("room");
    let addr = server(dir.clone()).await;
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create_laps("p917", 1)).await;
    let (code, ..) = lobby(&mut ada).await;
    send(&mut ada, &ClientMessage::SetBots { count: 2 }).await;
    lobby(&mut ada).await;
    // Someone watches to the end: a room nobody is in closes (and keeps its race as far
    // as it ran).
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &ClientMessage::Spectate { code }).await;
    lobby(&mut cy).await;
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    // Ada drives off the grid for a while, then walks away: her car is parked and leaves.
    // Her inputs go a quarter of a second ahead of the server's tick (a room at 100 times
    // real time steps past an input sent for its present tick before it arrives), until
    // the server says it applied some and the race is past its countdown.
    let mut sent = 0u64;
    loop {
        if let ServerMessage::Snapshot {
            tick, last_input, ..
        } = recv(&mut ada).await
        {
            if last_input.is_some() && tick > 600 {
                break;
            }
            if tick + 30 > sent {
                let first = sent.max(tick + 30);
                let frames = vec![
                    InputFrame {
                        throttle: 255,
                        steering: 10,
                        ..Default::default()
                    };
                    30
                ];
                send(&mut ada, &ClientMessage::Inputs { first, frames }).await;
                sent = first + 30;
            }
        }
    }
    drop(ada);
    // The race runs on with the bots; once it ends its replay is listed. Cy, watching,
    // marks a moment of Ada's drive as it goes on: the server confirms it to him.
    let watching = tokio::spawn(async move {
        let (mut ada_car, mut marked, mut confirmed) = (None, false, None);
        loop {
            match recv(&mut cy).await {
                ServerMessage::Countdown { grid, .. } => ada_car = grid.first().copied(),
                ServerMessage::Snapshot { tick, .. } if tick > 700 && !marked => {
                    let car = ada_car.expect("the grid came first");
                    let note = "late on the brakes".to_string();
                    send(
                        &mut cy,
                        &ClientMessage::Mark {
                            tick: 500,
                            car,
                            note,
                        },
                    )
                    .await;
                    marked = true;
                }
                ServerMessage::Marked {
                    tick,
                    car,
                    author,
                    note,
                } => {
                    confirmed = Some((tick, car, author, note));
                }
                ServerMessage::Results(_) => break,
                _ => {}
            }
        }
        (cy, confirmed, ada_car)
    });
    let listed = tokio::time::timeout(Duration::from_secs(120), async {
        loop {
            let list = json_body(&http_get(addr, "/api/replays").await);
            if !list["replays"].as_array().unwrap().is_empty() {
                break list;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    })
    .await
    .expect("the race ends and is kept within two minutes");
    let (cy, confirmed, ada_car) = watching.await.unwrap();
    drop(cy);
    assert_eq!(
        confirmed,
        Some((
            500,
            ada_car.unwrap(),
            "Cy".into(),
            "late on the brakes".into()
        ))
    );
    let entry = &listed["replays"][0];
    assert_eq!(entry["track"], "ring");
    assert_eq!(entry["source"], "server");
    let cars = entry["cars"].as_array().unwrap();
    assert_eq!(cars.len(), 3);
    assert_eq!(cars[0]["name"], "Ada");
    assert_eq!(cars[0]["driver"], "person");
    assert_eq!(cars[1]["name"], "Autopilot 1");
    assert!(cars[1]["best_lap_s"].as_f64().unwrap() > 30.0, "{entry}");

    let (head, bytes) = http_get_bytes(addr, entry["url"].as_str().unwrap()).await;
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert!(head.contains("hempster-"), "{head}");
    assert_eq!(bytes.len() as u64, entry["bytes"].as_u64().unwrap());
    let replay = Replay::decode(&bytes).unwrap();
    // Ada's inputs, her leaving and her car's leaving are in it, and it races again to the
    // bit here as on the server.
    assert!(
        replay
            .inputs
            .iter()
            .any(|(id, b)| *id == replay.cars[0].id && !b.is_empty())
    );
    assert!(!replay.changes.is_empty());
    // Cy's marker is in it, of Ada's car (first on the grid), at the moment he asked.
    let marks: Vec<_> = replay
        .markers
        .iter()
        .map(|m| (m.tick, m.car, m.author.as_str(), m.note.as_str()))
        .collect();
    assert_eq!(marks, [(500, 0, "Cy", "late on the brakes")]);
    hempster::replays::verify(&catalog(), &replay).unwrap();
    // No temporary file is left, and nothing else is in the folder.
    let files: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let missing = http_get(addr, "/replays/999").await;
    assert!(missing.starts_with("HTTP/1.1 404"), "{missing}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Uploads `replay`, which must be refused (422); the reason.
async fn refused(addr: std::net::SocketAddr, replay: &Replay) -> String {
    let response = http_request(addr, "POST", "/api/replays", &replay.encode()).await;
    assert!(response.starts_with("HTTP/1.1 422"), "{response}");
    json_body(&response)["error"].as_str().unwrap().to_string()
}

#[tokio::test]
async fn an_uploaded_lap_counts_only_when_it_races_again_to_the_bit() {
    let dir = scratch("upload");
    let addr = server(dir.clone()).await;
    let replay = tokio::task::spawn_blocking(local_race).await.unwrap();
    let lap = replay.results[0].best.unwrap();

    let taken = http_request(addr, "POST", "/api/replays", &replay.encode()).await;
    assert!(taken.starts_with("HTTP/1.1 201"), "{taken}");
    let taken = json_body(&taken);
    assert_eq!(taken["best_laps"][0]["name"], "Ada");
    let board = json_body(&http_get(addr, "/api/leaderboard?track=ring&car=p917").await);
    assert_eq!(board["laps"][0]["name"], "Ada");
    assert_eq!(board["laps"][0]["lap_ticks"], lap);
    assert_eq!(board["laps"][0]["replay"], taken["id"]);

    // A quicker lap written into the results, and inputs edited: refused, saying why; the
    // leaderboard is as it was.
    let mut quicker = replay.clone();
    quicker.results[0].best = Some(lap - 600);
    quicker.results[0].lap_times[0] -= 600;
    assert!(refused(addr, &quicker).await.contains("the results differ"));
    let mut steered = replay.clone();
    let bytes = &mut steered.inputs[0].1;
    let k = bytes.len() / 3;
    bytes[k] = bytes[k].wrapping_add(50);
    let why = refused(addr, &steered).await;
    assert!(why.contains("first differs at tick"), "{why}");
    // Not a replay; cut short; too large; another track; a car this server lacks.
    let garbage = http_request(addr, "POST", "/api/replays", b"hello").await;
    assert!(garbage.contains("not a Hempster replay"), "{garbage}");
    let encoded = replay.encode();
    let cut = http_request(addr, "POST", "/api/replays", &encoded[..encoded.len() / 2]).await;
    assert!(cut.contains("cut short"), "{cut}");
    let huge = vec![0u8; hempster::replays::api::MAX_UPLOAD_BYTES + 1];
    let huge = http_request(addr, "POST", "/api/replays", &huge).await;
    assert!(huge.starts_with("HTTP/1.1 413"), "{huge}");
    let mut elsewhere = replay.clone();
    elsewhere.track.name = "monza".into();
    let why = refused(addr, &elsewhere).await;
    assert!(
        why.contains("this server has no track `monza` (it has ring)"),
        "{why}"
    );
    let mut delorean = replay.clone();
    delorean.cars[0].blueprint = "delorean".into();
    assert!(refused(addr, &delorean).await.contains("no car `delorean`"));

    // More racing than the server races again for an upload: refused before it is tried.
    let mut long = replay.clone();
    long.cars = vec![replay.cars[0].clone(); 5];
    long.keyframes.last_mut().unwrap().tick = sim_core::replay::MAX_REPLAY_TICKS;
    let long = http_request(addr, "POST", "/api/replays", &long.encode()).await;
    assert!(long.starts_with("HTTP/1.1 413"), "{long}");
    assert!(long.contains("600 car-minutes"), "{long}");

    let board = json_body(&http_get(addr, "/api/leaderboard?track=ring&car=p917").await);
    assert_eq!(board["laps"].as_array().unwrap().len(), 1, "{board}");
    let list = json_body(&http_get(addr, "/api/replays").await);
    assert_eq!(list["replays"].as_array().unwrap().len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test]
async fn a_replays_lap_summary_agrees_with_its_results_and_is_worked_out_once() {
    let dir = scratch("laps");
    let addr = server(dir.clone()).await;
    let replay = tokio::task::spawn_blocking(local_race).await.unwrap();
    let lap = replay.results[0].best.unwrap();
    let taken = json_body(&http_request(addr, "POST", "/api/replays", &replay.encode()).await);
    let id = taken["id"].as_i64().unwrap();

    let first = http_get(addr, &format!("/api/replays/{id}/laps")).await;
    assert!(first.starts_with("HTTP/1.1 200"), "{first}");
    let laps = json_body(&first);
    assert_eq!(
        (laps["track"].as_str(), laps["sectors"].as_u64()),
        (Some("ring"), Some(3))
    );
    let car = &laps["cars"][0];
    assert_eq!(
        (car["grid"].as_u64(), car["name"].as_str()),
        (Some(1), Some("Ada"))
    );
    // Its one lap, as the race timed it, in three sectors that add up to it.
    let one = &car["laps"][0];
    assert_eq!(one["complete"], true);
    let time = one["time_s"].as_f64().unwrap();
    assert_eq!(time, lap as f64 / 120.0);
    let sectors: Vec<f64> = one["sectors_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(sectors.len(), 3);
    assert!(
        (sectors.iter().sum::<f64>() - time).abs() < 1e-9,
        "{sectors:?}"
    );
    let top = one["top_speed_kmh"].as_f64().unwrap();
    let corners = one["corners"].as_array().unwrap();
    assert!(
        !corners.is_empty()
            && corners
                .iter()
                .all(|c| c["speed_kmh"].as_f64().unwrap() < top)
    );
    assert!(
        (0.2..2.0).contains(&one["max_lateral_g"].as_f64().unwrap()),
        "{one}"
    );
    // Kept beside the replay: asked again, the same answer without racing it again.
    let kept: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".laps.json"))
        .collect();
    assert_eq!(kept.len(), 1);
    let again = http_get(addr, &format!("/api/replays/{id}/laps")).await;
    assert_eq!(json_body(&again), laps);
    let none = http_get(addr, "/api/replays/999/laps").await;
    assert!(none.starts_with("HTTP/1.1 404"), "{none}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_archive_keeps_within_its_retention_and_heals_after_a_crash() {
    let dir = scratch("retention");
    let store = Store::in_memory().unwrap();
    let keep = |count, bytes| Retention {
        max_count: count,
        max_bytes: bytes,
    };
    let replay = local_race();
    let listed = || -> Vec<i64> {
        store
            .replays(10, None)
            .unwrap()
            .iter()
            .map(|r| r.id)
            .collect()
    };
    let archive = Archive::open(dir.clone(), store.clone(), keep(2, 1 << 30)).unwrap();
    let ids: Vec<i64> = (0..3)
        .map(|_| archive.save(&replay, "ROOM1", "server").unwrap())
        .collect();
    // The oldest went, file and row.
    assert_eq!(listed(), [ids[2], ids[1]]);
    assert!(archive.read(ids[0]).unwrap().is_none());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
    // By size: room for one file only.
    let size = replay.encode().len() as u64;
    let small = Archive::open(dir.clone(), store.clone(), keep(100, size + size / 2)).unwrap();
    let last = small.save(&replay, "ROOM1", "server").unwrap();
    assert_eq!(listed(), [last]);

    // A crash mid-write leaves a temporary file; one between the rename and the index, a
    // file the index lacks; a file removed by hand, a row without its file.
    std::fs::write(dir.join("123-ROOM2-1-0.hrp.tmp"), &replay.encode()[..100]).unwrap();
    std::fs::write(dir.join("124-ROOM2-1-1.hrp"), replay.encode()).unwrap();
    let file = store.replay_file(last).unwrap().unwrap();
    std::fs::remove_file(dir.join(file)).unwrap();
    Archive::open(dir.clone(), store.clone(), keep(100, 1 << 30)).unwrap();
    let rows = store.replays(10, None).unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0].file, "124-ROOM2-1-1.hrp");
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, ["124-ROOM2-1-1.hrp"]);
    let _ = std::fs::remove_dir_all(&dir);
}
