//! The autopilot on the shipped tracks: it laps every circuit in every shipped car without
//! putting a wheel off the road.

use sim_core::blueprint::builtin_car;
use sim_core::scenario::{self, Config, Scenario};
use sim_core::track::Track;

fn shipped(name: &str) -> Track {
    sim_core::track::builtin_track(name).expect("a shipped track")
}

/// Runs the lap scenario and returns its JSON summary.
fn lap(car: &str, track: &str, laps: u32) -> serde_json::Value {
    let assembly = builtin_car(car).expect("a built-in car");
    let config = Config {
        scenario: Scenario::Lap,
        track: Some(shipped(track)),
        laps,
        ..Config::default()
    };
    scenario::run(&assembly, &config, |_| {}).expect("a lap run")
}

fn assert_clean_laps(car: &str, track: &str, laps: u32, slowest_s: f64) {
    let out = lap(car, track, laps);
    let times: Vec<f64> = serde_json::from_value(out["lap_times_s"].clone()).unwrap();
    assert_eq!(times.len(), laps as usize, "{car} on {track}: {out}");
    assert_eq!(out["off_track_s"], 0.0, "{car} on {track}: {out}");
    // Flying laps (after the first) are quicker than this bound, set from the road length
    // and a speed any working driver beats, so a crawling autopilot also fails.
    for t in &times[1..] {
        assert!(
            *t < slowest_s,
            "{car} on {track}: lap {t} s > {slowest_s} s"
        );
    }
}

// The ring is 3705 m: 100 km/h on average is a 133 s lap; the 917 averages about 180 km/h
// (73 s) and the hatch about 140 km/h (96 s).
#[test]
fn the_917_laps_the_ring_on_the_road() {
    assert_clean_laps("p917", "ring", 2, 85.0);
}

#[test]
fn the_hatch_laps_the_ring_on_the_road() {
    assert_clean_laps("hatch", "ring", 2, 110.0);
}

// The skidpad circle of the proving ground, 251 m round: 14.5 s is 62 km/h, a ~0.75 g
// circle at R = 40 m.
#[test]
fn both_cars_lap_the_skidpad_circle() {
    assert_clean_laps("p917", "proving_ground", 2, 16.0);
    assert_clean_laps("hatch", "proving_ground", 2, 17.0);
}

// The long road is a 26 km loop: 1 lap each, at least 150 km/h on average (625 s).
#[test]
fn both_cars_drive_the_long_road_to_its_far_end_and_back() {
    let out = lap("p917", "long_road", 1);
    assert_eq!(out["laps"], 1, "{out}");
    assert_eq!(out["off_track_s"], 0.0, "{out}");
    assert!(out["lap_times_s"][0].as_f64().unwrap() < 625.0, "{out}");
    let out = lap("hatch", "long_road", 1);
    assert_eq!(out["laps"], 1, "{out}");
    assert_eq!(out["off_track_s"], 0.0, "{out}");
}
