//! The cost of a race tick on the ring for `cargo xtask bench`: autopilots, race rules,
//! vehicles, collisions and all.
//!
//! Usage: `cargo run --release -p sim-core --example race_timing -- [cars...]` (default 16
//! 64). Runs the countdown and the first seconds of racing untimed (the field is packed
//! closest then), then times single ticks for 30 s of racing. Prints one JSON line per size:
//! `{"cars","median_us_per_tick","p99_us_per_tick","us_per_car_tick","digest"}`.

use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::scenario::{HeadlessRace, RaceConfig};
use sim_core::tick::TICK_HZ;
use std::time::Instant;

const WARMUP_S: u64 = 5;
const TIMED_S: u64 = 30;

fn main() {
    let mut sizes: Vec<u32> = std::env::args()
        .skip(1)
        .map(|arg| arg.parse().expect("car counts are whole numbers"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![16, 64];
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
    let bytes = std::fs::read(path).expect("the shipped ring");
    let (ring, _) = sim_core::track::glb::read("ring", &bytes).expect("a valid track");
    let cars: Vec<Assembly> = ["CarAssembly1.xml", "Hatch.xml"]
        .iter()
        .map(|p| {
            load_assembly(&builtin_source(), p)
                .expect("a built-in car")
                .assembly
        })
        .collect();
    let refs: Vec<&Assembly> = cars.iter().collect();
    let hz = TICK_HZ as u64;
    for n in sizes {
        let config = RaceConfig {
            cars: n,
            laps: 1,
            max_ticks: None,
        };
        let mut race = HeadlessRace::new(&refs, &ring, &config).expect("a race");
        let countdown = race.race().rules().countdown;
        while race.world().tick() < countdown + WARMUP_S * hz {
            race.step();
        }
        let mut us: Vec<f64> = (0..TIMED_S * hz)
            .map(|_| {
                let start = Instant::now();
                race.step();
                start.elapsed().as_secs_f64() * 1e6
            })
            .collect();
        us.sort_by(f64::total_cmp);
        let median = us[us.len() / 2];
        let p99 = us[us.len() * 99 / 100];
        println!(
            "{{\"cars\":{n},\"median_us_per_tick\":{median:.2},\"p99_us_per_tick\":{p99:.2},\"us_per_car_tick\":{:.2},\"digest\":\"{:016x}\"}}",
            median / f64::from(n),
            race.world().state_digest()
        );
    }
}
