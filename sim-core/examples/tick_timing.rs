//! Native side of the native-vs-WASM tick cost comparison in `cargo xtask bench`.
//!
//! Usage: `cargo run --release -p sim-core --example tick_timing -- [cars...]` (default 1 8 64).
//! Prints one JSON line per fleet size: `{"cars","median_us_per_tick","us_per_car_tick","digest"}`.
//! `tests/wasm/bench.mjs` follows the same protocol with the WASM build, so the lines compare;
//! the digest shows both ran the same simulation.

use sim_core::bench::Fleet;
use std::hint::black_box;
use std::time::Instant;

// Keep in step with tests/wasm/bench.mjs.
const WARMUP_TICKS: u32 = 240;
const SAMPLES: usize = 15;
const TICKS_PER_SAMPLE: u32 = 120;

fn main() {
    let mut sizes: Vec<u32> = std::env::args()
        .skip(1)
        .map(|arg| arg.parse().expect("fleet sizes are whole numbers"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![1, 8, 64];
    }
    for cars in sizes {
        let mut fleet = Fleet::new(cars);
        fleet.step(WARMUP_TICKS);
        let mut per_tick_us: Vec<f64> = (0..SAMPLES)
            .map(|_| {
                let start = Instant::now();
                // One tick per call, as a client or server steps it.
                for _ in 0..TICKS_PER_SAMPLE {
                    fleet.step(black_box(1));
                }
                start.elapsed().as_secs_f64() * 1e6 / f64::from(TICKS_PER_SAMPLE)
            })
            .collect();
        per_tick_us.sort_by(f64::total_cmp);
        let median = per_tick_us[SAMPLES / 2];
        println!(
            "{{\"cars\":{cars},\"median_us_per_tick\":{median},\"us_per_car_tick\":{},\"digest\":\"{:016x}\"}}",
            median / f64::from(cars),
            fleet.digest()
        );
    }
}
