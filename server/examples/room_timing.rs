//! The cost of a room tick on the server for `cargo xtask bench`: physics, race rules and,
//! every other tick, the snapshot built, delta-coded once against the previous snapshot (the
//! baseline every client on a LAN has acknowledged by then) and framed for every client (one
//! client a car), as `hempster serve` does it, without the sockets.
//!
//! Usage: `cargo run --release -p hempster --example room_timing -- [cars...]` (default
//! 1 8 16 64). Autopilot drivers race the ring; after the countdown and 5 s of racing, 30 s
//! of ticks are timed one by one. Prints one JSON line per size:
//! `{"cars","p50_us","p99_us","snapshot_bytes","bytes_per_car","kbit_per_s_per_client"}`
//! (sizes are means over the timed snapshots; bytes per car counts only the cars' bits).

use hempster::session::{Entry, Session};
use sim_core::protocol::{ServerMessage, encode_server};
use sim_core::snapshot::{SERVER_HISTORY, SnapshotHistory};
use sim_core::tick::TICK_HZ;
use std::time::Instant;

const WARMUP_TICKS: u64 = 360 + 5 * TICK_HZ as u64;
const TIMED_TICKS: u64 = 30 * TICK_HZ as u64;
/// WebSocket framing of a server frame of 126..65535 bytes (unmasked).
const FRAME_HEADER: usize = 4;

fn main() {
    let mut sizes: Vec<u32> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("car counts are whole numbers"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![1, 8, 16, 64];
    }
    let ring = sim_core::track::builtin_track("ring").expect("the shipped ring");
    for n in sizes {
        let entries: Vec<Entry> = (0..n)
            .map(|k| Entry {
                car: k,
                blueprint: if k % 2 == 0 { "p917" } else { "hatch" }.into(),
                person: None,
                name: format!("Autopilot {}", k + 1),
                aids: None,
            })
            .collect();
        // The room records its race as it goes: the digest is the file's in a room.
        let file = sim_core::replay::TrackRef {
            name: "ring".into(),
            digest: 0,
        };
        let mut session = Session::new(&ring, file, 3, &entries).expect("a session");
        while session.tick() < WARMUP_TICKS {
            session.step();
        }
        let mut us = Vec::with_capacity(TIMED_TICKS as usize);
        let mut history = SnapshotHistory::new(SERVER_HISTORY);
        let (mut frames, mut frame_bytes, mut car_bytes) = (0usize, 0usize, 0usize);
        for _ in 0..TIMED_TICKS {
            let t0 = Instant::now();
            session.step();
            if session.tick().is_multiple_of(2) {
                let seq = session.tick() as u32 / 2;
                let (reference, cars) = session.cars();
                let baseline = history.newest().map(|(s, _)| s);
                let packed = cars.encode(reference, history.newest().map(|(_, c)| c));
                for client in 0..n {
                    let frame = encode_server(&ServerMessage::Snapshot {
                        seq,
                        tick: session.tick(),
                        baseline,
                        reference: reference.to_array(),
                        last_input: Some(session.tick() - u64::from(client % 3)),
                        cars: packed.clone(),
                    })
                    .expect("fits a frame");
                    frames += 1;
                    frame_bytes += frame.len();
                    std::hint::black_box(frame);
                }
                car_bytes += packed.len();
                history.push(seq, cars);
            }
            us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        let snapshot_bytes = frame_bytes as f64 / frames as f64;
        let bytes_per_car = car_bytes as f64 / (frames as f64 / n as f64) / n as f64;
        us.sort_by(f64::total_cmp);
        let kbit = (snapshot_bytes + FRAME_HEADER as f64) * 60.0 * 8.0 / 1000.0;
        println!(
            "{{\"cars\":{n},\"p50_us\":{:.1},\"p99_us\":{:.1},\"snapshot_bytes\":{snapshot_bytes:.1},\"bytes_per_car\":{bytes_per_car:.2},\"kbit_per_s_per_client\":{kbit:.1}}}",
            us[us.len() / 2],
            us[us.len() * 99 / 100]
        );
    }
}
