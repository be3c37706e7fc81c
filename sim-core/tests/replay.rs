//! Replays: a 16-car race on the ring with every kind of driver recorded, raced again from
//! the file and verified; seeking; and every kind of damaged or edited file refused.

use sim_core::aids::Aids;
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView};
use sim_core::blueprint::{Assembly, builtin_car};
use sim_core::ids::EntityId;
use sim_core::progress::DriveLine;
use sim_core::protocol::InputFrame;
use sim_core::race::{CarChange, Driver, Grid, Phase};
use sim_core::replay::{
    self, FORMAT_VERSION, HEAD_BYTES, MAX_REPLAY_BYTES, Recorder, Replay, ReplayError, Replayer,
    TrackRef,
};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::track::{BUILTIN_TRACKS, Track, builtin_track, file_digest};
use std::sync::{Arc, OnceLock};

fn ring() -> Track {
    builtin_track("ring").unwrap()
}

fn ring_digest() -> u64 {
    let (_, bytes) = BUILTIN_TRACKS.iter().find(|(n, _)| *n == "ring").unwrap();
    file_digest(bytes)
}

/// Ticks of the race: to its end, or this many.
const MOST_TICKS: Tick = 150 * TICK_HZ as Tick;

/// One race of 16 cars, one lap, with every way a car is driven and changed:
/// - car 1 is a person at this machine (controls, a new input every tick, from a driver of
///   its own: the worst case for the input log);
/// - car 2 is a person far away whose inputs come in batches of four, some late, who leaves
///   at 20 s and is back at 26 s;
/// - car 3 is a person who leaves at 15 s and never comes back (the car leaves the race);
/// - car 4 is handed from the autopilot to controls at 12 s and back at 17 s;
/// - car 5 is put back on the grid at 30 s, unasked;
/// - the rest are autopilots.
struct Recorded {
    replay: Replay,
    bytes: Vec<u8>,
    /// The state digest after every 100th tick, straight through.
    digests: Vec<(Tick, u64)>,
}

fn recorded() -> &'static Recorded {
    static RECORDED: OnceLock<Recorded> = OnceLock::new();
    RECORDED.get_or_init(record)
}

fn cars() -> Vec<Assembly> {
    (0..16)
        .map(|k| builtin_car(if k % 2 == 0 { "hatch" } else { "p917" }).unwrap())
        .collect()
}

fn record() -> Recorded {
    let track = ring();
    let cars = cars();
    let drivers = [
        Driver::Controls(Default::default()),
        Driver::Scheduled,
        Driver::Scheduled,
    ];
    let entries: Vec<(&Assembly, Driver)> = cars
        .iter()
        .enumerate()
        .map(|(k, a)| (a, drivers.get(k).copied().unwrap_or(Driver::Autopilot)))
        .collect();
    let mut grid = Grid::new(&track, 1, &entries).unwrap();
    let ids: Vec<EntityId> = grid.cars().iter().map(|c| c.id).collect();
    let names = (1..=16).map(|k| format!("Driver {k}")).collect();
    let track_ref = TrackRef {
        name: "ring".into(),
        digest: ring_digest(),
    };
    let mut recorder = Recorder::new(&grid, track_ref, names, 1_800_000_000);
    let line = DriveLine::new(track.drive_line.clone());
    let mut own = Autopilot::for_car(
        grid.world(),
        ids[0],
        line.clone(),
        AutopilotTuning::default(),
    );
    let mut far = Autopilot::for_car(grid.world(), ids[1], line, AutopilotTuning::default());
    let mut far_batch: Vec<InputFrame> = Vec::new();
    let s = |secs: u64| secs * TICK_HZ as Tick;
    let mut digests = Vec::new();
    while grid.race().phase() != Phase::Over && grid.tick() < MOST_TICKS {
        let t = grid.tick();
        let view = |g: &Grid, id| CarView::of(g.world(), id).unwrap();
        let input = own.drive(&view(&grid, ids[0]));
        grid.set_driver(ids[0], Driver::Controls(input));
        if grid
            .car(ids[1])
            .is_some_and(|c| c.driver == Driver::Scheduled)
        {
            far_batch.push(InputFrame::from_input(far.drive(&view(&grid, ids[1]))));
            if far_batch.len() == 4 {
                // Every fifth batch comes a tick late: its first frame is dropped.
                let first = t + 1 - 4 + u64::from(t % 20 == 3);
                grid.schedule(ids[1], first.saturating_sub(0), &far_batch);
                far_batch.clear();
            }
        }
        // The person's driver aids: all on from the start, the automatic off for four
        // seconds (the car holds its gear), then on again.
        if t == 0 {
            grid.set_aids(ids[0], Aids::ALL);
        }
        if t == s(10) {
            grid.set_aids(
                ids[0],
                Aids {
                    automatic: false,
                    ..Aids::ALL
                },
            );
        }
        if t == s(14) {
            grid.set_aids(ids[0], Aids::ALL);
        }
        if t == s(20) {
            grid.park(ids[1], t + s(30));
        }
        if t == s(26) {
            assert!(grid.reclaim(ids[1]));
        }
        if t == s(15) {
            grid.park(ids[2], t + s(5));
        }
        if t == s(12) {
            grid.set_driver(ids[3], Driver::Controls(Default::default()));
        }
        if (s(12)..s(17)).contains(&t) {
            let frame = InputFrame {
                throttle: 255,
                steering: ((t / 30) % 7) as i8 * 10 - 30,
                ..Default::default()
            };
            grid.set_driver(ids[3], Driver::Controls(frame.to_input()));
        }
        if t == s(17) {
            grid.set_driver(ids[3], Driver::Autopilot);
        }
        if t == s(30) {
            let slot = track.start_slots[15];
            assert!(grid.place(ids[4], sim_core::world::Spawn::on_slot(&slot, 5.0)));
        }
        grid.step();
        recorder.stepped(&grid);
        if grid.tick().is_multiple_of(100) {
            digests.push((grid.tick(), grid.world().state_digest()));
        }
    }
    let replay = recorder.replay(&grid);
    let bytes = replay.encode();
    Recorded {
        replay,
        bytes,
        digests,
    }
}

