//! A race in a room: the race loop ([`Grid`]) with the room's people in it. The room task
//! owns it and steps it on the room's clock; nothing else touches it.
//!
//! A person's car takes the inputs they send, stamped with the tick they are for, through
//! the grid's jitter buffer (a late or lost input holds the last one). Cars without a
//! person (bots, and players who left) are driven by the autopilot. This layer maps the
//! room's client and car ids onto the grid's cars and the race's events onto messages.

use glam::IVec3;
use sim_core::aids::Aids;
use sim_core::blueprint::builtin_car;
use sim_core::ids::EntityId;
use sim_core::input_log::InputLog;
use sim_core::protocol::{InputFrame, ResultRow, ServerMessage};
use sim_core::race::{Driver, Grid, Phase, RaceEvent};
use sim_core::replay::{Recorder, Replay, TrackRef};
use sim_core::snapshot::{CarSnapshot, SnapshotCars};
use sim_core::tick::Tick;
use sim_core::track::Track;

pub use sim_core::race::MAX_AHEAD;
/// How long a parked car waits for its driver to reconnect, ticks (30 s).
pub const GRACE: Tick = 30 * 120;

/// One entry on the grid.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The id the lobby gave the car (as the protocol names cars).
    pub car: u32,
    /// Built-in blueprint name (`p917`, `hatch`).
    pub blueprint: String,
    /// The client who drives it; `None`: the autopilot.
    pub person: Option<u32>,
    /// Its driver's name, as the lobby shows it (for the replay).
    pub name: String,
    /// The driver aids its person chose (None: the blueprint's gearbox, no others).
    pub aids: Option<Aids>,
}

/// A car of the grid, as the room knows it.
struct Seat {
    /// The lobby's id for it.
    car: u32,
    id: EntityId,
    /// Its person's client id, while the car is theirs (driven, or parked for them).
    person: Option<u32>,
}

pub struct Session {
    grid: Grid,
    /// Every race is recorded, whoever drives.
    recorder: Recorder,
    seats: Vec<Seat>,
    /// Every entry's entity and car id, removed cars included (for the results).
    ids: Vec<(EntityId, u32)>,
}

impl Session {
    /// The grid in `entries` order on `track`'s slots (its file named by `file`), the
    /// countdown starting now.
    pub fn new(
        track: &Track,
        file: TrackRef,
        laps: u32,
        entries: &[Entry],
    ) -> Result<Session, String> {
        let assemblies = entries
            .iter()
            .map(|e| builtin_car(&e.blueprint))
            .collect::<Result<Vec<_>, _>>()?;
        let drivers: Vec<_> = entries
            .iter()
            .zip(&assemblies)
            .map(|(e, a)| {
                let driver = match e.person {
                    Some(_) => Driver::Scheduled,
                    None => Driver::Autopilot,
                };
                (a, driver)
            })
            .collect();
        let mut grid = Grid::new(track, laps, &drivers)?;
        for (e, id) in entries
            .iter()
            .zip(grid.cars().iter().map(|c| c.id).collect::<Vec<_>>())
        {
            if let Some(aids) = e.aids {
                grid.set_aids(id, aids);
            }
        }
        let seats: Vec<Seat> = entries
            .iter()
            .zip(grid.cars())
            .map(|(e, c)| Seat {
                car: e.car,
                id: c.id,
                person: e.person,
            })
            .collect();
        let ids = seats.iter().map(|s| (s.id, s.car)).collect();
        let names = entries.iter().map(|e| e.name.clone()).collect();
        let now = crate::unix_now();
        let recorder = Recorder::new(&grid, file, names, now);
        Ok(Session {
            grid,
            recorder,
            seats,
            ids,
        })
    }

    pub fn tick(&self) -> Tick {
        self.grid.tick()
    }

    /// The tick of the start, before and after it.
    pub fn go(&self) -> Tick {
        self.grid.race().go()
    }

    pub fn is_over(&self) -> bool {
        self.grid.race().phase() == Phase::Over
    }

    pub fn state_digest(&self) -> u64 {
        self.grid.world().state_digest()
    }

    /// The grid car `client` drives now (not one parked for them).
    fn driven_by(&self, client: u32) -> Option<EntityId> {
        self.seats
            .iter()
            .filter(|s| s.person == Some(client))
            .map(|s| s.id)
            .find(|&id| {
                self.grid
                    .car(id)
                    .is_some_and(|c| c.driver == Driver::Scheduled)
            })
    }

