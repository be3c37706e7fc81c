//! The online game as the page shows it: the [`HudState`] that the HUD and
//! `window.hempster.state()` read of sim-core's [`NetClient`] (which follows the room and
//! the race and predicts the player's car), the other cars' wheels as the snapshots and the
//! ground put them, and a refusal or notice in a player's words.

use crate::hud::{CarRow, ChatLine, HudState, MarkerRow, ResultLine};
use crate::mesh::{Lights, WheelPose, wheel_pose, wheel_poses};
use crate::telemetry::Trace;
use sim_core::client::{ClientPhase, NetClient, Told};
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::protocol::{Notice, Refusal};
use sim_core::snapshot::{CarSnapshot, Pose};
use sim_core::telemetry::Telemetry;
use sim_core::tick::{TICK_HZ, Tick};
use sim_core::vehicle::Vehicle;
use sim_core::world_space::heading;
use std::collections::BTreeMap;

/// What `client` shows at page time `now_ms`, a spectator following car `watched` (None:
/// the first).
pub fn hud(client: &NetClient, now_ms: f64, watched: Option<u32>) -> HudState {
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
            Some(
                CarRow {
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
                    off_road: mine.map_or(0, crate::game::off_road),
                    gap_s: None,
                    laps_down: None,
                }
                .with_gap(order.first().and_then(|&leader| client.gap(id, leader))),
            )
        })
        .collect();
    let player = match client.you() {
        Some(me) => cars.iter().position(|c| c.id == me),
        None => watched
            .and_then(|w| cars.iter().position(|c| c.id == w))
            .or((!cars.is_empty()).then_some(0)),
    };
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
        max_players: client.max_players(),
        starting: client.starting(),
        redline_rpm: own
            .filter(|_| followed == client.you())
            .map(crate::game::redline_rpm),
        watching_until_next: client.you().is_none()
            && client.message() == Some(&Told::Notice(Notice::WatchingUntilRaceEnds)),
        chat: client
            .chat()
            .map(|(from, text)| ChatLine {
                from: from.clone(),
                text: text.clone(),
            })
            .collect(),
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
        last_lap_s: followed.and_then(|id| client.last_lap(id)).map(seconds),
        sectors: followed
            .map(|id| crate::hud::Splits::of(&client.sectors(id)))
            .unwrap_or_default(),
        cars,
        message: client.message().map(told_text),
        corrections,
        worst_correction_m,
        resyncs: client.resyncs(),
        wrong_way: followed.is_some_and(|id| client.wrong_way(id)),
        results,
        markers: client
            .markers()
            .iter()
            .map(|(tick, car, author, note)| MarkerRow {
                tick: *tick,
                car: *car,
                name: client.name_of(*car),
                author: author.clone(),
                note: note.clone(),
            })
            .collect(),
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

/// Car `id`'s brake and reverse lights: the player's own as predicted, another's as its
/// newest snapshot says.
pub fn lights(client: &NetClient, id: u32) -> Lights {
    if Some(id) == client.you()
        && let Some((world, me)) = client.prediction()
        && let Some(own) = world.vehicle(me)
    {
        return Lights::of(own);
    }
    client
        .latest(id)
        .map_or_else(Lights::default, Lights::of_snapshot)
}