fn verify(replay: &Replay) -> Result<replay::Verified, ReplayError> {
    replay::verify(replay, &ring(), ring_digest(), &cars())
}

#[test]
fn a_sixteen_car_race_recorded_verifies_by_racing_it_again() {
    let rec = recorded();
    let replay = Replay::decode(&rec.bytes).unwrap();
    assert_eq!(replay, rec.replay);
    // Every driver was in the race, and the race reached the flag or the cap.
    assert_eq!(replay.cars.len(), 16);
    assert!(
        replay.results.iter().any(|r| r.finished),
        "{:?}",
        replay.results
    );
    assert!(replay.changes.len() >= 6, "{:?}", replay.changes);
    // Cars 1, 2 and 4 had people's inputs; car 3's person left before the start's end.
    let with_inputs: Vec<u32> = replay.inputs.iter().map(|(c, _)| *c).collect();
    for k in [0, 1, 3] {
        assert!(with_inputs.contains(&replay.cars[k].id), "{with_inputs:?}");
    }
    let verified = verify(&replay).unwrap();
    assert_eq!(verified.ticks, replay.end());
    assert_eq!(verified.keyframes, replay.keyframes.len());
    // The aids' changes are in it, and raced again without them the race goes otherwise.
    let aids = |c: &sim_core::race::Change| matches!(c.change, CarChange::Aids(_));
    assert_eq!(replay.changes.iter().filter(|c| aids(c)).count(), 3);
    let mut without = replay.clone();
    without.changes.retain(|c| !aids(c));
    assert!(verify(&without).is_err(), "the aids changed nothing");
    // The end's keyframe is the race's last digest.
    let last = rec.digests.last().unwrap();
    if last.0 == replay.end() {
        assert_eq!(replay.keyframes.last().unwrap().digest, last.1);
    }
}

#[test]
fn a_replay_is_well_under_the_size_target_per_car_minute() {
    let rec = recorded();
    let minutes = (rec.replay.end() as f64 / TICK_HZ as f64) / 60.0;
    let per_car_minute = rec.bytes.len() as f64 / 16.0 / minutes;
    // The target is 20 KB a car-minute (the goal 8 KB); car 1's input every tick is the
    // worst case a person gives.
    assert!(
        per_car_minute < 8_000.0,
        "{per_car_minute:.0} bytes a car-minute"
    );
}

