//! Whole races of autopilot cars on the ring under the race rules.

use serde_json::Value;
use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::scenario::{RaceConfig, run_race};
use sim_core::track::glb;

fn ring() -> sim_core::track::Track {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
    let bytes = std::fs::read(path).expect("the shipped ring");
    glb::read("ring", &bytes).expect("a valid track").0
}

fn cars() -> Vec<Assembly> {
    ["CarAssembly1.xml", "Hatch.xml"]
        .iter()
        .map(|p| {
            load_assembly(&builtin_source(), p)
                .expect("a built-in car")
                .assembly
        })
        .collect()
}

fn race(cars: u32, laps: u32) -> Value {
    let assemblies = self::cars();
    let refs: Vec<&Assembly> = assemblies.iter().collect();
    let config = RaceConfig {
        cars,
        laps,
        max_ticks: None,
    };
    run_race(&refs, &ring(), &config).expect("a race")
}

/// Every classified row: finished ones first, in place order; lap times add up to the
/// total; the best lap is the quickest.
fn assert_consistent(out: &Value, cars: usize, laps: u64) {
    let results = out["results"].as_array().expect("results");
    assert_eq!(results.len(), cars, "{out}");
    for (k, r) in results.iter().enumerate() {
        assert_eq!(r["place"], k as u64 + 1, "{r}");
        let times: Vec<f64> = serde_json::from_value(r["lap_times_s"].clone()).unwrap();
        assert_eq!(times.len() as u64, r["laps"].as_u64().unwrap(), "{r}");
        if r["finished"] == true {
            let total = r["total_s"].as_f64().unwrap();
            assert!((times.iter().sum::<f64>() - total).abs() < 1e-6, "{r}");
            let best = times.iter().copied().fold(f64::INFINITY, f64::min);
            assert_eq!(r["best_lap_s"].as_f64().unwrap(), best, "{r}");
        }
    }
    // Among cars on the lead lap, the places follow the total times.
    let lead: Vec<f64> = results
        .iter()
        .filter(|r| r["finished"] == true && r["laps"] == laps)
        .map(|r| r["total_s"].as_f64().unwrap())
        .collect();
    assert!(lead.windows(2).all(|w| w[0] <= w[1]), "{lead:?}");
}

#[test]
fn four_cars_race_two_laps_and_all_take_the_flag() {
    let out = race(4, 2);
    assert_eq!(out["over"], true, "{out}");
    assert_consistent(&out, 4, 2);
    for r in out["results"].as_array().unwrap() {
        assert_eq!(r["finished"], true, "{r}");
        assert_eq!(r["laps"], 2, "{r}");
    }
    // A 917 wins: it laps the ring some 25 s quicker than the hatch (the lap scenario).
    assert_eq!(out["results"][0]["blueprint"], "CarAssembly1", "{out}");
}

#[test]
fn a_sixteen_car_race_is_deterministic() {
    let (a, b) = (race(16, 1), race(16, 1));
    assert_eq!(a["state_digest"], b["state_digest"]);
    assert_eq!(a, b);
    assert_eq!(a["over"], true, "{a}");
    assert_consistent(&a, 16, 1);
    // Regression: the two grid columns used to drift together off the start, crash and
    // need resets; now the drivers hold their lanes while a car is alongside.
    for r in a["results"].as_array().unwrap() {
        assert_eq!(r["finished"], true, "{r}");
        assert_eq!(r["resets"], 0, "{r}");
    }
}
