//! A race in a room: the authoritative world, the race rules and every car's inputs. The
//! room task owns it and steps it on the room's clock; nothing else touches it.
//!
//! Inputs arrive stamped with the tick they are for and wait in a per-car jitter buffer;
//! each tick a car applies the input stamped for it, or holds its last one when none came
//! (a late or lost packet). Inputs for ticks already stepped are dropped, and a car buffers
//! at most [`MAX_AHEAD`] ticks ahead. Cars without a person (bots, and players who left)
//! are driven by the autopilot.

use glam::IVec3;
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView, Traffic};
use sim_core::blueprint::builtin_car;
use sim_core::ids::EntityId;
use sim_core::input::DriverInput;
use sim_core::input_log::InputLog;
use sim_core::progress::{DriveLine, Projection};
use sim_core::protocol::{InputFrame, ResultEntry, ServerMessage};
use sim_core::race::{CarObservation, Phase, Race, RaceEvent, RaceRules};
use sim_core::scenario::observe;
use sim_core::snapshot::{CarSnapshot, SnapshotCars};
use sim_core::tick::Tick;
use sim_core::track::{StartSlot, Track};
use sim_core::world::{Spawn, World};
use std::collections::BTreeMap;

/// Furthest ahead of the room's clock a car's inputs may be buffered, ticks (one second).
pub const MAX_AHEAD: Tick = 120;
/// How long a parked car waits for its driver to reconnect, ticks (30 s).
pub const GRACE: Tick = 30 * 120;

/// Who drives a car.
#[derive(Clone, Debug, PartialEq)]
pub enum Driver {
    /// A connected person, by client id.
    Person(u32),
    /// The autopilot.
    Autopilot,
    /// Its person has gone: the autopilot pulls it over and stops it off the racing line;
    /// it leaves the race at tick `until` unless the person comes back first.
    Parked { client: u32, until: Tick },
}

/// One entry on the grid.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The id the lobby gave the car (as the protocol names cars).
    pub car: u32,
    /// Built-in blueprint name (`p917`, `hatch`).
    pub blueprint: String,
    pub driver: Driver,
}

struct Car {
    car: u32,
    id: EntityId,
    driver: Driver,
    held: InputFrame,
    /// The newest tick whose own input was applied.
    applied: Option<Tick>,
    pending: BTreeMap<Tick, InputFrame>,
    pilot: Autopilot,
    last: Projection,
}

pub struct Session {
    world: World,
    race: Race,
    line: DriveLine,
    cars: Vec<Car>,
    /// Every entry's entity and car id, removed cars included (for the results).
    ids: Vec<(EntityId, u32)>,
    /// Every person's input as applied, change-coded. Replayed into a session built from
    /// the same entries, it gives the same race to the bit.
    log: InputLog,
}

impl Session {
    /// The grid in `entries` order on `track`'s slots, the countdown starting now.
    pub fn new(track: &Track, laps: u32, entries: &[Entry]) -> Result<Session, String> {
        if entries.len() > track.start_slots.len() {
            return Err(format!(
                "{} cars for {} grid slots",
                entries.len(),
                track.start_slots.len()
            ));
        }
        let mut world = World::on_track(track)?;
        let line = DriveLine::new(track.drive_line.clone());
        let mut cars = Vec::with_capacity(entries.len());
        for (entry, slot) in entries.iter().zip(&track.start_slots) {
            let assembly = builtin_car(&entry.blueprint)?;
            let id = world.spawn(&assembly, Spawn::on_slot(slot, 0.0));
            cars.push(Car {
                car: entry.car,
                id,
                driver: entry.driver.clone(),
                held: InputFrame::default(),
                applied: None,
                pending: BTreeMap::new(),
                pilot: Autopilot::for_car(&world, id, line.clone(), AutopilotTuning::default()),
                last: line.project(slot.position),
            });
        }
        let grid: Vec<_> = cars
            .iter()
            .map(|c| (c.id, world.world_position(c.id).expect("spawned")))
            .collect();
        let rules = RaceRules {
            laps: laps.max(1),
            ..RaceRules::default()
        };
        let race = Race::new(line.clone(), rules, world.tick(), &grid).within(track);
        let ids = cars.iter().map(|c| (c.id, c.car)).collect();
        let start = world.tick();
        Ok(Session {
            world,
            race,
            line,
            cars,
            ids,
            log: InputLog::new(start),
        })
    }