#[test]
fn seeking_to_a_tick_gives_the_state_of_racing_straight_to_it() {
    let rec = recorded();
    let replay = Arc::new(rec.replay.clone());
    let mut player = Replayer::new(replay.clone(), &ring(), ring_digest(), &cars()).unwrap();
    let &(late, digest) = rec.digests.iter().rev().nth(3).unwrap();
    let &(early, early_digest) = &rec.digests[40];
    // Forward to a late tick, back to an early one (from a checkpoint), forward again.
    player.seek(late).unwrap();
    assert_eq!(player.grid().world().state_digest(), digest);
    assert!(
        player.checkpoints().len() > 10,
        "{:?}",
        player.checkpoints()
    );
    player.seek(early).unwrap();
    assert_eq!(player.tick(), early);
    assert_eq!(player.grid().world().state_digest(), early_digest);
    player.seek(late).unwrap();
    assert_eq!(player.grid().world().state_digest(), digest);
    // Past the end it stops at the end.
    player.seek(Tick::MAX).unwrap();
    assert_eq!(player.tick(), replay.end());
    assert!(player.is_over());
}

#[test]
fn a_clone_of_a_grid_races_on_as_the_original_does() {
    let rec = recorded();
    let replay = Arc::new(rec.replay.clone());
    let mut player = Replayer::new(replay, &ring(), ring_digest(), &cars()).unwrap();
    player.seek(3000).unwrap();
    let mut copy = player.grid().clone();
    let mut original = player.grid().clone();
    for _ in 0..600 {
        copy.step();
        original.step();
    }
    assert_eq!(copy.tick(), 3600);
    assert_eq!(copy.world().state_digest(), original.world().state_digest());
}

fn reencoded(edit: impl FnOnce(&mut Replay)) -> Replay {
    let mut replay = recorded().replay.clone();
    edit(&mut replay);
    Replay::decode(&replay.encode()).unwrap()
}

#[test]
fn older_files_read_as_ones_without_markers_or_study_and_markers_survive_the_file() {
    // Version 3 is version 4 whose changes include no driver aids (its body reads as it
    // is), version 2 is version 3 without the study at the body's end (None: one byte),
    // version 1 is version 2 without the marker list (empty: one byte).
    let replay = &recorded().replay;
    assert!(replay.markers.is_empty() && replay.study.is_none());
    let v4 = replay.encode();
    let older = |version: u16, cut: usize| {
        let body = &v4[HEAD_BYTES..v4.len() - cut];
        let mut file = replay::MAGIC.to_vec();
        file.extend(version.to_le_bytes());
        file.extend((body.len() as u32).to_le_bytes());
        file.extend(replay::file::body_digest(body).to_le_bytes());
        file.extend(body);
        file
    };
    let (v1, v2, v3) = (older(1, 2), older(2, 1), older(3, 0));
    for file in [&v1, &v2, &v3] {
        assert_eq!(&Replay::decode(file).unwrap(), replay);
        assert!(verify(&Replay::decode(file).unwrap()).is_ok());
    }
    // Markers go into the file and come out in tick order; they do not touch the race.
    let track = ring();
    let car = builtin_car("p917").unwrap();
    let mut grid = Grid::new(
        &track,
        1,
        &[(&car, Driver::Autopilot), (&car, Driver::Autopilot)],
    )
    .unwrap();
    let mut recorder = Recorder::new(
        &grid,
        TrackRef {
            name: "ring".into(),
            digest: ring_digest(),
        },
        vec!["Ada".into(), "Bob".into()],
        0,
    );
    for _ in 0..600 {
        grid.step();
        recorder.stepped(&grid);
    }
    let bob = grid.cars()[1].id;
    assert_eq!(
        recorder.mark(&grid, 500, bob, "Instructor", "late on the brakes"),
        Some(500)
    );
    assert_eq!(
        recorder.mark(&grid, 100, bob, "Instructor", "good start"),
        Some(100)
    );
    // A moment not raced yet is the latest raced; a car not on the grid is no marker.
    let ada = grid.cars()[0].id;
    assert_eq!(
        recorder.mark(&grid, 9_000, ada, "Instructor", "now"),
        Some(600)
    );
    assert_eq!(
        recorder.mark(&grid, 100, EntityId(999), "Instructor", "who?"),
        None
    );
    let back = Replay::decode(&recorder.replay(&grid).encode()).unwrap();
    let marks: Vec<(Tick, u32, &str)> = back
        .markers
        .iter()
        .map(|m| (m.tick, m.car, m.note.as_str()))
        .collect();
    assert_eq!(
        marks,
        [
            (100, 1, "good start"),
            (500, 1, "late on the brakes"),
            (600, 0, "now")
        ]
    );
    assert_eq!(back.summary(0)["markers"][0]["name"], "Bob");
    let cars = replay::builtin_cars(&back).unwrap();
    replay::verify(&back, &track, ring_digest(), &cars).unwrap();
    // A marker outside the race, or of a car not on the grid, is a damaged file.
    let mut bad = back.clone();
    bad.markers[0].car = 7;
    assert!(
        matches!(Replay::decode(&bad.encode()), Err(ReplayError::Corrupt(why)) if why.contains("outside the race"))
    );
    // A version this build does not read says which it reads.
    let mut v9 = v4.clone();
    v9[4] = 9;
    assert!(
        Replay::decode(&v9)
            .unwrap_err()
            .to_string()
            .contains("reads versions 1 to 4")
    );
}

