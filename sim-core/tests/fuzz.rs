//! Fuzzing the decoders in the normal test run: arbitrary bytes and mutations of a corpus of
//! valid frames go through `protocol::decode_client`, `protocol::decode_server` and the
//! snapshot decoder (`SnapshotCars::decode`). None may panic, and what the client decoder
//! accepts must be a message it admits, with nothing after it.
//!
//! Failing cases are kept in `sim-core/proptest-regressions/fuzz.txt` and replayed first on
//! every later run.

use glam::{DVec3, IVec3, Quat, Vec3};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::FileFailurePersistence;
use sim_core::protocol::{
    ClientMessage, ConnectionPhase, InputFrame, LobbyPlayer, MAX_CHAT_CHARS, MAX_CLIENT_FRAME,
    MAX_INPUTS_PER_MESSAGE, MAX_LAPS, MAX_NAME_CHARS, MAX_NOTE_CHARS, Notice, PROTOCOL_VERSION,
    Refusal, ResultRow, RoomSummary, ServerMessage, decode_client, decode_server, encode_client,
    encode_server,
};
use sim_core::snapshot::{BitWriter, CarSnapshot, MAX_BASELINE_AGE, SnapshotCars, SnapshotHistory};
use sim_core::tick::Tick;
use sim_core::vehicle::{VehicleState, WheelState};
use sim_core::world::CarState;
use sim_core::world_space::WorldPosition;
use std::sync::LazyLock;

const PHASES: [ConnectionPhase; 5] = [
    ConnectionPhase::Connected,
    ConnectionPhase::Lobby,
    ConnectionPhase::Player,
    ConnectionPhase::Racing,
    ConnectionPhase::Spectator,
];

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        // Shrinking a long random frame can take many steps; keep a failure quick to report.
        max_shrink_iters: 2048,
        // Relative to the package root, where `cargo test` runs the tests (proptest's
        // default looks for a `lib.rs` beside the test file and finds none in `tests/`).
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/fuzz.txt",
        ))),
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------------
// Client frames.

fn hello(name: &str, session: Option<u64>) -> ClientMessage {
    ClientMessage::Hello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        session,
    }
}