    pub fn tick(&self) -> Tick {
        self.world.tick()
    }

    /// The tick of the start, before and after it.
    pub fn go(&self) -> Tick {
        self.race.go()
    }

    pub fn is_over(&self) -> bool {
        self.race.phase() == Phase::Over
    }

    pub fn state_digest(&self) -> u64 {
        self.world.state_digest()
    }

    /// Buffers a person's inputs for ticks `first..`; the ones already stepped, or too far
    /// ahead, are dropped. Returns the number kept.
    pub fn push_inputs(&mut self, client: u32, first: Tick, frames: &[InputFrame]) -> usize {
        let now = self.world.tick();
        let Some(car) = self
            .cars
            .iter_mut()
            .find(|c| c.driver == Driver::Person(client))
        else {
            return 0;
        };
        let mut kept = 0;
        for (k, frame) in frames.iter().enumerate() {
            let tick = first.saturating_add(k as Tick);
            if tick >= now && tick <= now + MAX_AHEAD {
                car.pending.insert(tick, *frame);
                kept += 1;
            }
        }
        kept
    }

    /// A person left: their car pulls over and waits [`GRACE`] ticks for them.
    pub fn park(&mut self, client: u32) {
        let until = self.world.tick() + GRACE;
        for car in &mut self.cars {
            if car.driver == Driver::Person(client) {
                car.driver = Driver::Parked { client, until };
                car.pending.clear();
                car.pilot.pull_over(true);
            }
        }
    }

    /// The inputs applied so far.
    pub fn input_log(&self) -> &InputLog {
        &self.log
    }

    /// Whether some parked car still waits for its driver.
    pub fn awaits_anyone(&self) -> bool {
        self.cars
            .iter()
            .any(|c| matches!(c.driver, Driver::Parked { .. }))
    }

    /// The person is back: their parked car, if it is still in the race, is theirs again.
    /// Returns its car id.
    pub fn reclaim(&mut self, client: u32) -> Option<u32> {
        let car = self
            .cars
            .iter_mut()
            .find(|c| matches!(c.driver, Driver::Parked { client: c0, .. } if c0 == client))?;
        car.driver = Driver::Person(client);
        car.pilot.pull_over(false);
        Some(car.car)
    }