    /// Buffers a person's inputs for ticks `first..`; the ones already stepped, or too far
    /// ahead, are dropped. Returns the number kept.
    pub fn push_inputs(&mut self, client: u32, first: Tick, frames: &[InputFrame]) -> usize {
        match self.driven_by(client) {
            Some(id) => self.grid.schedule(id, first, frames),
            None => 0,
        }
    }

    /// The car `client` drives (or that is parked for them) drives with `aids` from the next
    /// tick on.
    pub fn set_aids(&mut self, client: u32, aids: Aids) {
        if let Some(seat) = self.seats.iter().find(|s| s.person == Some(client)) {
            self.grid.set_aids(seat.id, aids);
        }
    }

    /// A person left: their car pulls over and waits [`GRACE`] ticks for them.
    pub fn park(&mut self, client: u32) {
        if let Some(id) = self.driven_by(client) {
            let until = self.grid.tick() + GRACE;
            self.grid.park(id, until);
        }
    }

    /// The inputs applied so far.
    pub fn input_log(&self) -> &InputLog {
        self.grid.input_log()
    }

    /// Whether some parked car still waits for its driver.
    pub fn awaits_anyone(&self) -> bool {
        self.grid
            .cars()
            .iter()
            .any(|c| matches!(c.driver, Driver::Parked { .. }))
    }

    /// The person is back: their parked car, if it is still in the race, is theirs again.
    /// Returns its car id.
    pub fn reclaim(&mut self, client: u32) -> Option<u32> {
        let seat = self
            .seats
            .iter()
            .find(|s| s.person == Some(client) && self.grid.car(s.id).is_some())?;
        self.grid.reclaim(seat.id).then_some(seat.car)
    }

    /// One 120 Hz tick; returns what everyone should hear about it.
    pub fn step(&mut self) -> Vec<ServerMessage> {
        let stepped = self.grid.step();
        self.recorder.stepped(&self.grid);
        let mut out = Vec::new();
        for id in stepped.removed {
            if let Some(k) = self.seats.iter().position(|s| s.id == id) {
                out.push(ServerMessage::CarRemoved {
                    id: self.seats.remove(k).car,
                });
            }
        }
        for event in stepped.events {
            let car_of = |id: EntityId| self.seats.iter().find(|s| s.id == id).map(|s| s.car);
            match event {
                RaceEvent::Lap {
                    car,
                    lap,
                    time,
                    best,
                } => out.extend(car_of(car).map(|id| ServerMessage::Lap {
                    id,
                    lap,
                    time,
                    best,
                })),
                RaceEvent::Finished {
                    car, place, total, ..
                } => out.extend(car_of(car).map(|id| ServerMessage::Finished { id, place, total })),
                RaceEvent::WrongWay { car, on } => {
                    out.extend(car_of(car).map(|id| ServerMessage::WrongWay { id, on }))
                }
                RaceEvent::Over => out.push(ServerMessage::Results(self.results())),
                RaceEvent::Reset { .. } | RaceEvent::Countdown { .. } | RaceEvent::Go { .. } => {}
            }
        }
        out
    }

    /// Car ids in grid order (the order of the poses in a snapshot).
    pub fn grid(&self) -> Vec<u32> {
        self.seats.iter().map(|s| s.car).collect()
    }

    /// Every car's state quantized against the world's origin cell, in grid order, keyed by
    /// car id: what the next snapshot carries.
    pub fn cars(&self) -> (IVec3, SnapshotCars) {
        let world = self.grid.world();
        let reference = world.origin();
        let cars = self
            .seats
            .iter()
            .map(|s| {
                let state = world.car_state(s.id).expect("spawned");
                (s.car, CarSnapshot::of(reference, &state))
            })
            .collect();
        (
            reference,
            SnapshotCars {
                tick: world.tick(),
                cars,
            },
        )
    }

    /// Marks tick `tick` (kept within the race so far) of car `car` (its car id) with
    /// `note` by `author`, in the replay; the tick it was kept at, or None for a car not on
    /// the grid.
    pub fn mark(&mut self, tick: Tick, car: u32, author: &str, note: &str) -> Option<Tick> {
        let (id, _) = *self.ids.iter().find(|(_, c)| *c == car)?;
        self.recorder.mark(&self.grid, tick, id, author, note)
    }

