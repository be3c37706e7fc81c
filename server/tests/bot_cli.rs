//! `hempster bot` as a user runs it, against `hempster serve` as a real process: with
//! `--room new` the bots make a room of their own, print its code while they run, race and
//! report every car home.

mod common;

use common::{Server, serve_process};
use sim_core::protocol::{ROOM_CODE_ALPHABET, ROOM_CODE_LEN};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// `hempster serve` with its clock `time_scale` times real time and its database in `dir`.
fn serve(dir: &Path, time_scale: &str) -> (Server, SocketAddr) {
    let dir = dir.display().to_string();
    serve_process(&[
        "--time-scale",
        time_scale,
        "--tracks",
        "assets/tracks",
        "--data-dir",
        &dir,
    ])
}

/// The body of `GET path`, which must answer 200.
fn http_get(addr: SocketAddr, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    assert!(text.starts_with("HTTP/1.1 200"), "{text}");
    let body = &text[text.find("\r\n\r\n").expect("a header") + 4..];
    body.to_string()
}

/// The room codes `/api/rooms` lists.
fn listed_rooms(addr: SocketAddr) -> Vec<String> {
    let rooms: serde_json::Value = serde_json::from_str(&http_get(addr, "/api/rooms")).unwrap();
    rooms
        .as_array()
        .expect("a list of rooms")
        .iter()
        .filter_map(|r| r["code"].as_str().map(str::to_string))
        .collect()
}

/// Waits up to 10 s for `done`.
fn eventually(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !done() {
        assert!(Instant::now() < deadline, "{what} within 10 s");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn bots_host_a_room_of_their_own_print_its_code_and_race_it() {
    let dir = std::env::temp_dir().join(format!("hempster-bot-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Twice real time: a 917's lap of the ring in about 45 s. (Bots steer from snapshots,
    // which come at 60 Hz of wall clock whatever the room's clock: the faster the room
    // runs, the worse they drive.)
    let (_server, addr) = serve(&dir, "2");
    let mut bots = Command::new(env!("CARGO_BIN_EXE_hempster"))
        .args(["bot", "--room", "new", "--count", "3", "--laps", "1"])
        .arg("--url")
        .arg(format!("ws://{addr}/ws"))
        .current_dir(root())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the hempster binary");
    let stdout = bots.stdout.take().unwrap();
    let mut bots = Server(bots);
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });

    // The code comes first, while the bots run.
    let first = lines
        .recv_timeout(Duration::from_secs(30))
        .expect("`room CODE` within 30 s");
    let code = first
        .strip_prefix("room ")
        .unwrap_or_else(|| panic!("`room CODE`, not {first:?}"))
        .to_string();
    assert!(
        code.len() == ROOM_CODE_LEN && code.chars().all(|c| ROOM_CODE_ALPHABET.contains(c)),
        "{code:?}"
    );
    assert!(listed_rooms(addr).contains(&code), "{code} is open");

    // One lap: the bots lap the ring in 85 to 190 s of race time in traffic (the server
    // classifies the rest 120 s after the winner), so they are home within four minutes
    // of wall clock, and print one JSON object.
    let deadline = Instant::now() + Duration::from_secs(240);
    let status = loop {
        if let Some(status) = bots.0.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the bots finished within 240 s");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success(), "{status}");
    let rest: Vec<String> = lines.iter().collect();
    let summary: serde_json::Value =
        serde_json::from_str(rest.last().expect("a summary")).expect("one JSON object");
    assert_eq!(summary["room"], code.as_str(), "{summary}");
    assert_eq!(summary["bots"], 3, "{summary}");
    // The race ran to its end: the winner took the flag (a bot stuck in traffic may be
    // classified unfinished 120 s after it; all three are in the stored results below).
    assert!(
        summary["finished"].as_u64().unwrap() >= 1,
        "the winner took the flag: {summary}"
    );
    assert!(summary["snapshots"].as_u64().unwrap() > 0, "{summary}");
    // The race is stored (off the room's thread), and the room closes with its last bot.
    eventually("the race is stored", || {
        http_get(addr, "/api/results").contains(&code)
    });
    eventually("the room is closed", || !listed_rooms(addr).contains(&code));
    let body = http_get(addr, "/api/results");
    let json = &body[body.find('{').expect("a JSON body")..];
    let results: serde_json::Value = serde_json::from_str(json).expect("JSON");
    let race = results["races"]
        .as_array()
        .and_then(|r| r.iter().find(|r| r["room"] == code.as_str()))
        .expect("the race");
    assert_eq!(race["results"].as_array().map(Vec::len), Some(3), "{race}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_new_room_takes_at_most_a_room_of_bots() {
    // Refused before any connection: 65 players do not fit in a room.
    let out = Command::new(env!("CARGO_BIN_EXE_hempster"))
        .args(["bot", "--room", "new", "--count", "65"])
        .args(["--url", "ws://127.0.0.1:9/ws"])
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1 to 64 players"), "{err}");
    assert!(out.stdout.is_empty());
}
