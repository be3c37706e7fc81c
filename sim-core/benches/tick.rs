//! Criterion benchmark of the simulation tick: `tick/1`, `tick/8`, `tick/64` time one
//! `Fleet::step(1)` of a fleet of that many cars, after a 240-tick warm-up.
//!
//! Run with `cargo bench -p sim-core --bench tick` (or `cargo xtask bench`).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sim_core::bench::Fleet;
use std::hint::black_box;
use std::time::{Duration, Instant};

const FLEET_SIZES: [u32; 3] = [1, 8, 64];
/// Two seconds of driving: lets the cars settle and get moving before we time them.
const WARMUP_TICKS: u32 = 240;
/// Criterion asks for as many iterations as fit in its time budget (hundreds of simulated
/// minutes at small fleets), by which time the cars would have driven anywhere; so a fleet
/// is timed for at most this many ticks and then replaced by a freshly warmed one.
const EPISODE_TICKS: u64 = 1200;

fn warmed(cars: u32) -> Fleet {
    let mut fleet = Fleet::new(cars);
    fleet.step(WARMUP_TICKS);
    fleet
}

fn tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("tick");
    for cars in FLEET_SIZES {
        // Reports car-ticks per second next to the time per tick.
        group.throughput(Throughput::Elements(cars.into()));
        group.bench_with_input(BenchmarkId::from_parameter(cars), &cars, |b, &cars| {
            b.iter_custom(|iters| {
                let mut timed = Duration::ZERO;
                let mut left = iters;
                while left > 0 {
                    let mut fleet = warmed(cars);
                    let n = left.min(EPISODE_TICKS);
                    let start = Instant::now();
                    for _ in 0..n {
                        fleet.step(black_box(1));
                    }
                    timed += start.elapsed();
                    black_box(fleet.digest());
                    left -= n;
                }
                timed
            });
        });
    }
    group.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