#[test]
fn damaged_files_are_refused_with_the_reason() {
    let bytes = &recorded().bytes;
    let err = |b: &[u8]| Replay::decode(b).unwrap_err();
    // Cut short, in the head and in the body.
    assert_eq!(
        err(&bytes[..10]),
        ReplayError::Truncated {
            have: 10,
            want: HEAD_BYTES
        }
    );
    let cut = &bytes[..bytes.len() - 100];
    assert_eq!(
        err(cut),
        ReplayError::Truncated {
            have: bytes.len() - 100,
            want: bytes.len()
        }
    );
    // A byte changed in the body.
    let mut flipped = bytes.clone();
    let k = HEAD_BYTES + (bytes.len() - HEAD_BYTES) / 2;
    flipped[k] ^= 0x20;
    assert!(matches!(err(&flipped), ReplayError::Corrupt(_)));
    // Not a replay at all; another format version; too large; a head that claims too much.
    assert_eq!(
        err(b"GIF89a......................"),
        ReplayError::NotAReplay
    );
    let mut foreign = bytes.clone();
    foreign[4..6].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert_eq!(
        err(&foreign).to_string(),
        format!(
            "the replay is in format version {}; this build reads versions 1 to {FORMAT_VERSION}",
            FORMAT_VERSION + 1
        )
    );
    let mut huge = bytes.clone();
    huge.resize(MAX_REPLAY_BYTES + 1, 0);
    assert!(matches!(err(&huge), ReplayError::TooLarge { .. }));
    let mut claims = bytes.clone();
    claims[6..10].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(err(&claims), ReplayError::TooLarge { .. }));
    // A body whose digest matches but which is not a replay.
    let mut garbage = bytes[..HEAD_BYTES].to_vec();
    let body = vec![0xffu8; 64];
    garbage[6..10].copy_from_slice(&64u32.to_le_bytes());
    let mut d = sim_core::digest::Digest::default();
    d.bytes(&body);
    garbage[10..18].copy_from_slice(&d.finish().to_le_bytes());
    garbage.extend_from_slice(&body);
    assert!(matches!(err(&garbage), ReplayError::Corrupt(_)));
    // Bodies whose digest matches but which make no race: too long, a car placed at NaN.
    let long = recorded().replay.clone();
    let mut long = long;
    long.keyframes.last_mut().unwrap().tick = sim_core::replay::MAX_REPLAY_TICKS + 1;
    assert!(
        err(&long.encode())
            .to_string()
            .contains("at most 864000 ticks")
    );
    let mut nan = recorded().replay.clone();
    nan.changes.push(sim_core::race::Change {
        tick: 5000,
        car: nan.cars[0].id,
        change: sim_core::race::CarChange::Place {
            cell: [0, 0, 0],
            local: [f32::NAN, 0.0, 0.0],
            heading: 0.0,
            speed: 0.0,
        },
    });
    assert!(
        err(&nan.encode())
            .to_string()
            .contains("not a finite number")
    );
    // Every prefix of the file is refused, none panics.
    for n in (0..bytes.len()).step_by(97) {
        assert!(Replay::decode(&bytes[..n]).is_err(), "{n}");
    }
}

