//! The online game as the page shows it: the [`HudState`] that the HUD and
//! `window.hempster.state()` read of sim-core's [`NetClient`] (which follows the room and
//! the race and predicts the player's car), the other cars' wheels as the snapshots and the
//! ground put them, and a refusal or notice in a player's words.

use crate::hud::{CarRow, HudState, ResultLine};
use crate::mesh::{WheelPose, wheel_pose, wheel_poses};
use sim_core::client::{ClientPhase, NetClient, Told};
use sim_core::protocol::{Notice, Refusal};
use sim_core::snapshot::{CarSnapshot, Pose};
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::vehicle::Vehicle;
use sim_core::world_space::heading;
use std::collections::BTreeMap;

/// What `client` shows at page time `now_ms`.
pub fn hud(client: &NetClient, now_ms: f64) -> HudState {
    let poses: BTreeMap<u32, Pose> = client.poses(now_ms).into_iter().collect();
    let order = client.race_order();
    let own = client
        .prediction()
        .and_then(|(world, me)| world.vehicle(me));
    let cars: Vec<CarRow> = client
        .grid()
        .into_iter()
        .filter_map(|(id, _)| {
            let snap = client.latest(id)?;
            let pose = poses.get(&id).copied().unwrap_or_else(|| snap.pose());
            let mine = (Some(id) == client.you()).then_some(own).flatten();
            Some(CarRow {
                id,
                name: client.name_of(id),
                speed_kmh: snap.linvel().length() * 3.6,
                rpm: snap.rpm(),
                gear: snap.gear,
                lap: client.laps_done(id),
                rank: order
                    .iter()
                    .position(|&c| c == id)
                    .map_or(0, |k| k as u32 + 1),
                position: pose.position.to_world().to_array(),
                steer: snap.steer(),
                heading: heading(pose.rotation),
                slip: mine.map_or(0.0, crate::game::slip),
                impact: if mine.is_some() { client.impact() } else { 0.0 },
            })
        })
        .collect();
    let player = client
        .you()
        .and_then(|me| cars.iter().position(|c| c.id == me))
        .or((!cars.is_empty() && client.you().is_none()).then_some(0));
    let followed = player.map(|k| cars[k].id);
    let seconds = sim_core::tick::seconds;
    let results = client
        .results()
        .iter()
        .map(|r| ResultLine::of(r, client.name_of(r.car)))
        .collect();
    let phase = client.phase();
    let server_tick = client.server_tick(now_ms);
    let (corrections, worst_correction_m) = client.corrections();
    HudState {
        phase: phase.as_str(),
        reconnecting: client.reconnecting(),
        room: client.room().map(str::to_string),
        track: client.track_name().map(str::to_string),
        players: client.players().to_vec(),
        you: client.you(),
        host: client.is_host(),
        tick: server_tick as Tick,
        predicted_tick: client.predicted_tick(),
        countdown_s: if phase == ClientPhase::Countdown {
            ((client.go() as f64 - server_tick) / f64::from(TICK_HZ)).max(0.0)
        } else {
            0.0
        },
        laps: client.race_laps(),
        player,
        lap_time_s: followed.map_or(0.0, |id| client.lap_time_s(id, now_ms)),
        best_lap_s: followed.and_then(|id| client.best_lap(id)).map(seconds),
        cars,
        message: client.message().map(told_text),
        corrections,
        worst_correction_m,
        resyncs: client.resyncs(),
        wrong_way: followed.is_some_and(|id| client.wrong_way(id)),
        results,
        ..HudState::empty("online", "")
    }
}

/// Car `id`'s wheels to draw with its body at `pose`, `vehicle` being its blueprint's and
/// `spin` its wheels' spin angle, rad: the player's own car as predicted; another car with
/// the snapshots' steering on its steered wheels and each wheel's travel where the ground
/// under it puts it.
pub fn wheels(
    client: &NetClient,
    id: u32,
    pose: &Pose,
    vehicle: &Vehicle,
    spin: f32,
) -> Vec<WheelPose> {
    if Some(id) == client.you()
        && let Some((world, me)) = client.prediction()
        && let Some(own) = world.vehicle(me)
    {
        return wheel_poses(own);
    }
    let steer = client.latest(id).map_or(0.0, CarSnapshot::steer);
    let lengths = client
        .ground()
        .map(|g| g.wheel_lengths_at(vehicle, pose.position, pose.rotation));
    vehicle
        .wheels
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let s = &w.suspension;
            let length = lengths
                .as_ref()
                .and_then(|l| l.get(k).copied())
                .unwrap_or(s.spring_length * 0.8);
            // The snapshot's angle is the steered wheels' (toe included).
            let steer = if s.max_steer > 0.0 { steer } else { s.toe };
            wheel_pose(vehicle, k, length, steer, spin)
        })
        .collect()
}

