//! The cost of a race tick on the ring for `cargo xtask bench`: autopilots, race rules,
//! vehicles, collisions and all.
//!
//! Usage: `cargo run --release -p sim-core --example race_timing -- [cars...]` (default 16
//! 64). Runs the countdown and the first seconds of racing untimed (the field is packed
//! closest then), then times single ticks for 30 s of racing.
//!
//! Then the same cars go through the same ticks again in a bare world on the same track:
//! spawned on the same slots and given, tick by tick, the inputs their drivers gave in the
//! race, so each tick is the race's physics without the race loop (views, autopilots,
//! rules). While no rule reset a car the two worlds stay equal to the bit, which is checked.
//!
//! Prints one JSON line per size: `{"cars","median_us_per_tick","p99_us_per_tick",
//! "us_per_car_tick","world_median_us_per_tick","world_p99_us_per_tick","same_state",
//! "resets","digest"}`; `same_state` says whether the bare world ended in the race's state
//! (it cannot once the rules have reset a car: `resets`).

use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::scenario::{HeadlessRace, RaceConfig};
use sim_core::tick::TICK_HZ;
use sim_core::world::{Spawn, World};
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
        let ids: Vec<_> = race.grid().cars().iter().map(|c| c.id).collect();
        // Each tick's inputs as the world took them (gated, sanitized; the autopilots
        // request no gears, so none is lost when the vehicle clears its request).
        let mut inputs: Vec<Vec<DriverInput>> = Vec::new();
        let countdown = race.race().rules().countdown;
        let timed_from = countdown + WARMUP_S * hz;
        while race.world().tick() < timed_from {
            race.step();
            inputs.push(taken(race.world(), &ids));
        }
        let mut us: Vec<f64> = (0..TIMED_S * hz)
            .map(|_| {
                let start = Instant::now();
                race.step();
                let took = start.elapsed().as_secs_f64() * 1e6;
                inputs.push(taken(race.world(), &ids));
                took
            })
            .collect();
        let mut bare = World::on_track(&ring).expect("the ring");
        for (k, slot) in ring.start_slots.iter().take(n as usize).enumerate() {
            bare.spawn(refs[k % refs.len()], Spawn::on_slot(slot, 0.0));
        }
        let mut world_us = Vec::with_capacity(us.len());
        for (t, tick_inputs) in inputs.iter().enumerate() {
            for (&id, &input) in ids.iter().zip(tick_inputs) {
                bare.set_input(id, input);
            }
            let start = Instant::now();
            bare.step();
            if t as u64 >= timed_from {
                world_us.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
        let same = bare.state_digest() == race.world().state_digest();
        // A rule's reset moves a car in the race and not in the bare world.
        let resets: u32 = race.grid().cars().iter().map(|c| c.resets).sum();
        let quantiles = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v[v.len() / 2], v[v.len() * 99 / 100])
        };
        let (median, p99) = quantiles(&mut us);
        let (world_median, world_p99) = quantiles(&mut world_us);
        println!(
            "{{\"cars\":{n},\"median_us_per_tick\":{median:.2},\"p99_us_per_tick\":{p99:.2},\"us_per_car_tick\":{:.2},\"world_median_us_per_tick\":{world_median:.2},\"world_p99_us_per_tick\":{world_p99:.2},\"same_state\":{same},\"resets\":{resets},\"digest\":\"{:016x}\"}}",
            median / f64::from(n),
            race.world().state_digest()
        );
    }
}

/// The inputs `world`'s cars `ids` took on its last tick.
fn taken(world: &World, ids: &[EntityId]) -> Vec<DriverInput> {
    ids.iter()
        .map(|&id| world.vehicle(id).expect("racing").input)
        .collect()
}