/// Valid client messages, every variant and several values of each field, with a phase that
/// admits each.
fn client_corpus() -> Vec<(ClientMessage, ConnectionPhase)> {
    use ClientMessage as M;
    let frame = |steering, throttle, brake, handbrake, shift| InputFrame {
        steering,
        throttle,
        brake,
        handbrake,
        shift,
    };
    let mut corpus = vec![
        (hello("Ada", None), ConnectionPhase::Connected),
        (hello("Ada", Some(0)), ConnectionPhase::Connected),
        (
            hello("<b>Bob</b> & co", Some(u64::MAX)),
            ConnectionPhase::Connected,
        ),
        (
            hello("Nguyễn Trần", Some(0xdead_beef)),
            ConnectionPhase::Connected,
        ),
        (
            hello("\u{202E}Ada\u{200B}", None),
            ConnectionPhase::Connected,
        ),
        (
            hello(&"x".repeat(MAX_NAME_CHARS), None),
            ConnectionPhase::Connected,
        ),
        (
            hello(&"é".repeat(MAX_NAME_CHARS), Some(7)),
            ConnectionPhase::Connected,
        ),
        (
            M::Hello {
                version: u16::MAX,
                name: "Zoë 🏎".into(),
                session: None,
            },
            ConnectionPhase::Connected,
        ),
        (M::ListRooms, ConnectionPhase::Lobby),
        (
            M::CreateRoom {
                track: "ring".into(),
                laps: 1,
                max_players: 1,
                car: "p917".into(),
            },
            ConnectionPhase::Lobby,
        ),
        (
            M::CreateRoom {
                track: "long_road-2".into(),
                laps: 50,
                max_players: 64,
                car: "x".repeat(64),
            },
            ConnectionPhase::Lobby,
        ),
        (
            M::JoinRoom {
                code: "K7M2Q".into(),
                car: "hatch".into(),
            },
            ConnectionPhase::Lobby,
        ),
        (
            M::Spectate {
                code: "ABCDE".into(),
            },
            ConnectionPhase::Lobby,
        ),
        (M::Ready { ready: true }, ConnectionPhase::Player),
        (M::Ready { ready: false }, ConnectionPhase::Player),
        (M::Start { force: false }, ConnectionPhase::Player),
        (M::Start { force: true }, ConnectionPhase::Player),
        (
            M::Loaded {
                track: "long_road".into(),
            },
            ConnectionPhase::Spectator,
        ),
        (
            M::SetRoom {
                track: "ring".into(),
                laps: MAX_LAPS,
                max_players: 1,
            },
            ConnectionPhase::Player,
        ),
        (M::Remove { id: u32::MAX }, ConnectionPhase::Player),
        (
            M::Chat {
                text: "<b>gg</b> \u{202e}".into(),
            },
            ConnectionPhase::Racing,
        ),
        (
            M::Chat {
                text: "é".repeat(MAX_CHAT_CHARS),
            },
            ConnectionPhase::Spectator,
        ),
        (M::SetBots { count: 0 }, ConnectionPhase::Player),
        (M::SetBots { count: 255 }, ConnectionPhase::Player),
        (
            M::Inputs {
                first: 0,
                frames: vec![InputFrame::default()],
            },
            ConnectionPhase::Racing,
        ),
        (
            M::Inputs {
                first: 1_000_000,
                frames: vec![frame(-127, 255, 0, 0, 1), frame(127, 0, 255, 255, -1)],
            },
            ConnectionPhase::Racing,
        ),
        (
            M::Inputs {
                first: Tick::MAX,
                frames: (0..MAX_INPUTS_PER_MESSAGE)
                    .map(|k| frame(k as i8 - 15, k as u8 * 8, 0, 0, k as i8 % 3 - 1))
                    .collect(),
            },
            ConnectionPhase::Racing,
        ),
        (M::Ack { snapshot: 0 }, ConnectionPhase::Racing),
        (M::Ack { snapshot: u32::MAX }, ConnectionPhase::Spectator),
        (M::Leave, ConnectionPhase::Lobby),
        (M::Leave, ConnectionPhase::Spectator),
        (M::Ping { nonce: 0 }, ConnectionPhase::Lobby),
        (M::Ping { nonce: u32::MAX }, ConnectionPhase::Racing),
        (
            M::Mark {
                tick: 4000,
                car: 2,
                note: "late on the brakes into turn 3".into(),
            },
            ConnectionPhase::Spectator,
        ),
        (
            M::Mark {
                tick: Tick::MAX,
                car: u32::MAX,
                note: "é".repeat(MAX_NOTE_CHARS),
            },
            ConnectionPhase::Racing,
        ),
        (
            M::SetAids {
                aids: sim_core::aids::Aids::ALL,
            },
            ConnectionPhase::Player,
        ),
        (
            M::SetCar {
                car: "hatch".into(),
                paint: [255, 0, 128],
            },
            ConnectionPhase::Player,
        ),
    ];
    // Every variant is there: the match stops compiling when a variant is added (add it
    // above, and to the count), and the count of names says none is missing.
    let variants = |m: &ClientMessage| match m {
        M::Hello { .. }
        | M::ListRooms
        | M::CreateRoom { .. }
        | M::JoinRoom { .. }
        | M::Spectate { .. }
        | M::Ready { .. }
        | M::Start { .. }
        | M::Loaded { .. }
        | M::SetRoom { .. }
        | M::Remove { .. }
        | M::Chat { .. }
        | M::SetBots { .. }
        | M::Inputs { .. }
        | M::Ack { .. }
        | M::Leave
        | M::Ping { .. }
        | M::Mark { .. }
        | M::SetAids { .. }
        | M::SetCar { .. } => 19,
    };
    let mut names: Vec<&str> = corpus.iter().map(|(m, _)| m.name()).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), variants(&corpus[0].0), "{names:?}");
    corpus.sort_by_key(|(m, _)| m.name());
    corpus
}