    /// One 120 Hz tick; returns what everyone should hear about it.
    pub fn step(&mut self) -> Vec<ServerMessage> {
        let tick = self.world.tick();
        let views: Vec<CarView> = self
            .cars
            .iter()
            .map(|c| CarView::of(&self.world, c.id).expect("spawned"))
            .collect();
        let traffic: Vec<Traffic> = self
            .cars
            .iter_mut()
            .zip(&views)
            .map(|(c, view)| Traffic::of(&self.line, &mut c.last, view))
            .collect();
        for (c, view) in self.cars.iter_mut().zip(&views) {
            let input = match c.driver {
                Driver::Person(_) => {
                    // Stale entries (a tick already gone) cannot remain: they were dropped
                    // on arrival or are consumed here in order.
                    while let Some((&t, _)) = c.pending.first_key_value() {
                        if t >= tick {
                            break;
                        }
                        c.pending.pop_first();
                    }
                    // A gear request counts on its own tick only, not while held.
                    let fresh = c.pending.remove(&tick);
                    if let Some(frame) = fresh {
                        c.held = frame;
                        c.applied = Some(tick);
                        self.log.push(tick, c.car, frame);
                    }
                    let input = c.held.to_input();
                    DriverInput {
                        shift: if fresh.is_some() { input.shift } else { 0 },
                        ..input
                    }
                }
                Driver::Autopilot | Driver::Parked { .. } => {
                    c.pilot.drive_in_traffic(view, &traffic)
                }
            };
            self.world.set_input(c.id, self.race.gate(tick, input));
        }
        self.world.step();
        let observations: Vec<CarObservation> = self
            .cars
            .iter()
            .map(|c| observe(&self.world, c.id, c.driver == Driver::Autopilot).expect("spawned"))
            .collect();
        let mut out = Vec::new();
        // Parked cars whose time is up leave the world and the grid.
        let now = self.world.tick();
        let expired: Vec<(EntityId, u32)> = self
            .cars
            .iter()
            .filter(|c| matches!(c.driver, Driver::Parked { until, .. } if now >= until))
            .map(|c| (c.id, c.car))
            .collect();
        for (id, car) in expired {
            self.world.remove_car(id);
            self.cars.retain(|c| c.id != id);
            out.push(ServerMessage::CarRemoved { id: car });
        }
        let observations: Vec<CarObservation> = observations
            .into_iter()
            .filter(|o| self.cars.iter().any(|c| c.id == o.id))
            .collect();
        for event in self.race.update(self.world.tick(), &observations) {
            let car_of = |id: EntityId| self.cars.iter().find(|c| c.id == id).map(|c| c.car);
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
                RaceEvent::Reset {
                    car,
                    position,
                    heading,
                } => {
                    self.world
                        .reset_car(car, Spawn::on_slot(&StartSlot { position, heading }, 0.0));
                    if let Some(c) = self.cars.iter_mut().find(|c| c.id == car) {
                        c.last = self.line.project(position);
                    }
                }
                RaceEvent::Over => out.push(ServerMessage::Results(self.results())),
                RaceEvent::Countdown { .. } | RaceEvent::Go { .. } => {}
            }
        }
        out
    }

    pub fn results(&self) -> Vec<ResultEntry> {
        self.lap_results()
            .into_iter()
            .map(|(entry, _)| entry)
            .collect()
    }

    /// Car ids in grid order (the order of the poses in a snapshot).
    pub fn grid(&self) -> Vec<u32> {
        self.cars.iter().map(|c| c.car).collect()
    }

    /// Every car's state quantized against the world's origin cell, in grid order, keyed by
    /// car id: what the next snapshot carries.
    pub fn cars(&self) -> (IVec3, SnapshotCars) {
        let reference = self.world.origin();
        let cars = self
            .cars
            .iter()
            .map(|c| {
                let state = self.world.car_state(c.id).expect("spawned");
                (c.car, CarSnapshot::of(reference, &state))
            })
            .collect();
        (
            reference,
            SnapshotCars {
                tick: self.world.tick(),
                cars,
            },
        )
    }

    /// The newest tick of `client`'s own inputs that has been applied.
    pub fn last_input(&self, client: u32) -> Option<Tick> {
        self.cars
            .iter()
            .find(|c| c.driver == Driver::Person(client))
            .and_then(|c| c.applied)
    }

    /// [`Session::results`] with every car's lap times, ticks.
    pub fn lap_results(&self) -> Vec<(ResultEntry, Vec<Tick>)> {
        self.race
            .results()
            .into_iter()
            .filter_map(|r| {
                let &(_, car) = self.ids.iter().find(|(id, _)| *id == r.car)?;
                let entry = ResultEntry {
                    id: car,
                    place: r.place,
                    finished: r.finished,
                    laps: r.laps,
                    total: r.total,
                    best: r.best,
                };
                Some((entry, r.lap_times))
            })
            .collect()
    }

    /// The input the car of `client` applied last (for tests and the netcode harness).
    pub fn held_input(&self, client: u32) -> Option<InputFrame> {
        self.cars
            .iter()
            .find(|c| c.driver == Driver::Person(client))
            .map(|c| c.held)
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
            driver: Driver::Person(client),
        }
    }

    fn frame(throttle: u8) -> InputFrame {
        InputFrame {
            throttle,
            ..Default::default()
        }
    }

    #[test]
    fn each_input_applies_on_its_tick_and_a_gap_holds_the_last() {
        let mut s = Session::new(&ring(), 1, &[person(0, 7)]).unwrap();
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
        let entries = [
            person(0, 1),
            Entry {
                car: 1,
                blueprint: "p917".into(),
                driver: Driver::Autopilot,
            },
        ];
        // Live: inputs arrive in batches, some late (dropped), some ticks without any.
        let mut live = Session::new(&ring(), 1, &entries).unwrap();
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
        let mut replay = Session::new(&ring(), 1, &entries).unwrap();
        let frames = live.input_log().frames();
        let mut log = frames.iter().peekable();
        for t in 0..1500u64 {
            while let Some(&&(tick, car, frame)) = log.peek() {
                if tick != t {
                    break;
                }
                assert_eq!(car, 0);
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
            let mut s = Session::new(
                &ring(),
                1,
                &[
                    person(0, 1),
                    Entry {
                        car: 1,
                        blueprint: "p917".into(),
                        driver: Driver::Autopilot,
                    },
                ],
            )
            .unwrap();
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