    /// The race as far as it has run, as a replay.
    pub fn replay(&self) -> Replay {
        self.recorder.replay(&self.grid)
    }

    /// The newest tick of `client`'s own inputs that has been applied.
    pub fn last_input(&self, client: u32) -> Option<Tick> {
        self.grid.car(self.driven_by(client)?)?.applied()
    }

    /// The classification, cars by their ids.
    pub fn results(&self) -> Vec<ResultRow<u32>> {
        self.grid
            .race()
            .results()
            .into_iter()
            .filter_map(|r| {
                let &(_, car) = self.ids.iter().find(|(id, _)| *id == r.car)?;
                Some(r.map_car(|_| car))
            })
            .collect()
    }

    /// The input the car of `client` applied last (for tests and the netcode harness).
    pub fn held_input(&self, client: u32) -> Option<InputFrame> {
        Some(self.grid.held(self.driven_by(client)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> Track {
        sim_core::track::builtin_track("ring").unwrap()
    }

    fn person(car: u32, client: u32) -> Entry {
        Entry {
            car,
            blueprint: "hatch".into(),
            person: Some(client),
            name: format!("Player {client}"),
            aids: None,
        }
    }

    fn bot(car: u32) -> Entry {
        Entry {
            car,
            blueprint: "p917".into(),
            person: None,
            name: "Autopilot 1".into(),
            aids: None,
        }
    }

    fn ring_digest() -> u64 {
        let (_, bytes) = sim_core::track::BUILTIN_TRACKS
            .iter()
            .find(|(n, _)| *n == "ring")
            .unwrap();
        sim_core::track::file_digest(bytes)
    }

    fn new(entries: &[Entry]) -> Session {
        let file = TrackRef {
            name: "ring".into(),
            digest: ring_digest(),
        };
        Session::new(&ring(), file, 1, entries).unwrap()
    }

    #[test]
    fn a_rooms_race_replays_to_the_bit_with_a_person_who_left_and_came_back() {
        let mut s = new(&[person(0, 1), bot(1), person(2, 3)]);
        for t in 0..2400u64 {
            if t % 3 == 0 {
                let steering = ((t / 90) % 5) as i8 * 20 - 40;
                let frames = [InputFrame {
                    steering,
                    throttle: 230,
                    ..Default::default()
                }; 3];
                s.push_inputs(1, t, &frames);
                s.push_inputs(3, t, &frames);
            }
            if t == 900 {
                s.park(1);
            }
            if t == 1300 {
                assert_eq!(s.reclaim(1), Some(0));
            }
            if t == 1000 {
                s.park(3);
            }
            s.step();
        }
        let replay = s.replay();
        assert_eq!(replay.cars[0].name, "Player 1");
        assert_eq!(replay.changes.len(), 3, "{:?}", replay.changes);
        assert_eq!(replay.keyframes.last().unwrap().digest, s.state_digest());
        let bytes = replay.encode();
        let back = sim_core::replay::Replay::decode(&bytes).unwrap();
        let cars = sim_core::replay::builtin_cars(&back).unwrap();
        let verified = sim_core::replay::verify(&back, &ring(), ring_digest(), &cars).unwrap();
        assert_eq!(verified.ticks, 2400);
    }

    #[test]
    fn a_persons_driver_aids_are_on_their_car_from_the_grid_on_and_in_the_replay() {
        use sim_core::race::CarChange;
        let abs_only = Aids {
            abs: true,
            traction: false,
            automatic: true,
        };
        let chosen = Entry {
            aids: Some(abs_only),
            ..person(0, 1)
        };
        let mut s = new(&[chosen, bot(1)]);
        let aids_of = |s: &Session, k: usize| {
            let id = s.grid.cars()[k].id;
            s.grid.world().vehicle(id).unwrap().aids()
        };
        assert_eq!(aids_of(&s, 0), abs_only);
        // The bot drives with the blueprint's automatic and nothing else.
        assert!(!aids_of(&s, 1).abs && aids_of(&s, 1).automatic);
        for t in 0..600u64 {
            if t == 400 {
                s.set_aids(1, Aids::ALL);
                // Not a person of this race: nothing changes.
                s.set_aids(9, Aids::ALL);
            }
            s.push_inputs(1, t, &[frame(255)]);
            s.step();
        }
        assert_eq!(aids_of(&s, 0), Aids::ALL);
        let replay = s.replay();
        let aids: Vec<(u64, CarChange)> = replay
            .changes
            .iter()
            .filter(|c| matches!(c.change, CarChange::Aids(_)))
            .map(|c| (c.tick, c.change))
            .collect();
        assert_eq!(
            aids,
            [
                (0, CarChange::Aids(abs_only)),
                (400, CarChange::Aids(Aids::ALL))
            ]
        );
        let cars = sim_core::replay::builtin_cars(&replay).unwrap();
        sim_core::replay::verify(&replay, &ring(), ring_digest(), &cars).unwrap();
    }

    fn frame(throttle: u8) -> InputFrame {
        InputFrame {
            throttle,
            ..Default::default()
        }
    }

    #[test]
    fn each_input_applies_on_its_tick_and_a_gap_holds_the_last() {
        let mut s = new(&[person(0, 7)]);
        // Ticks 0..3 arrive, tick 3 is lost, tick 4 arrives.
        assert_eq!(s.push_inputs(7, 0, &[frame(10), frame(20), frame(30)]), 3);
        assert_eq!(s.push_inputs(7, 4, &[frame(50)]), 1);
        let mut seen = Vec::new();
        for _ in 0..6 {
            s.step();
            seen.push(s.held_input(7).unwrap().throttle);
        }
        assert_eq!(seen, [10, 20, 30, 30, 50, 50]);
        // Late and far-future inputs are dropped; another client's are ignored.
        assert_eq!(s.push_inputs(7, 2, &[frame(99)]), 0);
        assert_eq!(s.push_inputs(7, s.tick() + MAX_AHEAD + 1, &[frame(99)]), 0);
        assert_eq!(s.push_inputs(8, s.tick(), &[frame(99)]), 0);
    }

    #[test]
    fn an_input_log_replayed_gives_the_same_state_digest() {
        let entries = [person(0, 1), bot(1)];
        // Live: inputs arrive in batches, some late (dropped), some ticks without any.
        let mut live = new(&entries);
        for t in 0..1500u64 {
            if t % 5 == 0 {
                let steer = ((t / 100) % 3) as i8 * 40 - 40;
                let frames: Vec<InputFrame> = (0..3)
                    .map(|k| InputFrame {
                        steering: steer,
                        throttle: if t < 900 { 255 } else { 0 },
                        brake: if t >= 1200 { 200 } else { 0 },
                        shift: if t == 600 && k == 0 { 1 } else { 0 },
                        ..Default::default()
                    })
                    .collect();
                // Every seventh batch comes two ticks late.
                let first = if t % 35 == 0 { t.saturating_sub(2) } else { t };
                live.push_inputs(1, first, &frames);
            }
            live.step();
        }
        // Replay: each logged frame on its tick, nothing else.
        let mut replay = new(&entries);
        let frames = live.input_log().frames();
        let mut log = frames.iter().peekable();
        for t in 0..1500u64 {
            while let Some(&&(tick, car, frame)) = log.peek() {
                if tick != t {
                    break;
                }
                assert_eq!(car, frames[0].1, "only the person's car is logged");
                replay.push_inputs(1, tick, &[frame]);
                log.next();
            }
            replay.step();
        }
        // Only changes are kept: the first frame, 14 steering changes (the gear request at
        // 600, the throttle off at 900 and the brake on at 1200 come with three of them)
        // and the frame after the gear request.
        assert_eq!(live.input_log().len(), 16);
        assert!(frames.contains(&(
            600,
            0,
            InputFrame {
                shift: 1,
                ..frames[0].2
            }
        )));
        assert_eq!(replay.state_digest(), live.state_digest());
        assert_eq!(replay.input_log(), live.input_log());
    }

    #[test]
    fn the_same_inputs_give_the_same_race() {
        let run = || {
            let mut s = new(&[person(0, 1), bot(1)]);
            for t in 0..1200 {
                if t % 4 == 0 {
                    let throttle = if t < 600 { 255 } else { 0 };
                    s.push_inputs(1, t, &[frame(throttle); 4]);
                }
                s.step();
            }
            s.state_digest()
        };
        assert_eq!(run(), run());
    }
}
