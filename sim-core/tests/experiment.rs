//! Experiments run headless: the shipped files parse, the stand-in participant's reaction
//! delay comes back as its brake reaction time, steering noise widens the lane position,
//! and traffic keeps its headway without colliding.

use sim_core::autopilot::{StandIn, place_on};
use sim_core::blueprint::{BUILTIN_CARS, builtin_car};
use sim_core::experiment::{Experiment, Run, RunResults, Trigger, parse, rerun};
use sim_core::race::Driver;
use sim_core::replay::{Replay, TrackRef};
use sim_core::tick::TICK_HZ;
use sim_core::track::{BUILTIN_TRACKS, builtin_track};
use sim_core::traffic::{CAR_LENGTH, Idm};

fn names<T>(list: &[(&'static str, T)]) -> Vec<&'static str> {
    list.iter().map(|(n, _)| *n).collect()
}

fn experiment(file: &str) -> Experiment {
    let text = std::fs::read_to_string(format!(
        "{}/../experiments/{file}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    parse(file, &text, &names(BUILTIN_TRACKS), &names(BUILTIN_CARS)).unwrap()
}

fn run(e: &Experiment, condition: &str, reaction_ms: u32) -> (Run, RunResults) {
    let track = builtin_track(&e.track).unwrap();
    let car = builtin_car(&e.car).unwrap();
    let traffic = builtin_car(&e.traffic.car).unwrap();
    let driver = Driver::StandIn(StandIn {
        reaction: (reaction_ms as u64 * TICK_HZ as u64 + 500) / 1000,
        ..StandIn::default()
    });
    let mut r = Run::new(e, condition, driver, &track, &car, &traffic).unwrap();
    while !r.is_over() {
        r.step();
    }
    let results = r.results();
    (r, results)
}

/// The car-following study cut to its first braking.
fn first_braking() -> Experiment {
    let mut e = experiment("car_following.toml");
    e.duration_s = 60.0;
    e.events.truncate(1);
    e
}

#[test]
fn the_stand_in_s_reaction_delay_is_its_brake_reaction_time() {
    let e = first_braking();
    let (_, results) = run(&e, "baseline", 700);
    let ev = &results.events[0];
    assert_eq!(ev.event, "lead brakes 1");
    let brt = ev.brake_reaction_time_s.expect("it braked");
    // It sees the brake lights a tick after the lead brakes (they come on as its step
    // ends), then acts 84 ticks late: 85 ticks.
    assert!(
        (brt - 0.7).abs() <= 2.0 / TICK_HZ as f64,
        "brake reaction time {brt} s"
    );
    assert!(!ev.collision, "{ev:?}");
    assert!(ev.min_ttc_s.is_some_and(|t| t > 0.5), "{ev:?}");
    // The lead slowed from 80 to 30 km/h at 6 m/s²: the follower had to brake hard too.
    assert!(ev.max_decel_m_s2.is_some_and(|d| d > 3.0), "{ev:?}");
}

#[test]
fn a_later_reaction_gives_a_longer_brake_reaction_time_and_a_shorter_time_to_collision() {
    let e = first_braking();
    let (_, quick) = run(&e, "baseline", 300);
    let (_, slow) = run(&e, "baseline", 1000);
    let (q, s) = (&quick.events[0], &slow.events[0]);
    assert!(
        (q.brake_reaction_time_s.unwrap() - 0.3).abs() <= 2.0 / 120.0,
        "{q:?}"
    );
    assert!(
        (s.brake_reaction_time_s.unwrap() - 1.0).abs() <= 2.0 / 120.0,
        "{s:?}"
    );
    assert!(s.min_ttc_s.unwrap() < q.min_ttc_s.unwrap(), "{q:?} {s:?}");
}

#[test]
fn steering_noise_widens_the_lane_position() {
    let mut e = experiment("lane_keeping.toml");
    e.duration_s = 60.0;
    let (_, calm) = run(&e, "baseline", 0);
    let (_, noisy) = run(&e, "alcohol_like", 0);
    let (a, b) = (calm.run.sdlp_m.unwrap(), noisy.run.sdlp_m.unwrap());
    assert!(b > 1.5 * a, "SDLP {a} m sober, {b} m impaired");
    assert!(calm.run.lane_exceedances == 0, "{:?}", calm.run);
    assert_eq!(calm.run.collisions, 0);
}

#[test]
fn traffic_keeps_its_headway_and_never_collides_on_its_own() {
    // Dense traffic both ways on the long road, the stand-in among it.
    let mut e = experiment("car_following.toml");
    e.events.clear();
    e.duration_s = 120.0;
    // 20 cars a km: a car every 50 m, closer than free flow at 80 km/h (1.5 s is 35 m of
    // gap), so that most follow.
    e.traffic.per_km = 20.0;
    e.traffic.span_m = 1500.0;
    e.traffic.oncoming_per_km = 6.0;
    let track = builtin_track(&e.track).unwrap();
    let hatch = builtin_car("hatch").unwrap();
    let stand_in = Driver::StandIn(StandIn::default());
    let mut r = Run::new(&e, "baseline", stand_in, &track, &hatch, &hatch).unwrap();
    let mut gaps = Vec::new();
    let mut touched = Vec::new();
    while !r.is_over() {
        r.step();
        let grid = r.grid();
        touched.extend(grid.world().cars_touching());
        if r.elapsed() < 60 * TICK_HZ as u64 || !r.elapsed().is_multiple_of(12) {
            continue;
        }
        // Each car of the race's way and the one ahead of it in its lane: its gap, and the
        // gap the model keeps at its speed in equilibrium, (s0 + v T) / sqrt(1 - (v/v0)^4).
        let line = grid.line();
        let placed: Vec<(f64, f32, f32, Idm)> = grid
            .cars()
            .iter()
            .filter_map(|c| Some((c, c.traffic().filter(|t| !t.spec().oncoming)?)))
            .map(|(c, t)| {
                let p = grid.world().world_position(c.id).unwrap();
                let (s, lateral) = place_on(line, c.place(), p);
                let v = grid.world().body_frame(c.id).unwrap().linvel.length();
                (s, lateral, v, t.spec().idm)
            })
            .collect();
        for &(s, lateral, v, idm) in &placed {
            let ahead = placed
                .iter()
                .filter(|o| (o.1 - lateral).abs() < 1.5 && o.0 > s + 1.0)
                .map(|o| o.0 - s - CAR_LENGTH as f64)
                .fold(f64::MAX, f64::min);
            let r = (v / idm.desired_speed).min(0.95) as f64;
            let equilibrium =
                (idm.min_gap + v * idm.time_headway) as f64 / (1.0 - r.powi(4)).sqrt();
            if ahead < 80.0 && v > 5.0 {
                gaps.push((ahead, equilibrium));
            }
        }
    }
    assert!(touched.is_empty(), "{touched:?}");
    assert!(gaps.len() > 1000, "{} followers seen", gaps.len());
    // Followers settle at the model's gap: the median is within 10 % of it (a car still
    // closing on a slower one, or falling back, is off it for a while).
    let mut errors: Vec<f64> = gaps.iter().map(|(g, eq)| (g - eq).abs() / eq).collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(median < 0.10, "median gap error {median}");
    let closest = gaps.iter().map(|g| g.0).fold(f64::MAX, f64::min);
    assert!(closest > 10.0, "closest gap {closest} m");
    let grid = r.grid();
    for c in grid.cars().iter().filter(|c| c.traffic().is_some()) {
        let frame = grid.world().body_frame(c.id).unwrap();
        assert!(
            frame.linvel.length() > 5.0,
            "car {} at {} m/s",
            c.id.0,
            frame.linvel.length()
        );
        assert!(
            c.place().distance < 4.0,
            "car {} {} m off the line",
            c.id.0,
            c.place().distance
        );
    }
}

/// A recording of `e` under `condition` driven by `driver` (a person's controls are
/// steered each tick by `steer`), and its measures.
fn record(
    e: &Experiment,
    condition: &str,
    driver: Driver,
    steer: impl Fn(u64) -> Option<f32>,
) -> (Replay, RunResults) {
    let track = builtin_track(&e.track).unwrap();
    let hatch = builtin_car("hatch").unwrap();
    let person = matches!(driver, Driver::Controls(_));
    let mut r = Run::new(e, condition, driver, &track, &hatch, &hatch).unwrap();
    let digest = sim_core::track::file_digest(track_bytes(&e.track));
    let file = TrackRef {
        name: e.track.clone(),
        digest,
    };
    r.record(file, "P1", 0);
    while !r.is_over() {
        if let Some(s) = steer(r.grid().tick()) {
            let me = r.participant();
            let input = sim_core::input::DriverInput {
                steering: s,
                throttle: 0.5,
                ..Default::default()
            };
            r.grid_mut().set_driver(me, Driver::Controls(input));
        }
        // A person who answers the detection task 0.4 s after each stimulus appears (a
        // stand-in answers by itself).
        if person && r.stimuli().iter().any(|s| s.onset + 48 == r.grid().tick()) {
            r.answer();
        }
        r.step();
    }
    (r.replay("x").unwrap(), r.results())
}

fn track_bytes(name: &str) -> &'static [u8] {
    BUILTIN_TRACKS.iter().find(|(n, _)| *n == name).unwrap().1
}

fn rerun_of(e: &Experiment, replay: &Replay) -> Result<RunResults, String> {
    let track = builtin_track(&e.track).unwrap();
    let hatch = builtin_car("hatch").unwrap();
    let digest = sim_core::track::file_digest(track_bytes(&e.track));
    rerun(e, replay, &track, digest, &hatch, &hatch)
}

#[test]
fn a_recorded_run_raced_again_gives_the_same_measures_and_an_edited_one_is_refused() {
    let mut e = first_braking();
    e.duration_s = 20.0;
    e.events[0].when = Trigger::Time { s: 8.0 };
    e.detection = experiment("lane_keeping.toml").detection;
    // A person whose steering wanders a little, under the delayed condition.
    let (replay, measured) = record(&e, "delayed", Driver::Controls(Default::default()), |t| {
        Some(0.02 * ((t as f32) / 90.0).sin())
    });
    let replay = Replay::decode(&replay.encode()).unwrap();
    assert_eq!(rerun_of(&e, &replay).unwrap(), measured);
    assert!(measured.events[0].onset_s == 8.0, "{measured:?}");
    let d = measured.detection.as_ref().unwrap();
    assert!(d.drt_hits >= 3 && d.drt_hits == d.drt_stimuli, "{d:?}");
    assert!((d.drt_mean_rt_s.unwrap() - 0.4).abs() < 1e-9, "{d:?}");
    // It is a replay like any other: it plays back, traffic and orders and all.
    let track = builtin_track(&e.track).unwrap();
    let digest = sim_core::track::file_digest(track_bytes(&e.track));
    let cars = sim_core::replay::builtin_cars(&replay).unwrap();
    sim_core::replay::verify(&replay, &track, digest, &cars).unwrap();
    // The stand-in's run too.
    let (stand_in, measured) = record(&e, "baseline", Driver::StandIn(StandIn::default()), |_| {
        None
    });
    assert_eq!(rerun_of(&e, &stand_in).unwrap(), measured);

    // An event moved: the experiment fires it where it belongs, and the state differs.
    let mut moved = replay.clone();
    let order = moved
        .changes
        .iter_mut()
        .find(|c| {
            matches!(
                c.change,
                sim_core::race::CarChange::Order(sim_core::traffic::TrafficOrder::Brake { .. })
            )
        })
        .unwrap();
    order.tick += 24;
    assert!(rerun_of(&e, &moved).unwrap_err().contains("differs"));
    // Another condition's run, or a run of an experiment since edited, is not this one.
    let mut other = replay.clone();
    other.study.as_mut().unwrap().condition = "baseline".into();
    assert!(rerun_of(&e, &other).is_err());
    let mut edited = e.clone();
    edited.events[0].when = Trigger::Time { s: 9.0 };
    assert!(
        rerun_of(&edited, &replay)
            .unwrap_err()
            .contains("has changed")
    );
    // Answers moved, or inputs changed, after the fact.
    let mut answered = replay.clone();
    answered.study.as_mut().unwrap().answers[0] -= 30;
    assert!(rerun_of(&e, &answered).is_ok_and(|r| r != measured));
    // Inputs changed after the fact.
    let mut steered = replay.clone();
    steered.inputs[0].1[3] ^= 0x10;
    assert!(rerun_of(&e, &steered).is_err());
}

#[test]
fn the_stand_in_answers_the_detection_task_inside_its_visual_field_only() {
    let mut e = experiment("lane_keeping.toml");
    e.duration_s = 60.0;
    let (_, seen) = run(&e, "baseline", 500);
    let d = seen.detection.expect("the experiment has a detection task");
    // A stimulus every 3 to 5 s over a minute.
    assert!((11..=20).contains(&d.drt_stimuli), "{d:?}");
    assert_eq!(d.drt_hits, d.drt_stimuli, "{d:?}");
    assert_eq!(d.drt_hit_rate, Some(1.0));
    assert!((d.drt_mean_rt_s.unwrap() - 0.5).abs() < 1e-9, "{d:?}");
    assert_eq!(d.drt_false_alarms, 0);
    // With the field narrowed to 12 degrees it sees only the 8 degree ones.
    e.conditions[0].visual.field_deg = 12.0;
    let (r, narrowed) = run(&e, "baseline", 500);
    let n = narrowed.detection.unwrap();
    let inside = r
        .stimuli()
        .iter()
        .filter(|s| s.onset < r.grid().tick() && s.eccentricity_deg <= 12.0)
        .count() as u32;
    assert!(
        inside > 0 && inside < n.drt_stimuli,
        "{inside} of {}",
        n.drt_stimuli
    );
    assert_eq!(n.drt_hits, inside);
    assert_eq!(n.drt_misses, n.drt_stimuli - inside);
}

#[test]
fn speed_signs_stand_right_of_the_lane_where_the_road_and_its_events_set_the_limit() {
    let e = experiment("lane_keeping.toml");
    let track = builtin_track(&e.track).unwrap();
    let hatch = builtin_car("hatch").unwrap();
    let r = Run::new(
        &e,
        "baseline",
        Driver::StandIn(StandIn::default()),
        &track,
        &hatch,
        &hatch,
    )
    .unwrap();
    let kmh: Vec<f32> = r.signs().iter().map(|s| s.kmh).collect();
    // The road's 80 at the start; 60 at 3000 m and 80 again at 4500 m (distance events).
    assert_eq!(kmh, [80.0, 60.0, 80.0]);
    let me = r.grid().world().world_position(r.participant()).unwrap();
    let line = sim_core::progress::DriveLine::new(track.drive_line.clone());
    let start = e.participant.start_m;
    for (sign, along) in r.signs().iter().zip([30.0, 3000.0, 4500.0]) {
        let (p, dir) = line.point_at(start + along);
        // Right of the line by the lane (3.75 m) and 1.5 m more: 5.25 m.
        let left = dir.truncate().normalize().perp();
        let off = (sign.position - p).truncate().dot(left);
        assert!((off + 5.25).abs() < 0.01, "{off} m left of the line");
        // Facing the way the participant drives.
        let facing = glam::DVec2::new(-(sign.heading as f64).sin(), (sign.heading as f64).cos());
        assert!(facing.dot(dir.truncate().normalize()) > 0.99);
    }
    assert!(r.signs()[0].position.distance(me) < 40.0);
}