#[test]
fn an_edited_replay_is_refused_at_the_first_tick_it_differs() {
    // A person's input changed: the race goes another way after it.
    let inputs = reencoded(|r| {
        let (_, bytes) = r
            .inputs
            .iter_mut()
            .find(|(c, _)| *c == r.cars[0].id)
            .unwrap();
        // A late record's steering byte (each record is a head then its fields).
        let k = bytes.len() / 2;
        bytes[k] = bytes[k].wrapping_add(40);
    });
    match verify(&inputs) {
        Err(ReplayError::Differs { tick, matched, .. }) => {
            assert!(matched.is_some_and(|m| m < tick), "{matched:?} {tick}")
        }
        other => panic!("{other:?}"),
    }
    // A car's person said never to have left.
    let stayed = reencoded(|r| {
        r.changes
            .retain(|c| !matches!(c.change, sim_core::race::CarChange::Park { .. }))
    });
    assert!(matches!(verify(&stayed), Err(ReplayError::Differs { .. })));
    // A better lap time written in.
    let times = reencoded(|r| {
        let row = r.results.iter_mut().find(|r| r.best.is_some()).unwrap();
        row.best = row.best.map(|b| b - 120);
    });
    let e = verify(&times).unwrap_err();
    assert!(e.to_string().contains("the results differ"), "{e}");
    // A keyframe's digest.
    let digest = reencoded(|r| r.keyframes[5].digest ^= 1);
    match verify(&digest) {
        Err(ReplayError::Differs { tick, .. }) => assert_eq!(tick, digest.keyframes[5].tick),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_replay_of_another_track_car_or_version_says_which() {
    let rec = recorded();
    let other_track = builtin_track("proving_ground").unwrap();
    let e = replay::verify(&rec.replay, &other_track, 7, &cars()).unwrap_err();
    assert!(matches!(e, ReplayError::Track(_)), "{e}");
    let mut cars = cars();
    cars[5].car.engine.torque *= 1.1;
    let e = replay::verify(&rec.replay, &ring(), ring_digest(), &cars).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the replay's cars: car 6 (Driver 6) was a `p917` other than this build's (its blueprint changed)"
    );
    let unknown = reencoded(|r| r.cars[2].blueprint = "delorean".into());
    let e = replay::builtin_cars(&unknown).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("the replay's cars: car 3 (Driver 3): no car `delorean`"),
        "{e}"
    );
    let old = reencoded(|r| r.sim_version = 0);
    assert!(matches!(
        verify(&old),
        Err(ReplayError::SimVersion { found: 0 })
    ));
}

#[test]
fn a_ghost_is_the_best_lap_raced_again_tick_by_tick() {
    let rec = recorded();
    let replay = Arc::new(rec.replay.clone());
    let mut player = Replayer::new(replay.clone(), &ring(), ring_digest(), &cars()).unwrap();
    let ghost = sim_core::replay::Ghost::best_lap(&mut player, None).unwrap();
    let best = replay.results.iter().filter_map(|r| r.best).min().unwrap();
    assert_eq!(ghost.ticks, best);
    assert_eq!(ghost.frames.len() as Tick, best + 1);
    assert_eq!(ghost.name, replay.cars[ghost.grid as usize].name);
    // Halfway round, it is where the car was when the race is played straight there.
    let start = replay.start + replay.rules.countdown;
    let mut straight = Replayer::new(replay.clone(), &ring(), ring_digest(), &cars()).unwrap();
    straight.seek(start + best / 2).unwrap();
    let id = sim_core::ids::EntityId(replay.cars[ghost.grid as usize].id);
    assert_eq!(
        ghost.at(best / 2).position,
        straight.grid().world().world_position(id).unwrap()
    );
    // Its distance round the lap grows to about the line's length; the time it reached a
    // point is found from the distance.
    let length = player.grid().line().length();
    let end = ghost.frames.last().unwrap().distance;
    assert!((end - length).abs() < 0.05 * length, "{end} of {length}");
    assert!(
        ghost
            .frames
            .windows(2)
            .all(|w| w[1].distance >= w[0].distance)
    );
    let half = ghost.at(best / 2).distance;
    let t = ghost.tick_at(half).unwrap();
    assert!(t <= best / 2 && ghost.at(t).distance >= half, "{t}");
    assert_eq!(ghost.tick_at(0.0), None);
    assert_eq!(ghost.tick_at(2.0 * length), None);
    // Past its lap it waits at the line.
    assert_eq!(ghost.at(best + 500), ghost.frames.last().unwrap());
}