/// One change to a frame; positions are taken modulo the frame's length.
#[derive(Clone, Debug)]
enum Mutation {
    Flip(Index, u8),
    Set(Index, u8),
    Truncate(Index),
    Insert(Index, u8),
    Remove(Index),
    Append(Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<Index>(), 1..=255u8).prop_map(|(i, x)| Mutation::Flip(i, x)),
        2 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::Set(i, b)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
        2 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        1 => any::<Index>().prop_map(Mutation::Remove),
        1 => vec(any::<u8>(), 1..8).prop_map(Mutation::Append),
    ]
}

fn mutate(bytes: &mut Vec<u8>, m: &Mutation) {
    match m {
        Mutation::Flip(i, x) if !bytes.is_empty() => {
            let at = i.index(bytes.len());
            bytes[at] ^= x;
        }
        Mutation::Set(i, b) if !bytes.is_empty() => {
            let at = i.index(bytes.len());
            bytes[at] = *b;
        }
        Mutation::Truncate(i) => bytes.truncate(i.index(bytes.len() + 1)),
        Mutation::Insert(i, b) => bytes.insert(i.index(bytes.len() + 1), *b),
        Mutation::Remove(i) if !bytes.is_empty() => {
            bytes.remove(i.index(bytes.len()));
        }
        Mutation::Append(tail) => bytes.extend_from_slice(tail),
        _ => {}
    }
}

/// Whether `decode_client` refuses a frame that is not the canonical encoding of its message
/// (an overlong varint: `[9, 0x80, 0x00]` reads as `Ack { snapshot: 0 }`, which encodes as
/// `[9, 0x00]`). It does (the fuzzer found it did not): every accepted frame re-encodes
/// to itself.
const CANONICAL_ONLY: bool = true;

/// What every frame the client decoder accepts must satisfy, in phase `phase`.
fn check_accepted(bytes: &[u8], phase: ConnectionPhase) -> Result<(), TestCaseError> {
    let Ok(msg) = decode_client(bytes, phase) else {
        return Ok(());
    };
    prop_assert!(bytes.len() <= MAX_CLIENT_FRAME);
    prop_assert!(msg.allowed_in(phase), "{msg:?} in {phase:?}");
    prop_assert!(msg.validate().is_ok(), "{msg:?}");
    // The frame is exactly one message: it re-encodes to the same bytes, nothing after it.
    let again = encode_client(&msg);
    if CANONICAL_ONLY {
        prop_assert_eq!(again, bytes, "{:?}", msg);
    } else {
        // Postcard also reads overlong varints ([0x80, 0x00] for 0), so a frame may be a
        // longer spelling of its message: the same message, never fewer bytes, and the same
        // bytes when as long (every other field has one length).
        prop_assert_eq!(decode_client(&again, phase), Ok(msg.clone()));
        prop_assert!(again.len() <= bytes.len(), "{:?}: {:?}", msg, bytes);
        if again.len() == bytes.len() {
            prop_assert_eq!(again, bytes, "{:?}", msg);
        }
    }
    Ok(())
}

static CLIENT: LazyLock<Vec<(ClientMessage, ConnectionPhase)>> = LazyLock::new(client_corpus);

#[test]
fn the_client_corpus_is_valid_and_re_encodes_exactly() {
    for (msg, phase) in CLIENT.iter().cloned() {
        let bytes = encode_client(&msg);
        assert_eq!(decode_client(&bytes, phase).as_ref(), Ok(&msg));
        check_accepted(&bytes, phase).unwrap();
        // Every proper prefix is refused (postcard's encoding is self-delimiting).
        for n in 0..bytes.len() {
            for p in PHASES {
                assert!(decode_client(&bytes[..n], p).is_err(), "{msg:?} to {n}");
            }
        }
    }
}

