//! Replay size and re-simulation speed for `cargo xtask bench`.
//!
//! Usage: `cargo run --release -p sim-core --example replay_timing -- [cars...]` (default 1
//! 16). For each size, one lap of the ring is raced twice and recorded: once by autopilots
//! (no inputs to keep: the replay is keyframes and the set-up), once by people at this
//! machine, each car's controls given every tick by a driver of its own (a new input nearly
//! every tick, as a gamepad or wheel gives: the input log's worst case). Each replay is then
//! verified (raced again from the file, every keyframe checked) and timed.
//!
//! Prints one JSON line per race: `{"cars","drivers","race_s","bytes","input_bytes",
//! "bytes_per_car_minute","verify_s","times_real_time","keyframes"}`.

use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView};
use sim_core::blueprint::{Assembly, builtin_car};
use sim_core::progress::DriveLine;
use sim_core::race::{Driver, Grid, Phase};
use sim_core::replay::{Recorder, Replay, TrackRef, verify};
use sim_core::tick::seconds;
use std::time::Instant;

fn main() {
    let mut sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|arg| arg.parse().expect("car counts are whole numbers"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![1, 16];
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
    let bytes = std::fs::read(path).expect("the shipped ring");
    let (ring, _) = sim_core::track::glb::read("ring", &bytes).expect("a valid track");
    let file = TrackRef {
        name: "ring".into(),
        digest: sim_core::track::file_digest(&bytes),
    };
    for n in sizes {
        let cars: Vec<Assembly> = (0..n)
            .map(|k| builtin_car(if k % 2 == 0 { "p917" } else { "hatch" }).expect("built in"))
            .collect();
        for people in [false, true] {
            let replay = race(&ring, &file, &cars, people);
            let encoded = replay.encode();
            let t0 = Instant::now();
            let verified = verify(&replay, &ring, file.digest, &cars).expect("it verifies");
            let verify_s = t0.elapsed().as_secs_f64();
            let race_s = seconds(verified.ticks);
            let input_bytes: usize = replay.inputs.iter().map(|(_, b)| b.len()).sum();
            println!(
                "{}",
                serde_json::json!({
                    "cars": n,
                    "drivers": if people { "people" } else { "autopilots" },
                    "race_s": race_s,
                    "bytes": encoded.len(),
                    "input_bytes": input_bytes,
                    "bytes_per_car_minute": encoded.len() as f64 / n as f64 / (race_s / 60.0),
                    "verify_s": verify_s,
                    "times_real_time": race_s / verify_s,
                    "keyframes": verified.keyframes,
                })
            );
        }
    }
}

/// One lap of `track` by `cars`, recorded: every car driven by the autopilot, or (`people`)
/// by a driver of its own through the controls, as a person at this machine.
fn race(
    track: &sim_core::track::Track,
    file: &TrackRef,
    cars: &[Assembly],
    people: bool,
) -> Replay {
    let driver = if people {
        Driver::Controls(Default::default())
    } else {
        Driver::Autopilot
    };
    let entries: Vec<(&Assembly, Driver)> = cars.iter().map(|a| (a, driver)).collect();
    let mut grid = Grid::new(track, 1, &entries).expect("a grid");
    let ids: Vec<_> = grid.cars().iter().map(|c| c.id).collect();
    let line = DriveLine::new(track.drive_line.clone());
    let mut pilots: Vec<Autopilot> = ids
        .iter()
        .map(|&id| Autopilot::for_car(grid.world(), id, line.clone(), AutopilotTuning::default()))
        .collect();
    let names = (1..=cars.len()).map(|k| format!("Driver {k}")).collect();
    let mut recorder = Recorder::new(&grid, file.clone(), names, 0);
    while grid.race().phase() != Phase::Over {
        if people {
            for (id, pilot) in ids.iter().zip(&mut pilots) {
                if let Some(view) = CarView::of(grid.world(), *id) {
                    let input = pilot.drive(&view);
                    grid.set_driver(*id, Driver::Controls(input));
                }
            }
        }
        grid.step();
        recorder.stepped(&grid);
    }
    recorder.replay(&grid)
}