/// What the client was last told, for a person.
pub fn told_text(t: &Told) -> String {
    match t {
        Told::Refused(r) => refusal_text(r),
        Told::Notice(n) => notice_text(n),
        Told::Closed(reason) if reason.is_empty() => "The server went away.".to_string(),
        Told::Closed(reason) => format!("The server closed the connection: {reason}"),
    }
}

/// What a notice means, for a person.
pub fn notice_text(n: &Notice) -> String {
    match n {
        Notice::WatchingUntilRaceEnds => {
            "A race is running: you watch it, and drive in the next one.".into()
        }
        Notice::Renamed { name } => format!("You race as \u{201c}{name}\u{201d}."),
    }
}

/// What a refusal means, for a person.
pub fn refusal_text(r: &Refusal) -> String {
    match r {
        Refusal::Version { server } => {
            format!("The server speaks protocol {server}; reload the page.")
        }
        Refusal::NoSuchRoom => "There is no room with that code.".into(),
        Refusal::RoomFull => "That room is full.".into(),
        Refusal::TooManyRooms => "The server has as many rooms as it takes.".into(),
        Refusal::UnknownTrack => "The server has no such track.".into(),
        Refusal::UnknownCar => "The server has no such car.".into(),
        Refusal::NotHost => "Only the host can do that.".into(),
        Refusal::RaceRunning => "A race is running: watch it, or join the next one.".into(),
        Refusal::Limit(why) => format!("The server says no: {why}."),
        // The details are for developers (the console); a player needs to know it is not
        // their doing and what to do.
        Refusal::Protocol(_) => {
            "The game and the server got out of step; if something looks wrong, reload the page."
                .into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, IVec3};
    use sim_core::client::Want;
    use sim_core::input::DriverInput;
    use sim_core::protocol::{
        ClientMessage, LobbyPlayer, PROTOCOL_VERSION, ResultRow, ServerMessage, encode_server,
    };
    use sim_core::snapshot::SnapshotCars;
    use sim_core::track::Track;
    use sim_core::world::{Spawn, World};

    fn ring() -> Track {
        sim_core::track::builtin_track("ring").unwrap()
    }

    fn give(o: &mut NetClient, m: ServerMessage, now_ms: f64) {
        o.receive(&encode_server(&m).unwrap(), now_ms).unwrap();
    }

    /// The cars `grid` standing on their start slots, as the snapshot after `tick`.
    fn standing(track: &Track, grid: &[u32], seq: u32, tick: Tick) -> ServerMessage {
        standing_off(track, grid, seq, tick, DVec3::ZERO)
    }

    /// As [`standing`], the first car `off` from its slot.
    fn standing_off(
        track: &Track,
        grid: &[u32],
        seq: u32,
        tick: Tick,
        off: DVec3,
    ) -> ServerMessage {
        let assembly = sim_core::blueprint::builtin_car("p917").unwrap();
        let mut world = World::on_track(track).unwrap();
        let cars = grid
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let mut slot = track.start_slots[k];
                if k == 0 {
                    slot.position += off;
                }
                let e = world.spawn(&assembly, Spawn::on_slot(&slot, 0.0));
                (
                    id,
                    CarSnapshot::of(IVec3::ZERO, &world.car_state(e).unwrap()),
                )
            })
            .collect();
        let cars = SnapshotCars { tick, cars };
        ServerMessage::Snapshot {
            seq,
            tick,
            baseline: None,
            reference: [0; 3],
            last_input: None,
            cars: cars.encode(IVec3::ZERO, None),
        }
    }

    #[test]
    fn a_step_with_no_tick_due_says_its_input_is_still_to_send() {
        // Regression: a frame that predicted no tick dropped its gear request (the page
        // cleared it after every frame; at 144 Hz about one frame in six has no tick).
        let track = ring();
        let mut o = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCDE".into(),
                track: "ring".into(),
                laps: 1,
                players: Vec::new(),
                you: Some(1),
            },
            0.0,
        );
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        let mut shift = DriverInput {
            shift: 1,
            ..Default::default()
        };
        // The first frame predicts up to the lead, and its first tick takes the request.
        assert!(o.step(0.0, &mut shift));
        assert_eq!(shift.shift, 0);
        // Another request at the same moment: no tick is due, so it is kept.
        shift.shift = 1;
        assert!(!o.step(0.0, &mut shift));
        assert_eq!(shift.shift, 1);
        // 10 ms on, a tick is due again and takes it.
        assert!(o.step(10.0, &mut shift));
        assert_eq!(shift.shift, 0);
    }

    #[test]
    fn the_servers_laps_and_places_give_the_hud_its_lap_times_and_ranks() {
        let track = ring();
        let mut o = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(
            &mut o,
            ServerMessage::Lobby {
                code: "ABCDE".into(),
                track: "ring".into(),
                laps: 2,
                players: Vec::new(),
                you: Some(1),
            },
            0.0,
        );
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        // On the grid: the pole sitter (Ada, slot 0) leads; no lap time before Go.
        let s = hud(&o, 0.0);
        assert_eq!((s.laps, s.player), (2, Some(0)));
        assert_eq!(s.cars.iter().map(|c| c.rank).collect::<Vec<_>>(), [1, 2]);
        assert_eq!((s.lap_time_s, s.best_lap_s), (0.0, None));
        // Ada's first lap took 6000 ticks (50 s): her next started at 6360; at 7560 it
        // has run 10 s.
        give(
            &mut o,
            ServerMessage::Lap {
                id: 1,
                lap: 1,
                time: 6000,
                best: true,
            },
            0.0,
        );
        give(&mut o, standing(&track, &[1, 2], 2, 7560), 1000.0);
        let s = hud(&o, 1000.0);
        assert_eq!(s.phase, "racing");
        assert_eq!(s.best_lap_s, Some(50.0));
        assert!((s.lap_time_s - 10.0).abs() < 1e-9, "{}", s.lap_time_s);
        assert_eq!(s.cars[0].lap, 1);
        // Bob takes the flag first: he ranks first whatever the distances say.
        give(
            &mut o,
            ServerMessage::Finished {
                id: 2,
                place: 1,
                total: 12000,
            },
            1000.0,
        );
        let s = hud(&o, 1000.0);
        assert_eq!(s.cars.iter().map(|c| c.rank).collect::<Vec<_>>(), [2, 1]);
    }

    /// A client in room ABCDE as car 1 (Ada, host) with Bob as car 2, counting down from
    /// tick 0 to Go at 360, the ring loaded.
    fn on_the_grid(track: &Track) -> NetClient {
        let mut o = NetClient::new("Ada", "p917", Want::Join("ABCDE".into()));
        o.set_track(track.clone()).unwrap();
        give(&mut o, lobby(&[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 0,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        o
    }

    fn lobby(players: &[(u32, &str)], you: Option<u32>) -> ServerMessage {
        ServerMessage::Lobby {
            code: "ABCDE".into(),
            track: "ring".into(),
            laps: 1,
            players: players
                .iter()
                .map(|&(id, name)| LobbyPlayer {
                    id,
                    name: name.into(),
                    car: "p917".into(),
                    ready: true,
                    host: id == 1,
                    bot: false,
                })
                .collect(),
            you,
        }
    }

    /// The server's welcome with session token `session`.
    fn welcome(session: u64) -> ServerMessage {
        ServerMessage::Welcome {
            version: PROTOCOL_VERSION,
            client: 5,
            session,
            tick_hz: 120,
            snapshot_hz: 60,
        }
    }

    /// The messages `o` queued, decoded.
    fn sent(o: &mut NetClient) -> Vec<ClientMessage> {
        o.take_outgoing()
            .iter()
            .filter_map(|f| {
                use sim_core::protocol::ConnectionPhase::*;
                // Whatever phase admits it: the test checks what, not when.
                [Connected, Lobby, Player, Racing]
                    .into_iter()
                    .find_map(|p| sim_core::protocol::decode_client(f, p).ok())
            })
            .collect()
    }

    fn drawn(o: &NetClient, now_ms: f64) -> DVec3 {
        let you = o.you().unwrap();
        let (_, pose) = o
            .poses(now_ms)
            .into_iter()
            .find(|(id, _)| *id == you)
            .unwrap();
        pose.position.to_world()
    }

    #[test]
    fn a_correction_is_eased_out_of_the_picture_at_its_rate() {
        // Regression: the smoothing never decayed, so a car corrected by a few decimetres was
        // drawn that far off its place for good.
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, &mut DriverInput::default()));
        let before = drawn(&o, 0.0);
        // The server has Ada's car 0.5 m to the side of where she predicted it, at tick 3.
        let off = DVec3::new(0.5, 0.0, 0.0);
        give(&mut o, standing_off(&track, &[1, 2], 1, 3, off), 0.0);
        let s = hud(&o, 0.0);
        assert_eq!(s.corrections, 1);
        assert!(
            (s.worst_correction_m - 0.5).abs() < 0.05,
            "{}",
            s.worst_correction_m
        );
        // Drawn where it was at first, then eased over: after t s, exp(-10 t) of the jump is
        // left: 37 % at 0.1 s, under 1 % at 0.5 s.
        assert!((drawn(&o, 0.0) - before).length() < 0.01);
        let (world, me) = o.prediction().unwrap();
        let simulated = world.world_position(me).unwrap();
        let left = |t_ms: f64| (drawn(&o, t_ms) - simulated).length();
        assert!(
            (left(100.0) - 0.5 * (-1.0f64).exp()).abs() < 0.02,
            "{}",
            left(100.0)
        );
        assert!(left(500.0) < 0.005, "{}", left(500.0));
    }

    #[test]
    fn a_correction_too_far_to_ease_snaps() {
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, &mut DriverInput::default()));
        give(
            &mut o,
            standing_off(&track, &[1, 2], 1, 3, DVec3::new(3.0, 0.0, 0.0)),
            0.0,
        );
        let (world, me) = o.prediction().unwrap();
        let simulated = world.world_position(me).unwrap();
        assert!((drawn(&o, 0.0) - simulated).length() < 1e-9);
    }

    #[test]
    fn names_stay_with_the_cars_after_their_drivers_leave() {
        // Regression: once Bob left, his car was "Car 2" on the others' screens and in the
        // results.
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, lobby(&[(1, "Ada")], Some(1)), 0.0);
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        let names: Vec<String> = hud(&o, 0.0).cars.iter().map(|c| c.name.clone()).collect();
        assert_eq!(names, ["Ada", "Bob"]);
        let entry = |car, place| ResultRow {
            car,
            place,
            finished: true,
            laps: 1,
            total: Some(6000 + u64::from(place)),
            best: Some(6000 + u64::from(place)),
            lap_times: vec![6000 + u64::from(place)],
        };
        give(
            &mut o,
            ServerMessage::Results(vec![entry(2, 1), entry(1, 2)]),
            0.0,
        );
        let s = hud(&o, 0.0);
        let results: Vec<(&str, u32)> = s
            .results
            .iter()
            .map(|r| (r.name.as_str(), r.place))
            .collect();
        assert_eq!(results, [("Bob", 1), ("Ada", 2)]);
        assert!((s.results[0].total_s.unwrap() - 6001.0 / 120.0).abs() < 1e-9);
    }

    #[test]
    fn a_snapshot_crossing_the_results_is_not_acknowledged() {
        // Regression: "Ack is not allowed while Player" after going back to the lobby: the
        // client acked a snapshot that arrived after the results.
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, standing(&track, &[1, 2], 1, 100), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .any(|m| matches!(m, ClientMessage::Ack { snapshot: 1 }))
        );
        give(&mut o, ServerMessage::Results(Vec::new()), 0.0);
        give(&mut o, standing(&track, &[1, 2], 2, 101), 0.0);
        assert!(sent(&mut o).is_empty());
        assert!(
            !o.step(10.0, &mut DriverInput::default()),
            "no inputs after the race"
        );
    }

    #[test]
    fn a_wrong_way_warning_reaches_the_followed_car_only() {
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, standing(&track, &[1, 2], 1, 400), 0.0);
        give(&mut o, ServerMessage::WrongWay { id: 2, on: true }, 0.0);
        assert!(!hud(&o, 0.0).wrong_way, "Bob's warning is Bob's");
        give(&mut o, ServerMessage::WrongWay { id: 1, on: true }, 0.0);
        assert!(hud(&o, 0.0).wrong_way);
        give(&mut o, ServerMessage::WrongWay { id: 1, on: false }, 0.0);
        assert!(!hud(&o, 0.0).wrong_way);
    }

    #[test]
    fn refusals_are_said_in_words_a_player_understands() {
        let text = refusal_text(&Refusal::Protocol("Ack is not allowed while Player".into()));
        assert!(!text.contains("Ack") && !text.contains("Player"), "{text}");
        assert!(text.contains("reload"), "{text}");
    }

    #[test]
    fn a_player_back_in_a_running_race_takes_the_servers_car_and_is_not_made_ready() {
        // Regression: a reload mid-race sent Ready ("Ready is not allowed while Racing") and
        // drove a new car from the grid.
        let track = ring();
        let mut o = NetClient::with_session("Ada", "p917", Want::Join("ABCDE".into()), Some(77));
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::Hello {
                session: Some(77),
                ..
            }]
        ));
        give(&mut o, welcome(77), 0.0);
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::JoinRoom { .. }]
        ));
        // The server catches it up first (the race went at 360; it is at 2000), then the
        // lobby; the track arrives after.
        give(
            &mut o,
            ServerMessage::Countdown {
                now: 2000,
                go: 360,
                grid: vec![1, 2],
            },
            0.0,
        );
        // Her first lap took 1200 ticks (10 s): heard before any snapshot.
        give(
            &mut o,
            ServerMessage::Lap {
                id: 1,
                lap: 1,
                time: 1200,
                best: true,
            },
            0.0,
        );
        give(&mut o, lobby(&[(1, "Ada"), (2, "Bob")], Some(1)), 0.0);
        assert!(
            sent(&mut o)
                .iter()
                .all(|m| !matches!(m, ClientMessage::Ready { .. }))
        );
        o.set_track(track.clone()).unwrap();
        // No prediction from the grid slot: it waits for the server's car.
        assert!(!o.step(0.0, &mut DriverInput::default()));
        let off = DVec3::new(0.0, 30.0, 0.0);
        give(&mut o, standing_off(&track, &[1, 2], 1, 2001, off), 0.0);
        let s = hud(&o, 0.0);
        assert_eq!((s.phase, s.resyncs, s.corrections), ("racing", 1, 0));
        // The lap heard before any snapshot counts: best 10 s, the second lap from 1560.
        assert_eq!(s.best_lap_s, Some(10.0));
        assert!(
            (s.lap_time_s - (2001.0 - 1560.0) / 120.0).abs() < 1e-9,
            "{}",
            s.lap_time_s
        );
        assert_eq!(s.cars[0].lap, 1);
        let slot = track.start_slots[0].position;
        assert!(
            (drawn(&o, 0.0) - (slot + off)).length() < 0.5,
            "{:?}",
            drawn(&o, 0.0)
        );
        assert!(o.step(10.0, &mut DriverInput::default()));
    }

    #[test]
    fn a_dropped_socket_rejoins_the_same_room_with_the_session() {
        let track = ring();
        let mut o = on_the_grid(&track);
        give(&mut o, welcome(99), 0.0);
        o.take_outgoing();
        o.disconnected();
        assert!(hud(&o, 0.0).reconnecting);
        assert!(
            !o.step(100.0, &mut DriverInput::default()),
            "nothing to send into a closed socket"
        );
        o.reconnected();
        assert!(matches!(
            sent(&mut o).as_slice(),
            [ClientMessage::Hello {
                session: Some(99),
                ..
            }]
        ));
        give(&mut o, welcome(99), 0.0);
        assert!(!hud(&o, 0.0).reconnecting);
        assert_eq!(
            sent(&mut o),
            [ClientMessage::JoinRoom {
                code: "ABCDE".into(),
                car: "p917".into()
            }]
        );
    }

    #[test]
    fn inputs_that_never_arrive_in_time_grow_the_lead() {
        // Regression: over a link slower than the first lead no input was ever applied, the
        // snapshots said `last_input: None`, and the lead stayed put: the server's car stood
        // while the prediction drove (318 corrections a minute, 0 km/h, over 50 ms each way).
        let track = ring();
        let mut o = on_the_grid(&track);
        assert!(o.step(0.0, &mut DriverInput::default()));
        let first = o.lead();
        // The server is 20 ticks on and has applied nothing of ours; the prediction starts
        // again from there, and still nothing arrives in time.
        give(&mut o, standing(&track, &[1, 2], 1, 20), 0.0);
        assert_eq!(o.lead(), first + 1);
        assert!(o.step(0.0, &mut DriverInput::default()));
        give(&mut o, standing(&track, &[1, 2], 2, 30), 0.0);
        assert_eq!(o.lead(), first + 2, "one more a late snapshot");
    }

    #[test]
    fn another_cars_wheels_steer_as_the_snapshot_says_and_stand_on_the_ground() {
        // Regression: online cars' wheels never steered and sat at a fixed height.
        let track = ring();
        let mut o = on_the_grid(&track);
        // Bob's car, as the server sends it: standing on its slot, front wheels at 0.15 rad.
        let assembly = sim_core::blueprint::builtin_car("p917").unwrap();
        let mut world = World::on_track(&track).unwrap();
        let e = world.spawn(&assembly, Spawn::on_slot(&track.start_slots[1], 0.0));
        world.set_input(
            e,
            DriverInput {
                steering: 0.5,
                brake: 1.0,
                ..Default::default()
            },
        );
        for _ in 0..120 {
            world.step();
        }
        let settled: Vec<f32> = world
            .vehicle(e)
            .unwrap()
            .state
            .wheels
            .iter()
            .map(|w| w.length)
            .collect();
        let steered = world.vehicle(e).unwrap().state.wheels[0].steer;
        let cars = SnapshotCars {
            tick: 120,
            cars: vec![
                (
                    1,
                    CarSnapshot::of(IVec3::ZERO, &{
                        let mut w = World::on_track(&track).unwrap();
                        let a = w.spawn(&assembly, Spawn::on_slot(&track.start_slots[0], 0.0));
                        w.car_state(a).unwrap()
                    }),
                ),
                (
                    2,
                    CarSnapshot::of(IVec3::ZERO, &world.car_state(e).unwrap()),
                ),
            ],
        };
        give(
            &mut o,
            ServerMessage::Snapshot {
                seq: 1,
                tick: 120,
                baseline: None,
                reference: [0; 3],
                last_input: None,
                cars: cars.encode(IVec3::ZERO, None),
            },
            0.0,
        );
        let vehicle = world.vehicle(e).unwrap();
        let pose = o.latest(2).unwrap().pose();
        let wheels = wheels(&o, 2, &pose, vehicle, 1.0);
        assert_eq!(wheels.len(), 4);
        for (k, (w, length)) in wheels.iter().zip(&settled).enumerate() {
            let s = &vehicle.wheels[k].suspension;
            // Where the ground under it puts it, not at a fixed height: the simulated travel
            // less the tyre's squash, which the ray cannot see (the seed's tyre: 2.0e5 N/m
            // vertically under about 2.5 kN, 1.2 cm), and the snapshot's 4 mm quanta.
            let drawn = (w.hub - s.mount).dot(s.axis);
            assert!(
                (drawn - length).abs() < 0.02,
                "wheel {k}: {drawn} vs {length}"
            );
            if s.max_steer > 0.0 {
                assert!(
                    (w.steer - steered).abs() < 0.01,
                    "wheel {k}: {} vs {steered}",
                    w.steer
                );
            } else {
                assert!((w.steer - s.toe).abs() < 1e-6);
            }
            assert_eq!(w.spin, 1.0);
        }
        assert!(steered > 0.05, "the front wheels steer: {steered}");
    }
}
