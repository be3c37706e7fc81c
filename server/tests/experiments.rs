//! The experiments over HTTP: the server lists its experiment files (and says why it refuses
//! one), hands one to the browser, takes a recorded run only when it races again as a
//! faithful run of it, keeps its measures in SQLite and gives them as CSV.

mod common;

use common::*;
use hempster::catalog::Catalog;
use hempster::replays::Retention;
use hempster::store::Store;
use hempster::{AppState, Limits};
use std::path::PathBuf;

/// A short car-following study: the lead brakes once, 8 s after the start.
const SHORT: &str = r#"
title = "Short"
track = "long_road"
duration_s = 20
[road]
lane_width = 3.75
[traffic]
oncoming_per_km = 2
span_m = 1000
[[traffic.cars]]
name = "lead"
ahead_m = 40
[[events]]
name = "brake"
when = { kind = "time", s = 8 }
do = { kind = "lead_brakes", car = "lead", decel_m_s2 = 6, to_kmh = 20 }
[[conditions]]
name = "baseline"
[[conditions]]
name = "slow"
motor = { delay_ms = 250 }
"#;

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "hempster-experiments-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("experiments")).unwrap();
    std::fs::write(dir.join("experiments/short.toml"), SHORT).unwrap();
    std::fs::write(
        dir.join("experiments/broken.toml"),
        "track = \"long_road\"\nduration_s = \"long\"\n",
    )
    .unwrap();
    dir
}

async fn server(dir: &std::path::Path) -> std::net::SocketAddr {
    let mut state = AppState::new(
        Catalog::builtin(),
        Limits::default(),
        Store::in_memory().unwrap(),
    );
    state
        .keep_replays(dir.join("replays"), Retention::default())
        .unwrap();
    state.experiments = dir.join("experiments");
    start_state(state).await
}

#[tokio::test]
async fn a_run_is_kept_only_when_it_races_again_as_a_faithful_run_and_its_measures_come_as_csv() {
    let dir = folder("runs");
    let addr = server(&dir).await;
    // The list: the short study, and the broken file with its line.
    let list = json_body(&http_get(addr, "/api/experiments").await);
    assert_eq!(list["experiments"][0]["name"], "short", "{list}");
    assert_eq!(
        list["experiments"][0]["conditions"],
        serde_json::json!(["baseline", "slow"])
    );
    assert_eq!(list["experiments"][0]["runs"], 0);
    assert_eq!(list["refused"][0]["name"], "broken");
    assert!(
        list["refused"][0]["error"]
            .as_str()
            .unwrap()
            .contains("broken.toml:2:"),
        "{list}"
    );
    // One for the browser: every default filled in, and the digest a run must name.
    let one = json_body(&http_get(addr, "/api/experiments/short").await);
    assert_eq!(one["experiment"]["car"], "hatch");
    assert_eq!(one["experiment"]["events"][0]["do"]["kind"], "lead_brakes");
    let catalog = Catalog::builtin();
    let e = hempster::experiments::load(&dir.join("experiments"), "short", &catalog).unwrap();
    assert_eq!(one["digest"], format!("{:016x}", e.digest()));
    // Its text, read as the browser reads it, is the same experiment.
    let source = one["source"].as_str().unwrap();
    let read =
        sim_core::experiment::parse("short.toml", source, &["long_road"], &["hatch"]).unwrap();
    assert_eq!(read.digest(), e.digest());
    assert!(
        http_get(addr, "/api/experiments/nothing")
            .await
            .starts_with("HTTP/1.1 404")
    );
    assert!(
        http_get(addr, "/api/experiments/broken")
            .await
            .starts_with("HTTP/1.1 422")
    );

    // A run, recorded as the browser records one, submitted: raced again, kept.
    let (measured, replay) =
        hempster::experiments::run_stand_in("short", &e, "slow", 600, &catalog, true).unwrap();
    let replay = replay.unwrap();
    let response = http_request(
        addr,
        "POST",
        "/api/experiments/short/runs",
        &replay.encode(),
    )
    .await;
    assert!(response.starts_with("HTTP/1.1 201"), "{response}");
    let kept = json_body(&response);
    assert_eq!(kept["condition"], "slow");
    let brt = kept["measures"]["events"][0]["brake_reaction_time_s"]
        .as_f64()
        .unwrap();
    assert_eq!(Some(brt), measured.events[0].brake_reaction_time_s);
    // 600 ms of reaction, 250 ms of motor delay, and the tick brake lights take to be seen.
    assert!((brt - (72.0 + 30.0 + 1.0) / 120.0).abs() < 1e-9, "{brt}");
    assert!(kept["replay"].as_i64().is_some(), "{kept}");

    // Refused: an edited run, a run of another experiment, something not a replay.
    let mut edited = replay.clone();
    edited.study.as_mut().unwrap().condition = "baseline".into();
    let response = http_request(
        addr,
        "POST",
        "/api/experiments/short/runs",
        &edited.encode(),
    )
    .await;
    assert!(response.starts_with("HTTP/1.1 422"), "{response}");
    let response = http_request(
        addr,
        "POST",
        "/api/experiments/other/runs",
        &replay.encode(),
    )
    .await;
    assert!(
        response.starts_with("HTTP/1.1 422") && response.contains("not of `other`"),
        "{response}"
    );
    let response = http_request(addr, "POST", "/api/experiments/short/runs", b"hello").await;
    assert!(response.starts_with("HTTP/1.1 422"), "{response}");

    // The CSV: a row per measure of the one run kept, ready for R or pandas.
    let (head, body) = http_get_bytes(addr, "/api/experiments/short/results.csv").await;
    assert!(head.contains("text/csv"), "{head}");
    let csv = String::from_utf8(body).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], hempster::experiments::CSV_HEADER);
    let records = hempster::experiments::measure_records(&measured);
    assert_eq!(rows.len(), 1 + records.len());
    let brake = rows
        .iter()
        .find(|r| r.contains(",brake,") && r.contains("brake_reaction_time_s"))
        .expect("the brake reaction time row");
    let fields: Vec<&str> = brake.split(',').collect();
    assert_eq!(fields[0], "short");
    assert_eq!(fields[2], "autopilot");
    assert_eq!(fields[3], "slow");
    assert_eq!(fields[7], "8");
    assert_eq!(fields[9].parse::<f64>().unwrap(), brt);
    assert!(rows.iter().any(|r| r.contains(",,,sdlp_m,")), "{csv}");
    let list = json_body(&http_get(addr, "/api/experiments").await);
    assert_eq!(list["experiments"][0]["runs"], 1);
}
