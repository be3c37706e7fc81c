//! Snapshot sizes measured on a real race: 16 autopilot cars on the ring, every car's state
//! quantized every second tick (60 Hz) as the server sends it, delta-coded against a
//! baseline as old as a client's acknowledgement would be.

use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::scenario::{HeadlessRace, RaceConfig};
use sim_core::snapshot::{CarSnapshot, SnapshotCars};
use sim_core::tick::TICK_HZ;

fn ring() -> sim_core::track::Track {
    sim_core::track::builtin_track("ring").unwrap()
}

#[test]
fn a_sixteen_car_race_delta_codes_to_at_most_six_bytes_a_car() {
    let cars: Vec<Assembly> = ["CarAssembly1.xml", "Hatch.xml"]
        .iter()
        .map(|p| load_assembly(&builtin_source(), p).unwrap().assembly)
        .collect();
    let refs: Vec<&Assembly> = cars.iter().collect();
    let config = RaceConfig {
        cars: 16,
        laps: 1,
        max_ticks: None,
    };
    let mut race = HeadlessRace::new(&refs, &ring(), &config).unwrap();
    let reference = race.world().origin();
    let ids: Vec<u32> = (0..16).collect();
    let mut history: Vec<SnapshotCars> = Vec::new();
    // (baseline age in snapshots) -> (bytes, cars)
    let ages = [1usize, 3, 6];
    let mut totals = [(0usize, 0usize); 3];
    let mut absolute = (0usize, 0usize);
    // The countdown (3 s) and 30 s of racing.
    for _ in 0..33 * TICK_HZ {
        race.step();
        let world = race.world();
        if !world.tick().is_multiple_of(2) {
            continue;
        }
        let now = SnapshotCars {
            tick: world.tick(),
            cars: world
                .car_ids()
                .iter()
                .zip(&ids)
                .map(|(&car, &id)| {
                    (
                        id,
                        CarSnapshot::of(reference, &world.car_state(car).unwrap()),
                    )
                })
                .collect(),
        };
        // While driving: from Go on.
        if world.tick() > 4 * u64::from(TICK_HZ) {
            for (k, &age) in ages.iter().enumerate() {
                let base = &history[history.len() - age];
                let bytes = now.encode(reference, Some(base));
                let back = SnapshotCars::decode(&bytes, reference, Some(base), now.tick, &ids);
                assert_eq!(back.as_ref(), Some(&now), "tick {}", now.tick);
                totals[k].0 += bytes.len();
                totals[k].1 += now.cars.len();
            }
            absolute.0 += now.encode(reference, None).len();
            absolute.1 += now.cars.len();
        }
        history.push(now);
    }
    let per_car: Vec<f64> = totals.iter().map(|&(b, n)| b as f64 / n as f64).collect();
    println!(
        "bytes a car: absolute {:.2}; delta against 1, 3, 6 snapshots back {:.2} {:.2} {:.2}",
        absolute.0 as f64 / absolute.1 as f64,
        per_car[0],
        per_car[1],
        per_car[2]
    );
    // The design's target, on a LAN (the acknowledgement back before the next snapshot).
    assert!(per_car[0] <= 6.0, "{per_car:?}");
    // Older baselines cost more but stay under the absolute form.
    assert!(
        per_car[0] < per_car[1] && per_car[1] < per_car[2],
        "{per_car:?}"
    );
    assert!(per_car[2] < absolute.0 as f64 / absolute.1 as f64);
}