/// Samples car `id` into `trace` at page time `now_ms`: the player's own car from its
/// prediction (every channel), another from its latest snapshot at its drawn pose (speed,
/// rpm, gear, steering angle, yaw rate, place; the accelerations from the velocity's change
/// since its last sample). Nothing new when the tick has not moved on.
pub fn sample(client: &NetClient, now_ms: f64, id: u32, trace: &mut Trace) {
    let car = EntityId(id);
    trace.follow(Some(car), client.go());
    let own = client
        .prediction()
        .filter(|_| Some(id) == client.you())
        .and_then(|(world, me)| Some((Telemetry::capture(world, me), world.body_frame(me)?)));
    let (mut t, rotation) = match own {
        Some((t, frame)) => (t, frame.rotation),
        None => {
            let Some(snap) = client.latest(id) else {
                return;
            };
            let pose = client
                .poses(now_ms)
                .into_iter()
                .find(|(c, _)| *c == id)
                .map_or_else(|| snap.pose(), |(_, p)| p);
            let unknown = f32::NAN;
            let t = Telemetry {
                tick: client.server_tick(now_ms).max(0.0) as Tick,
                position: pose.position.to_world(),
                velocity: snap.linvel(),
                yaw_rate: snap.angvel().z,
                rpm: snap.rpm(),
                gear: snap.gear.clamp(-1, 9) as i8,
                steer_angle: snap.steer(),
                input: DriverInput {
                    steering: unknown,
                    throttle: unknown,
                    brake: unknown,
                    handbrake: unknown,
                    shift: 0,
                },
                accel_long: 0.0,
                accel_lat: 0.0,
                lap: None,
                wheels: Vec::new(),
            };
            (t, pose.rotation)
        }
    };
    if trace.latest().is_some_and(|last| last.tick >= t.tick) {
        return;
    }
    t.lap = client.lap_point(id);
    trace.observe(car, t, rotation);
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
        Notice::Removed => "The host removed you from the room.".into(),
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
        Refusal::Removed => "The host removed you from that room.".into(),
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
    use glam::IVec3;
    use sim_core::client::Want;
    use sim_core::input::DriverInput;
    use sim_core::net::fixtures::{counting_down_as, give, on_the_grid, ring, snapshot, standing};
    use sim_core::protocol::ServerMessage;
    use sim_core::world::{Spawn, World};

    #[test]
    fn the_servers_laps_and_places_give_the_hud_its_lap_times_and_ranks() {
        let mut o = counting_down_as(Want::Join("ABCDE".into()), Some(1), 2, Some(&ring()));
        give(&mut o, standing(1, 100, None), 0.0);
        // On the grid: the pole sitter (Ada, slot 0) leads; no lap time before Go.
        let s = hud(&o, 0.0, None);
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
        give(&mut o, standing(2, 7560, None), 1000.0);
        let s = hud(&o, 1000.0, None);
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
        let s = hud(&o, 1000.0, None);
        assert_eq!(s.cars.iter().map(|c| c.rank).collect::<Vec<_>>(), [2, 1]);
    }

    #[test]
    fn a_car_left_on_the_grid_falls_behind_the_leader_by_the_clock() {
        use sim_core::net::fixtures::standing_off;
        let track = ring();
        let mut o = counting_down_as(Want::Join("ABCDE".into()), Some(2), 2, Some(&track));
        // Go is at 360. Ada drives off at 20 m/s along her slot's heading, a snapshot every
        // 12 ticks; Bob stays on his slot, behind the line.
        let heading = track.start_slots[0].heading as f64;
        let ahead = glam::DVec3::new(-heading.sin(), heading.cos(), 0.0);
        let mut gaps = Vec::new();
        for (seq, tick) in (360..=1560).step_by(12).enumerate() {
            let d = 20.0 * (tick - 360) as f64 / 120.0;
            let now = tick as f64 * 1000.0 / 120.0;
            give(
                &mut o,
                standing_off(seq as u32 + 1, tick, None, ahead * d),
                now,
            );
            let s = hud(&o, now, None);
            let bob = s.cars.iter().find(|c| c.id == 2).unwrap();
            let ada = s.cars.iter().find(|c| c.id == 1).unwrap();
            assert_eq!(ada.gap_s, None, "the leader has no gap");
            gaps.push((tick, bob.gap_s));
        }
        // Once Ada has crossed the line, Bob's gap is the time since she did: it grows
        // with the clock, a second a second.
        let (t0, g0) = gaps[gaps.len() - 51];
        let (t1, g1) = gaps[gaps.len() - 1];
        let (g0, g1) = (g0.expect("timed"), g1.expect("timed"));
        let dt = (t1 - t0) as f64 / 120.0;
        assert!((g1 - g0 - dt).abs() < 1e-6, "{g0} to {g1} in {dt} s");
        // And at most the 10 s since Go (Ada was at Bob's distance by then at the latest).
        assert!(g1 > 5.0 && g1 <= 10.0 + 1e-9, "{g1}");
    }

    #[test]
    fn a_wrong_way_warning_reaches_the_followed_car_only() {
        let mut o = on_the_grid(&ring());
        give(&mut o, standing(1, 400, None), 0.0);
        give(&mut o, ServerMessage::WrongWay { id: 2, on: true }, 0.0);
        assert!(!hud(&o, 0.0, None).wrong_way, "Bob's warning is Bob's");
        give(&mut o, ServerMessage::WrongWay { id: 1, on: true }, 0.0);
        assert!(hud(&o, 0.0, None).wrong_way);
        give(&mut o, ServerMessage::WrongWay { id: 1, on: false }, 0.0);
        assert!(!hud(&o, 0.0, None).wrong_way);
    }

    #[test]
    fn refusals_are_said_in_words_a_player_understands() {
        let text = refusal_text(&Refusal::Protocol("Ack is not allowed while Player".into()));
        assert!(!text.contains("Ack") && !text.contains("Player"), "{text}");
        assert!(text.contains("reload"), "{text}");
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
        let cars = vec![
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
        ];
        give(&mut o, snapshot(1, 120, None, cars), 0.0);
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