proptest! {
    #![proptest_config(config(5000))]

    #[test]
    fn arbitrary_bytes_never_panic_the_client_decoder(bytes in vec(any::<u8>(), 0..2048)) {
        for phase in PHASES {
            check_accepted(&bytes, phase)?;
        }
    }

    /// Short frames that start with a real message tag: the bytes most likely to decode.
    #[test]
    fn short_frames_after_a_valid_tag_never_panic(tag in 0u8..14, rest in vec(any::<u8>(), 0..48)) {
        let mut bytes = vec![tag];
        bytes.extend(rest);
        for phase in PHASES {
            check_accepted(&bytes, phase)?;
        }
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn mutated_client_messages_never_panic(
        pick in any::<Index>(),
        mutations in vec(mutation(), 1..5),
    ) {
        let (msg, _) = pick.get(&CLIENT);
        let mut bytes = encode_client(msg);
        for m in &mutations {
            mutate(&mut bytes, m);
        }
        for phase in PHASES {
            check_accepted(&bytes, phase)?;
        }
    }

    #[test]
    fn a_byte_after_a_valid_client_message_is_always_refused(
        pick in any::<Index>(),
        tail in vec(any::<u8>(), 1..16),
    ) {
        let (msg, phase) = pick.get(&CLIENT);
        let mut bytes = encode_client(msg);
        bytes.extend(&tail);
        for p in PHASES {
            prop_assert!(decode_client(&bytes, p).is_err(), "{:?} + {:?}", msg, tail);
        }
        // The message itself still decodes.
        let head = decode_client(&bytes[..bytes.len() - tail.len()], *phase);
        prop_assert_eq!(head.as_ref(), Ok(msg));
    }
}

// ---------------------------------------------------------------------------------------
// Snapshots.

/// A car's state at time `t` s: on a circle of radius `r` m around `centre`, at 30 m/s,
/// bobbing and pitching, so every quantized field changes between ticks.
fn car_state(centre: DVec3, r: f64, t: f32, gear: i8) -> CarState {
    let a = t * 0.5;
    let position = WorldPosition::from_world(
        centre
            + DVec3::new(
                r * f64::from(libm::cosf(a)),
                r * f64::from(libm::sinf(a)),
                0.3 + 0.01 * f64::from(libm::sinf(t * 9.0)),
            ),
    );
    let mut vehicle = VehicleState {
        engine_speed: 600.0 + 50.0 * libm::sinf(t),
        ..Default::default()
    };
    vehicle.gearbox.gear = gear;
    vehicle.wheels = vec![
        WheelState {
            steer: 0.3 * libm::sinf(t),
            ..Default::default()
        };
        4
    ];
    CarState {
        position,
        rotation: Quat::from_rotation_z(a + std::f32::consts::PI)
            * Quat::from_rotation_y(0.02 * libm::sinf(t * 3.0)),
        linvel: Vec3::new(
            -30.0 * libm::sinf(a),
            30.0 * libm::cosf(a),
            0.09 * libm::cosf(t * 9.0),
        ),
        angvel: Vec3::new(0.0, 0.06 * libm::cosf(t * 3.0), 0.5),
        vehicle,
        input: Default::default(),
    }
}

/// Snapshot of tick `tick` with cars `ids` against cell `reference`: some near the origin,
/// car 5 far out on a long road (its own cell), car 6 parked (at rest from tick to tick).
fn snapshot(reference: IVec3, tick: Tick, ids: &[u32]) -> SnapshotCars {
    let cars = ids
        .iter()
        .map(|&id| {
            let t = tick as f32 / 120.0 + id as f32;
            let state = match id {
                5 => car_state(DVec3::new(12_345.6, -2_500.25, 31.0), 40.0, t, 5),
                6 => {
                    let mut s = car_state(DVec3::ZERO, 20.0, 1.0, 0);
                    s.linvel = Vec3::ZERO;
                    s.angvel = Vec3::ZERO;
                    s
                }
                // Reversing round the circle the other way: rotations flip their largest axis.
                7 => {
                    let mut s = car_state(DVec3::new(-300.0, 800.0, 0.0), 60.0, -3.0 * t, -1);
                    s.rotation = Quat::from_rotation_z(3.0 * t);
                    s
                }
                _ => car_state(DVec3::new(f64::from(id) * 8.0, 0.0, 0.0), 60.0, t, 3),
            };
            (id, CarSnapshot::of(reference, &state))
        })
        .collect();
    SnapshotCars { tick, cars }
}

/// A snapshot as the client receives it: the bytes, and what it decodes them with.
#[derive(Clone, Debug)]
struct SnapshotCase {
    bytes: Vec<u8>,
    reference: IVec3,
    baseline: Option<SnapshotCars>,
    tick: Tick,
    ids: Vec<u32>,
    /// What the bytes decode to.
    cars: SnapshotCars,
}

/// Real encoded snapshots: absolute and delta against baselines of several ages, one to
/// eight cars, a car new since the baseline, a car gone, two reference cells.
fn snapshot_corpus() -> Vec<SnapshotCase> {
    let mut corpus = Vec::new();
    let grids: [&[u32]; 5] = [
        &[0],
        &[0, 1, 2],
        &[3, 5, 6],
        &[0, 1, 2, 3, 4, 5, 6, 7],
        &[7],
    ];
    for reference in [IVec3::ZERO, IVec3::new(3, -2, 0)] {
        for ids in grids {
            let base = snapshot(reference, 1000, ids);
            let mut push = |baseline: Option<&SnapshotCars>, now: SnapshotCars| {
                corpus.push(SnapshotCase {
                    bytes: now.encode(reference, baseline),
                    reference,
                    baseline: baseline.cloned(),
                    tick: now.tick,
                    ids: now.cars.iter().map(|(id, _)| *id).collect(),
                    cars: now,
                });
            };
            push(None, base.clone());
            for age in [1, 2, 12, 60, MAX_BASELINE_AGE, MAX_BASELINE_AGE + 1] {
                push(Some(&base), snapshot(reference, 1000 + age, ids));
            }
            // A car joined since the baseline (sent whole), and one left.
            let mut grown = ids.to_vec();
            grown.push(9);
            push(Some(&base), snapshot(reference, 1004, &grown));
            push(Some(&base), snapshot(reference, 1004, &ids[1..]));
        }
    }
    corpus
}

/// Built once: every case of the snapshot tests picks from it.
static SNAPSHOTS: LazyLock<Vec<SnapshotCase>> = LazyLock::new(snapshot_corpus);

#[test]
fn the_snapshot_corpus_decodes_to_what_was_encoded() {
    let corpus = &*SNAPSHOTS;
    assert!(corpus.len() >= 80);
    for case in corpus {
        let got = SnapshotCars::decode(
            &case.bytes,
            case.reference,
            case.baseline.as_ref(),
            case.tick,
            &case.ids,
        );
        assert_eq!(got.as_ref(), Some(&case.cars), "{case:?}");
    }
    // Deltas are in there (a delta is far smaller than the same cars absolute).
    let delta = corpus
        .iter()
        .find(|c| c.baseline.is_some() && c.tick == 1002 && c.ids.len() == 8)
        .expect("an eight-car delta");
    assert!(delta.bytes.len() * 2 < delta.cars.encode(delta.reference, None).len());
}

/// Decodes `bytes` as `case` would be decoded, and (when they decode) again as the next
/// snapshot's baseline: a chain of two decoded snapshots, as a client keeps them.
fn decode_twice(case: &SnapshotCase, bytes: &[u8], ids: &[u32]) {
    let Some(first) = SnapshotCars::decode(
        bytes,
        case.reference,
        case.baseline.as_ref(),
        case.tick,
        ids,
    ) else {
        return;
    };
    assert_eq!(first.cars.len(), ids.len());
    assert!(first.cars.iter().zip(ids).all(|((a, _), b)| a == b));
    // Whatever came out is a baseline the next snapshot may be coded against; the
    // snapshot's own bytes again, two ticks later, are as arbitrary as any.
    let _ = SnapshotCars::decode(bytes, case.reference, Some(&first), case.tick + 2, ids);
}

proptest! {
    #![proptest_config(config(5000))]

    #[test]
    fn arbitrary_bytes_never_panic_the_snapshot_decoder(
        pick in any::<Index>(),
        bytes in vec(any::<u8>(), 0..512),
        ids in vec(0u32..12, 0..12),
        age in 0u64..300,
    ) {
        let mut case = pick.get(&SNAPSHOTS).clone();
        // Also a tick before the baseline's, or too long after it.
        case.tick = case.baseline.as_ref().map_or(case.tick, |b| b.tick + age).saturating_sub(20);
        decode_twice(&case, &bytes, &ids);
        decode_twice(&case, &bytes, &case.ids.clone());
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn mutated_snapshots_never_panic(
        pick in any::<Index>(),
        mutations in vec(mutation(), 1..5),
        drop_baseline in any::<bool>(),
    ) {
        let mut case = pick.get(&SNAPSHOTS).clone();
        let mut bytes = case.bytes.clone();
        for m in &mutations {
            mutate(&mut bytes, m);
        }
        if drop_baseline {
            case.baseline = None;
        }
        let ids = case.ids.clone();
        decode_twice(&case, &bytes, &ids);
        // The client's history takes the same path (and keeps nothing it could not read).
        let mut history = SnapshotHistory::new(4);
        if let Some(b) = &case.baseline {
            history.push(1, b.clone());
        }
        let baseline = case.baseline.as_ref().map(|_| 1);
        let _ = history.receive(2, case.tick, baseline, case.reference, &bytes, &ids);
    }
}

// ---------------------------------------------------------------------------------------
// Server frames.

fn server_corpus() -> Vec<ServerMessage> {
    let snaps = &*SNAPSHOTS;
    let mut corpus = vec![
        ServerMessage::Welcome {
            version: PROTOCOL_VERSION,
            client: 3,
            session: 0xdead_beef_cafe,
            tick_hz: 120,
            snapshot_hz: 60,
        },
        ServerMessage::Refused(Refusal::Version { server: 1 }),
        ServerMessage::Refused(Refusal::Protocol("name: too long".into())),
        ServerMessage::Refused(Refusal::Limit("rooms".into())),
        ServerMessage::Refused(Refusal::RoomFull),
        ServerMessage::Refused(Refusal::Removed),
        ServerMessage::Rooms(vec![RoomSummary {
            code: "K7M2Q".into(),
            track: "ring".into(),
            laps: 3,
            players: 2,
            max_players: 8,
            racing: true,
        }]),
        ServerMessage::Lobby {
            code: "K7M2Q".into(),
            track: "ring".into(),
            laps: 3,
            players: vec![LobbyPlayer {
                id: 0,
                name: "Ada (2)".into(),
                car: "p917".into(),
                ready: true,
                host: true,
                bot: false,
                paint: [204, 20, 9],
                loaded: true,
            }],
            you: Some(0),
            max_players: 8,
            starting: true,
        },
        ServerMessage::Chat {
            from: "<i>Ada</i>".into(),
            text: "é".repeat(MAX_CHAT_CHARS),
        },
        ServerMessage::Countdown {
            now: 10,
            go: 370,
            grid: vec![0, 1, 2],
        },
        ServerMessage::Lap {
            id: 1,
            lap: 2,
            time: 8_700,
            best: true,
        },
        ServerMessage::Finished {
            id: 1,
            place: 1,
            total: 26_000,
        },
        ServerMessage::WrongWay { id: 2, on: true },
        ServerMessage::CarRemoved { id: 2 },
        ServerMessage::Results(vec![ResultRow {
            car: 0,
            place: 1,
            finished: true,
            laps: 3,
            total: Some(26_000),
            best: None,
            lap_times: vec![9_000, 8_600, 8_400],
        }]),
        ServerMessage::Pong { nonce: 9, tick: 77 },
        ServerMessage::Notice(Notice::Renamed {
            name: "Ada (2)".into(),
        }),
        ServerMessage::Notice(Notice::WatchingUntilRaceEnds),
        ServerMessage::Notice(Notice::Removed),
        ServerMessage::Marked {
            tick: 4000,
            car: 2,
            author: "Instructor".into(),
            note: "late on the brakes into turn 3".into(),
        },
    ];
    for (seq, case) in snaps.iter().enumerate().step_by(7) {
        corpus.push(ServerMessage::Snapshot {
            seq: seq as u32,
            tick: case.tick,
            baseline: case.baseline.as_ref().map(|_| seq as u32 - 1),
            reference: case.reference.to_array(),
            last_input: Some(case.tick - 2),
            cars: case.bytes.clone(),
        });
    }
    corpus
}

static SERVER: LazyLock<Vec<ServerMessage>> = LazyLock::new(server_corpus);

#[test]
fn the_server_corpus_round_trips() {
    for msg in SERVER.iter() {
        let bytes = encode_server(msg).unwrap();
        assert_eq!(decode_server(&bytes).as_ref(), Ok(msg));
    }
}

proptest! {
    #![proptest_config(config(5000))]

    #[test]
    fn arbitrary_bytes_never_panic_the_server_decoder(bytes in vec(any::<u8>(), 0..4096)) {
        let _ = decode_server(&bytes);
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn mutated_server_messages_never_panic(
        pick in any::<Index>(),
        mutations in vec(mutation(), 1..5),
    ) {
        let mut bytes = encode_server(pick.get(&SERVER)).unwrap();
        for m in &mutations {
            mutate(&mut bytes, m);
        }
        // A snapshot that still decodes goes on to the snapshot decoder, as in the client,
        // with the reference cell and bytes the frame carries (a grid of four cars; no
        // baseline kept), anywhere in the world of cells.
        if let Ok(ServerMessage::Snapshot { tick, reference, cars, .. }) = decode_server(&bytes) {
            let reference = IVec3::from_array(reference);
            let _ = SnapshotCars::decode(&cars, reference, None, tick, &[0, 1, 2, 3]);
        }
    }
}

// ---------------------------------------------------------------------------------------
// Panics the fuzzing found in the snapshot decoder, in a debug build (overflow checks on;
// a release build wraps). Ignored until `snapshot.rs` is fixed; run them with
// `cargo test -p sim-core --test fuzz -- --ignored`.

/// The first case of the corpus with one car against a baseline two ticks old.
fn one_car_delta() -> &'static SnapshotCase {
    SNAPSHOTS
        .iter()
        .find(|c| c.baseline.is_some() && c.ids == [0] && c.tick == 1002)
        .expect("a one-car delta")
}

#[test]
fn a_huge_angular_velocity_delta_does_not_panic_the_snapshot_decoder() {
    let case = one_car_delta();
    let base = case.baseline.as_ref().expect("a delta");
    let car = base.get(0).expect("car 0");
    assert!(car.angvel[2] > 0);
    let mut w = BitWriter::default();
    w.write(0, 1); // a delta
    w.write(0, 1); // that moved
    for _ in 0..3 {
        w.write_signed(0, 1); // no change of velocity
    }
    w.write_signed(0, 0);
    w.write_signed(0, 0);
    // The angular velocity about z becomes i32::MAX: checked_add lets it through, and the
    // dead reckoning's `base.angvel[k] + angvel[k]` overflows.
    w.write_signed(i32::MAX - car.angvel[2], 0);
    w.write(0, 32);
    w.write(0, 32);
    let bytes = w.into_bytes();
    let got = SnapshotCars::decode(&bytes, case.reference, Some(base), case.tick, &case.ids);
    // Out of its 11-bit range: better refused than kept.
    assert!(got.is_none_or(|s| s.cars[0].1.angvel[2] == i32::MAX));
}

#[test]
fn a_reference_cell_at_the_edge_of_i32_does_not_panic_the_snapshot_decoder() {
    // An absolute car in the next cell over from a reference the server frame carries.
    let mut w = BitWriter::default();
    w.write(1, 1); // absolute
    w.write(1, 1); // in its own cell,
    for c in [1, 0, 0] {
        w.write(c, 8); // one cell on in x
    }
    for _ in 0..3 {
        w.write(1 << 19, 20); // at the cell's centre
    }
    w.write(0, 32);
    w.write(0, 32);
    let bytes = w.into_bytes();
    let _ = SnapshotCars::decode(&bytes, IVec3::new(i32::MAX, 0, 0), None, 10, &[0]);
}
