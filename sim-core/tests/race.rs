//! Whole races of autopilot cars on the ring under the race rules, and a car that leaves
//! the proving ground's world after its flag.

use glam::{DVec2, DVec3};
use serde_json::Value;
use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::race::{Driver, Grid, Phase, RaceEvent};
use sim_core::scenario::{RaceConfig, run_race};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::StartSlot;
use sim_core::world::{Spawn, World};
use sim_core::world_space::WorldPosition;

fn ring() -> sim_core::track::Track {
    sim_core::track::builtin_track("ring").unwrap()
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

/// The race loop's refactorings change no behaviour: eight cars on the ring for 50 s end in
/// the state they have ended in since before the race loops became one (`hempster sim
/// --scenario race --track ring --cars 8 --laps 1 --car blueprints/CarAssembly1.xml --car
/// blueprints/Hatch.xml --ticks 6000` prints it). A change that means to change the physics
/// records the new digest here and says so.
#[test]
fn an_eight_car_race_on_the_ring_ends_in_its_recorded_state() {
    let assemblies = cars();
    let refs: Vec<&Assembly> = assemblies.iter().collect();
    let config = RaceConfig {
        cars: 8,
        laps: 1,
        max_ticks: Some(6000),
    };
    let out = run_race(&refs, &ring(), &config).expect("a race");
    assert_eq!(out["ticks"], 6000, "{out}");
    assert_eq!(out["state_digest"], "7444553fbde9b3a0");
}

/// A 917 on the autopilot and a hatch standing still (so the race goes on after the 917's
/// flag) on the shipped proving ground, one lap, on the race loop every race runs on.
struct PadRace {
    grid: Grid,
    ids: [EntityId; 2],
    /// The 917's resets: (tick, where it was put).
    resets: Vec<(Tick, DVec3)>,
    finished: Option<Tick>,
    /// The track's bounding box, world m.
    bounds: (DVec3, DVec3),
}

impl PadRace {
    fn new() -> PadRace {
        let pad = sim_core::track::builtin_track("proving_ground").unwrap();
        let cars = self::cars();
        // The hatch waits inside the skidpad circle, 30 m from the line: on its grid slot,
        // 240 m away, it would count as lost and be put on the line in the 917's way.
        let inside = StartSlot {
            position: DVec3::new(0.0, 110.0, 0.0),
            heading: 0.0,
        };
        let entries = [
            (&cars[0], Driver::Autopilot, pad.start_slots[0]),
            (&cars[1], Driver::Controls(DriverInput::default()), inside),
        ];
        let grid = Grid::placed(&pad, 1, &entries).unwrap();
        let ids = [0, 1].map(|k| grid.cars()[k].id);
        PadRace {
            grid,
            ids,
            resets: Vec::new(),
            finished: None,
            bounds: pad.bounds().unwrap(),
        }
    }

    fn world(&self) -> &World {
        self.grid.world()
    }

    /// The 917 driven by these controls from now on, or by its autopilot again.
    fn drive(&mut self, manual: Option<DriverInput>) {
        let driver = manual.map_or(Driver::Autopilot, Driver::Controls);
        self.grid.set_driver(self.ids[0], driver);
    }

    fn step(&mut self) {
        let stepped = self.grid.step();
        let now = self.grid.tick();
        for event in stepped.events {
            match event {
                RaceEvent::Reset { car, position, .. } => {
                    assert_eq!(car, self.ids[0], "only the 917 leaves the world");
                    self.resets.push((now, position));
                }
                RaceEvent::Finished { car, .. } if car == self.ids[0] => {
                    self.finished = Some(now);
                }
                _ => {}
            }
        }
    }
}

#[test]
fn a_finished_car_that_falls_off_the_world_is_put_back_on_the_line() {
    let hz = TICK_HZ as Tick;
    let mut run = PadRace::new();
    while run.finished.is_none() {
        run.step();
        assert!(
            run.grid.tick() < 90 * hz,
            "the 917 has not finished in 90 s"
        );
    }
    assert_eq!(
        run.grid.race().phase(),
        Phase::Racing,
        "the hatch is still out"
    );
    let result = run.grid.race().results()[0].clone();
    assert!(result.finished && result.car == run.ids[0], "{result:?}");
    // Its grid slot is 240 m from the skidpad circle: it is put on the line as lost on its
    // way there.
    println!(
        "finished after {} ticks, reset {:?} on the way",
        run.grid.tick(),
        run.resets
    );
    run.resets.clear();

    // Put it on the apron outside the pad's east wall, 7.5 m from the mesh's edge, heading
    // east at 20 m/s on a steady throttle: it drives off the edge of the world. (The box's
    // margin is 50 m, so it is free fall, not the bounds, that catches it.)
    let edge = run.bounds.1.x;
    let off = Spawn {
        position: WorldPosition::from_world(DVec3::new(edge - 7.5, 0.0, 0.0)),
        heading: -std::f32::consts::FRAC_PI_2,
        speed: 20.0,
    };
    run.grid.place(run.ids[0], off);
    run.drive(Some(DriverInput {
        throttle: 0.3,
        ..DriverInput::default()
    }));
    let placed = run.grid.tick();
    let (mut left_edge, mut sink, mut fastest) = (None, 0.0f32, 0.0f32);
    while run.resets.is_empty() {
        run.step();
        let p = run.world().world_position(run.ids[0]).unwrap();
        let v = run.world().body_frame(run.ids[0]).unwrap().linvel;
        if p.x > edge && left_edge.is_none() {
            left_edge = Some(run.grid.tick());
        }
        if run.resets.is_empty() {
            (sink, fastest) = (sink.max(-v.z), fastest.max(v.length()));
        }
        assert!(run.grid.tick() < placed + 5 * hz, "not put back in 5 s");
    }
    let (reset_at, position) = run.resets[0];
    let left_edge = left_edge.unwrap_or_else(|| panic!("reset before the edge, at {reset_at}"));
    println!(
        "off the edge {} ticks after it was placed, reset {} ticks after that; sinking at {sink:.2} m/s, {fastest:.2} m/s at most",
        left_edge - placed,
        reset_at - left_edge
    );
    // 20 m/s covers the 7.5 m in 0.38 s. Past the edge the car tips over it and then falls
    // free: the rules reset it after 0.5 s off every surface, when free fall has made
    // 4.9 m/s. Within 1 s of the edge (9.8 m/s at most), not the seconds it fell for.
    assert!(reset_at - left_edge <= hz, "{} ticks", reset_at - left_edge);
    assert!(sink < 9.81, "sinking at {sink} m/s");
    assert!(fastest < 20.0 + 9.81, "{fastest} m/s");

    // Back on the line (the skidpad circle, r = 40 m round (0, 100)) and there it stays:
    // 10 s on the autopilot with no other reset, and its result stands.
    let from_centre = |p: DVec3| (p.truncate() - DVec2::new(0.0, 100.0)).length();
    assert!((from_centre(position) - 40.0).abs() < 0.5, "{position}");
    run.drive(None);
    for _ in 0..10 * hz {
        run.step();
        let v = run.world().body_frame(run.ids[0]).unwrap().linvel;
        assert!(v.length() < 40.0, "{} m/s", v.length());
    }
    let p = run.world().world_position(run.ids[0]).unwrap();
    assert!(
        (from_centre(p) - 40.0).abs() < 10.0 && p.z.abs() < 1.0,
        "{p}"
    );
    assert_eq!(run.resets.len(), 1, "put back once only: {:?}", run.resets);
    assert_eq!(run.grid.race().results()[0], result);
}
