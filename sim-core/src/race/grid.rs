//! The race loop: the cars on a track's grid, each with its [`Driver`], stepped tick by
//! tick under the race rules. The headless race, the browser's local game and the server's
//! rooms are thin layers over it, so a race runs the same, to the bit, wherever it runs.
//!
//! Each tick every car is seen (its view, and its place along the drive line for the
//! others' traffic), each driver gives its input, the race's gate holds everyone before the
//! start, the world steps, parked cars whose time is up leave, and the race rules see the
//! rest; the resets they ask for are applied at once.

use crate::autopilot::{Autopilot, AutopilotTuning, CarLimits, CarView, StandIn, Traffic};
use crate::blueprint::Assembly;
use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::input_log::InputLog;
use crate::progress::{DriveLine, NearProjection, Projection};
use crate::protocol::InputFrame;
use crate::race::impairment::{Impaired, MotorImpairment};
use crate::race::traffic::{TrafficDriver, TrafficOrder, TrafficSpec};
use crate::race::{CarObservation, Race, RaceEvent, RaceRules};
use crate::tick::Tick;
use crate::track::{StartSlot, Track};
use crate::world::{Spawn, World};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// Furthest ahead of the race's clock a scheduled input may be, ticks (one second).
pub const MAX_AHEAD: Tick = 120;

/// Who drives a car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Driver {
    /// The autopilot (AI opponents and bots).
    Autopilot,
    /// A person at this machine: these controls hold until changed; a gear request in them
    /// applies on one tick.
    Controls(DriverInput),
    /// A person far away: each tick takes the input scheduled for it
    /// ([`Grid::schedule`]), or holds the last one when none came.
    Scheduled,
    /// Its person has gone: the autopilot pulls it over and stops it off the racing line;
    /// it leaves the race at tick `until` unless handed back first ([`Grid::reclaim`]).
    Parked { until: Tick },
    /// Traffic: not racing (not in the standings or the results), it keeps to its lane
    /// behind the car ahead ([`TrafficDriver`]).
    Traffic(TrafficSpec),
    /// The autopilot standing in for a study's participant ([`StandIn`]).
    StandIn(StandIn),
}

impl Driver {
    /// Whether the car races (traffic does not).
    pub fn races(&self) -> bool {
        !matches!(self, Driver::Traffic(_))
    }
}

/// One car on the grid.
#[derive(Clone)]
pub struct GridCar {
    pub id: EntityId,
    /// The name of its blueprint.
    pub blueprint: String,
    pub driver: Driver,
    /// Times the race rules put it back on the track.
    pub resets: u32,
    /// The race rules' wrong-way warning is on for it.
    pub wrong_way: bool,
    pilot: Autopilot,
    /// A traffic car's driver.
    traffic: Option<TrafficDriver>,
    /// What a condition does to its inputs.
    impaired: Option<Impaired>,
    /// Its last projection on the drive line, for the others' view of it.
    last: Projection,
    /// Its projection from `last` after the world's last step, for the race rules and for
    /// its next tick (None once it is reset).
    ahead: Option<NearProjection>,
    /// Scheduled inputs by tick, at most [`MAX_AHEAD`] ahead.
    pending: BTreeMap<Tick, InputFrame>,
    /// The newest tick whose own scheduled input was applied.
    applied: Option<Tick>,
}

impl GridCar {
    /// The newest tick whose own scheduled input was applied.
    pub fn applied(&self) -> Option<Tick> {
        self.applied
    }

    /// A traffic car's driver.
    pub fn traffic(&self) -> Option<&TrafficDriver> {
        self.traffic.as_ref()
    }

    /// The impairment acting on its inputs.
    pub fn impairment(&self) -> Option<&MotorImpairment> {
        self.impaired.as_ref().map(|i| i.spec())
    }

    /// Its place along the race's line after the last step: arc length (m) and offset to
    /// the left of the line (m).
    pub fn place(&self) -> Projection {
        self.last
    }
}

/// Who drives a car, as a replay has it: a person's inputs, from a socket or from this
/// machine's controls alike, are in the input log.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum DriverKind {
    Autopilot,
    Person,
    /// Parked until the tick, by [`Grid::set_driver`] (not [`Grid::park`], which also pulls
    /// it over).
    Parked {
        until: Tick,
    },
    Traffic(TrafficSpec),
    StandIn(StandIn),
}

impl DriverKind {
    fn of(driver: Driver) -> DriverKind {
        match driver {
            Driver::Autopilot => DriverKind::Autopilot,
            Driver::Controls(_) | Driver::Scheduled => DriverKind::Person,
            Driver::Parked { until } => DriverKind::Parked { until },
            Driver::Traffic(spec) => DriverKind::Traffic(spec),
            Driver::StandIn(s) => DriverKind::StandIn(s),
        }
    }

    /// `autopilot`, `person`, `parked`, `traffic` or `stand-in`, as replays' summaries and
    /// indexes name it.
    pub fn name(self) -> &'static str {
        match self {
            DriverKind::Autopilot => "autopilot",
            DriverKind::Person => "person",
            DriverKind::Parked { .. } => "parked",
            DriverKind::Traffic(_) => "traffic",
            DriverKind::StandIn(_) => "stand-in",
        }
    }

    /// The driver a re-simulation gives the car: a person's inputs come from the log.
    pub fn driver(self) -> Driver {
        match self {
            DriverKind::Autopilot => Driver::Autopilot,
            DriverKind::Person => Driver::Scheduled,
            DriverKind::Parked { until } => Driver::Parked { until },
            DriverKind::Traffic(spec) => Driver::Traffic(spec),
            DriverKind::StandIn(s) => Driver::StandIn(s),
        }
    }
}

/// Something done to a car between two ticks other than its inputs, which a re-simulation
/// must do again at the same tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum CarChange {
    /// [`Grid::set_driver`] to a driver of another kind.
    Driver(DriverKind),
    /// [`Grid::park`].
    Park { until: Tick },
    /// [`Grid::reclaim`].
    Reclaim,
    /// [`Grid::place`]: the spawn's cell, its point in the cell (m), heading (rad) and
    /// speed (m/s).
    Place {
        cell: [i32; 3],
        local: [f32; 3],
        heading: f32,
        speed: f32,
    },
    /// [`Grid::order`]: an order to a traffic car.
    Order(TrafficOrder),
    /// [`Grid::impair`]: an impairment on the car's inputs from then on.
    Impair(MotorImpairment),
    /// [`Grid::set_aids`]: the driver aids it drives with from then on (replay format 4).
    Aids(crate::aids::Aids),
}

impl CarChange {
    fn place(spawn: Spawn) -> CarChange {
        CarChange::Place {
            cell: spawn.position.cell.to_array(),
            local: spawn.position.local.to_array(),
            heading: spawn.heading,
            speed: spawn.speed,
        }
    }
}

/// A [`CarChange`] to car `car` (its entity id) before tick `tick` was stepped.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Change {
    pub tick: Tick,
    pub car: u32,
    pub change: CarChange,
}

/// A car as the grid was set up with it.
#[derive(Clone, Debug, PartialEq)]
pub struct Entrant {
    pub id: EntityId,
    /// Its blueprint's name and [`Assembly::digest`].
    pub blueprint: String,
    pub blueprint_digest: u64,
    pub slot: StartSlot,
    pub driver: DriverKind,
}

/// What a tick did besides moving the cars, in order.
#[derive(Debug, Default)]
pub struct Stepped {
    /// Parked cars whose time ran out: they have left the world.
    pub removed: Vec<EntityId>,
    /// What the race rules said (resets already applied).
    pub events: Vec<RaceEvent>,
}

/// A race on a track: the world, the rules and every car with its driver.
///
/// A clone steps on exactly as the original would (a replay's checkpoints).
#[derive(Clone)]
pub struct Grid {
    world: World,
    line: DriveLine,
    race: Race,
    cars: Vec<GridCar>,
    /// Every person's input applied (scheduled, or this machine's controls quantized as a
    /// frame), change-coded: replayed as a schedule into a grid built the same way, with
    /// `changes` made again at their ticks, it gives the same race to the bit.
    log: InputLog,
    changes: Vec<Change>,
    entrants: Vec<Entrant>,
    views: Vec<CarView>,
    traffic: Vec<Traffic>,
    /// Each car's projection this tick, for its autopilot.
    near: Vec<NearProjection>,
    /// The last ticks' `traffic`, newest last, as long as the slowest [`StandIn`] reacts.
    seen: VecDeque<Vec<Traffic>>,
}

/// The autopilot a car's driver steers with: a stand-in's own tuning, else the racing one.
fn pilot_for(driver: Driver, line: &DriveLine, limits: CarLimits) -> Autopilot {
    let tuning = match driver {
        Driver::StandIn(s) => s.tuning(),
        _ => AutopilotTuning::default(),
    };
    Autopilot::new(line.clone(), limits, tuning)
}

fn traffic_for(driver: Driver, line: &DriveLine, limits: CarLimits) -> Option<TrafficDriver> {
    match driver {
        Driver::Traffic(spec) => Some(TrafficDriver::new(spec, line, limits)),
        _ => None,
    }
}

impl Grid {
    /// `entries` on the first grid slots of `track`, in order, racing `laps` laps; the
    /// countdown starts at once.
    pub fn new(track: &Track, laps: u32, entries: &[(&Assembly, Driver)]) -> Result<Grid, String> {
        if entries.len() > track.start_slots.len() {
            return Err(format!(
                "{} cars for {} grid slots",
                entries.len(),
                track.start_slots.len()
            ));
        }
        let placed: Vec<_> = entries
            .iter()
            .zip(&track.start_slots)
            .map(|(&(assembly, driver), &slot)| (assembly, driver, slot))
            .collect();
        Grid::placed(track, laps, &placed)
    }

    /// As [`Grid::new`], each car standing where its own slot says instead of on the track's
    /// grid (a scene set up for a test or an experiment). The race counts each car's progress
    /// from there.
    pub fn placed(
        track: &Track,
        laps: u32,
        entries: &[(&Assembly, Driver, StartSlot)],
    ) -> Result<Grid, String> {
        let rules = RaceRules {
            laps: laps.max(1),
            ..RaceRules::default()
        };
        Grid::with_rules(track, rules, entries)
    }

    /// As [`Grid::placed`], under `rules` (a replay's race, an experiment's).
    pub fn with_rules(
        track: &Track,
        rules: RaceRules,
        entries: &[(&Assembly, Driver, StartSlot)],
    ) -> Result<Grid, String> {
        let mut world = World::on_track(track)?;
        let line = DriveLine::new(track.drive_line.clone());
        let mut cars = Vec::with_capacity(entries.len());
        let mut entrants = Vec::with_capacity(entries.len());
        for &(assembly, driver, ref slot) in entries {
            let id = world.spawn(assembly, Spawn::on_slot(slot, 0.0));
            entrants.push(Entrant {
                id,
                blueprint: assembly.name.clone(),
                blueprint_digest: assembly.digest(),
                slot: *slot,
                driver: DriverKind::of(driver),
            });
            let limits = CarLimits::of(world.vehicle(id).expect("spawned"));
            cars.push(GridCar {
                id,
                blueprint: assembly.name.clone(),
                driver,
                resets: 0,
                wrong_way: false,
                pilot: pilot_for(driver, &line, limits),
                traffic: traffic_for(driver, &line, limits),
                impaired: None,
                last: line.project(slot.position),
                ahead: None,
                pending: BTreeMap::new(),
                applied: None,
            });
        }
        // Traffic is on the road, not in the race.
        let grid: Vec<_> = cars
            .iter()
            .filter(|c| c.driver.races())
            .map(|c| (c.id, world.world_position(c.id).expect("spawned")))
            .collect();
        let rules = RaceRules {
            laps: rules.laps.max(1),
            ..rules
        };
        let race = Race::new(line.clone(), rules, world.tick(), &grid).within(track);
        let log = InputLog::new(world.tick());
        Ok(Grid {
            seen: VecDeque::new(),
            views: Vec::with_capacity(cars.len()),
            traffic: Vec::with_capacity(cars.len()),
            near: Vec::with_capacity(cars.len()),
            world,
            line,
            race,
            cars,
            log,
            changes: Vec::new(),
            entrants,
        })
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn race(&self) -> &Race {
        &self.race
    }

    /// The track's drive line the race is counted along.
    pub fn line(&self) -> &DriveLine {
        &self.line
    }

    pub fn tick(&self) -> Tick {
        self.world.tick()
    }

    /// The cars still in the race, in grid order.
    pub fn cars(&self) -> &[GridCar] {
        &self.cars
    }

    pub fn car(&self, id: EntityId) -> Option<&GridCar> {
        self.cars.iter().find(|c| c.id == id)
    }

    /// The scheduled input in force for car `id` (the last one applied).
    pub fn held(&self, id: EntityId) -> InputFrame {
        self.log.held(id.0)
    }

    /// The people's inputs applied so far.
    pub fn input_log(&self) -> &InputLog {
        &self.log
    }

    /// The changes made to cars between ticks so far, in order.
    pub fn changes(&self) -> &[Change] {
        &self.changes
    }

    /// The cars as the grid was set up, in grid order (those that left included).
    pub fn entrants(&self) -> &[Entrant] {
        &self.entrants
    }

    fn note(&mut self, id: EntityId, change: CarChange) {
        self.changes.push(Change {
            tick: self.world.tick(),
            car: id.0,
            change,
        });
    }

    /// Puts car `id` at `spawn` at once, as the race rules put a car back on the track, but
    /// unasked: the rules are not told (a test driving a car off the world, an experiment's
    /// scene). Returns false for a car not in the race.
    pub fn place(&mut self, id: EntityId, spawn: Spawn) -> bool {
        if self.car(id).is_none() {
            return false;
        }
        self.note(id, CarChange::place(spawn));
        self.put(id, spawn, spawn.position.to_world()).is_some()
    }

    /// Puts car `id` at `spawn` in the world, and its place on the line where `at` projects
    /// (the rules' resets and [`Grid::place`] alike). None for a car not in the race.
    fn put(&mut self, id: EntityId, spawn: Spawn, at: glam::DVec3) -> Option<&mut GridCar> {
        self.world.reset_car(id, spawn);
        let c = self.cars.iter_mut().find(|c| c.id == id)?;
        c.last = self.line.project(at);
        c.ahead = None;
        Some(c)
    }

    /// Hands car `id` to `driver` from the next tick on. A car that races stays in the race
    /// as traffic (out of the standings it never was in, for one that joins as traffic).
    pub fn set_driver(&mut self, id: EntityId, driver: Driver) {
        let Some(c) = self.cars.iter_mut().find(|c| c.id == id) else {
            return;
        };
        let kind = DriverKind::of(driver);
        let changed = DriverKind::of(c.driver) != kind;
        c.driver = driver;
        if changed {
            let limits = *c.pilot.limits();
            if matches!(driver, Driver::StandIn(_)) {
                c.pilot = pilot_for(driver, &self.line, limits);
            }
            c.traffic = traffic_for(driver, &self.line, limits);
            self.note(id, CarChange::Driver(kind));
        }
    }

    /// Gives traffic car `id` an order from the next tick on. Returns false for a car that
    /// is not traffic.
    pub fn order(&mut self, id: EntityId, order: TrafficOrder) -> bool {
        let Some(t) = self
            .cars
            .iter_mut()
            .find(|c| c.id == id)
            .and_then(|c| c.traffic.as_mut())
        else {
            return false;
        };
        t.order(order);
        self.note(id, CarChange::Order(order));
        true
    }

    /// From the next tick on, car `id`'s inputs reach it through `impairment`.
    pub fn impair(&mut self, id: EntityId, impairment: MotorImpairment) {
        if let Some(c) = self.cars.iter_mut().find(|c| c.id == id) {
            c.impaired = Some(Impaired::new(impairment));
            self.note(id, CarChange::Impair(impairment));
        }
    }

    /// From the next tick on, car `id` drives with `aids`. A car's aids are its driver's
    /// choice (the menu's settings); setting the ones it has already notes nothing.
    pub fn set_aids(&mut self, id: EntityId, aids: crate::aids::Aids) {
        if self.car(id).is_none() || self.world.vehicle(id).map(|v| v.aids()) == Some(aids) {
            return;
        }
        self.world.set_aids(id, aids);
        self.note(id, CarChange::Aids(aids));
    }

    /// Schedules inputs for ticks `first..` of a [`Driver::Scheduled`] car; the ones for
    /// ticks already stepped, or more than [`MAX_AHEAD`] ahead, are dropped. Returns the
    /// number kept.
    pub fn schedule(&mut self, id: EntityId, first: Tick, frames: &[InputFrame]) -> usize {
        let now = self.world.tick();
        let Some(car) = self
            .cars
            .iter_mut()
            .find(|c| c.id == id && c.driver == Driver::Scheduled)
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

    /// Car `id`'s person has gone: it pulls over and waits until tick `until`.
    pub fn park(&mut self, id: EntityId, until: Tick) {
        if let Some(car) = self.cars.iter_mut().find(|c| c.id == id) {
            car.driver = Driver::Parked { until };
            car.pending.clear();
            car.pilot.pull_over(true);
            self.note(id, CarChange::Park { until });
        }
    }

    /// A parked car's person is back: it takes scheduled inputs again. Returns whether the
    /// car was parked (it may have left the race already).
    pub fn reclaim(&mut self, id: EntityId) -> bool {
        match self.cars.iter_mut().find(|c| c.id == id) {
            Some(car) if matches!(car.driver, Driver::Parked { .. }) => {
                car.driver = Driver::Scheduled;
                car.pilot.pull_over(false);
                self.note(id, CarChange::Reclaim);
                true
            }
            _ => false,
        }
    }

    /// One tick (see the module's doc).
    pub fn step(&mut self) -> Stepped {
        let tick = self.world.tick();
        self.views.clear();
        self.traffic.clear();
        self.near.clear();
        // Each car is projected onto the line once a tick, after the world steps (`ahead`),
        // and that one projection serves the race rules, the others' traffic and its own
        // autopilot: each would have searched from the same segment for the same point.
        for c in &mut self.cars {
            let view = CarView::of(&self.world, c.id).expect("spawned");
            let near = self
                .line
                .near(view.position, c.last, c.ahead.take().as_ref());
            c.last = near.found;
            self.traffic.push(Traffic::at(&self.line, c.last, &view));
            self.views.push(view);
            self.near.push(near);
        }
        let reaction = self
            .cars
            .iter()
            .filter_map(|c| match c.driver {
                Driver::StandIn(s) => Some(s.reaction as usize),
                _ => None,
            })
            .max();
        if let Some(depth) = reaction {
            self.seen.push_back(self.traffic.clone());
            while self.seen.len() > depth + 1 {
                self.seen.pop_front();
            }
        }
        for (k, ((c, view), near)) in self
            .cars
            .iter_mut()
            .zip(&self.views)
            .zip(&self.near)
            .enumerate()
        {
            let input = match &mut c.driver {
                Driver::Autopilot | Driver::Parked { .. } => {
                    c.pilot.drive_known(view, &self.traffic, Some(near))
                }
                Driver::Traffic(_) => match &mut c.traffic {
                    Some(t) => t.drive(view, k, &self.traffic, Some(near)),
                    None => DriverInput::default(),
                },
                Driver::StandIn(stand_in) => {
                    // The others as they were `reaction` ticks ago (or at the start), itself
                    // left out: its own car it feels at once.
                    let back = (stand_in.reaction as usize).min(self.seen.len() - 1);
                    let seen = &self.seen[self.seen.len() - 1 - back];
                    let others: Vec<Traffic> = seen
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != k)
                        .map(|(_, t)| *t)
                        .collect();
                    c.pilot.drive_known(view, &others, Some(near))
                }
                // Quantized as a frame from a socket is, and logged the same way: a local
                // race replays as a network one does.
                Driver::Controls(controls) => {
                    let frame = InputFrame::from_input(controls.take_tick());
                    self.log.push(tick, c.id.0, frame);
                    frame.to_input()
                }
                Driver::Scheduled => {
                    // Stale entries cannot remain: they were dropped on arrival or are
                    // consumed here in order.
                    while let Some((&t, _)) = c.pending.first_key_value() {
                        if t >= tick {
                            break;
                        }
                        c.pending.pop_first();
                    }
                    // The frame in force is the log's last (the log keeps it once).
                    let fresh = c.pending.remove(&tick);
                    if let Some(frame) = fresh {
                        c.applied = Some(tick);
                        self.log.push(tick, c.id.0, frame);
                    }
                    let input = self.log.held(c.id.0).to_input();
                    // A gear request counts on its own tick only, not while held.
                    DriverInput {
                        shift: if fresh.is_some() { input.shift } else { 0 },
                        ..input
                    }
                }
            };
            let input = match &mut c.impaired {
                Some(i) => i.apply(input),
                None => input,
            };
            self.world.set_input(c.id, self.race.gate(tick, input));
        }
        self.world.step();
        let now = self.world.tick();
        let mut observations: Vec<CarObservation> = self
            .cars
            .iter_mut()
            .filter_map(|c| {
                let autopilot = matches!(c.driver, Driver::Autopilot | Driver::StandIn(_));
                let mut o = observe(&self.world, c.id, autopilot).expect("spawned");
                let ahead = self.line.near(o.position, c.last, None);
                c.ahead = Some(ahead);
                o.near = Some(ahead);
                c.driver.races().then_some(o)
            })
            .collect();
        let mut stepped = Stepped::default();
        // Parked cars whose time is up leave the world and the grid.
        for c in &self.cars {
            if matches!(c.driver, Driver::Parked { until } if now >= until) {
                stepped.removed.push(c.id);
            }
        }
        for &id in &stepped.removed {
            self.world.remove_car(id);
            self.cars.retain(|c| c.id != id);
            observations.retain(|o| o.id != id);
        }
        for event in self.race.update(now, &observations) {
            match event {
                RaceEvent::Reset {
                    car,
                    position,
                    heading,
                } => {
                    let spawn = Spawn::on_slot(&StartSlot { position, heading }, 0.0);
                    if let Some(c) = self.put(car, spawn, position) {
                        c.resets += 1;
                    }
                }
                RaceEvent::WrongWay { car, on } => {
                    if let Some(c) = self.cars.iter_mut().find(|c| c.id == car) {
                        c.wrong_way = on;
                    }
                }
                _ => {}
            }
            stepped.events.push(event);
        }
        stepped
    }
}

/// What the race rules need of car `id` after the world's last step; `autopilot` when an
/// autopilot races it (always trying to move).
pub fn observe(world: &World, id: EntityId, autopilot: bool) -> Option<CarObservation> {
    let frame = world.body_frame(id)?;
    Some(CarObservation {
        id,
        position: world.world_position(id)?,
        velocity: frame.linvel.as_dvec3(),
        up: (frame.rotation * Vec3::Z).as_dvec3(),
        trying: autopilot || world.vehicle(id)?.input.throttle > 0.05,
        grounded: world.grounded(id)?,
        near: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blueprint::builtin_car;
    use crate::track::builtin_track;

    fn grid(drivers: &[Driver]) -> Grid {
        let hatch = builtin_car("hatch").unwrap();
        let entries: Vec<(&Assembly, Driver)> = drivers.iter().map(|&d| (&hatch, d)).collect();
        Grid::new(&builtin_track("ring").unwrap(), 1, &entries).unwrap()
    }

    #[test]
    fn a_parked_car_leaves_the_race_when_its_time_is_up_and_not_before() {
        let mut g = grid(&[Driver::Scheduled, Driver::Scheduled, Driver::Autopilot]);
        let [a, b, _] = [0, 1, 2].map(|k| g.cars()[k].id);
        g.park(a, 10);
        g.park(b, 10);
        assert!(g.reclaim(b), "b comes back in time");
        let mut removed = Vec::new();
        for _ in 0..20 {
            let stepped = g.step();
            if !stepped.removed.is_empty() {
                removed.push((g.tick(), stepped.removed));
            }
        }
        // The step that reaches tick 10 removes it, from the grid and from the world.
        assert_eq!(removed, [(10, vec![a])]);
        assert!(g.car(a).is_none() && g.world().body_frame(a).is_none());
        assert_eq!(g.car(b).unwrap().driver, Driver::Scheduled);
        assert!(!g.reclaim(a), "gone for good");
    }

    #[test]
    fn a_gear_request_in_held_controls_applies_on_one_tick() {
        let up = DriverInput {
            shift: 1,
            ..DriverInput::default()
        };
        let mut g = grid(&[Driver::Controls(up)]);
        let me = g.cars()[0].id;
        let gear = |g: &Grid| g.world().vehicle(me).unwrap().state.gearbox.gear;
        let first = gear(&g);
        let mut gears = Vec::new();
        for _ in 0..4 {
            g.step();
            gears.push(gear(&g));
        }
        // Held every tick, the request would climb a gear a tick.
        assert_eq!(gears, [first + 1; 4]);
    }

    #[test]
    fn scheduled_inputs_outside_the_window_or_for_another_driver_are_dropped() {
        let mut g = grid(&[Driver::Scheduled, Driver::Autopilot]);
        let [me, bot] = [0, 1].map(|k| g.cars()[k].id);
        let frame = InputFrame {
            throttle: 200,
            ..InputFrame::default()
        };
        g.step();
        // Tick 0 is gone; ticks 1 ..= 1 + MAX_AHEAD are taken.
        assert_eq!(g.schedule(me, 0, &[frame; 3]), 2);
        assert_eq!(g.schedule(me, 1 + MAX_AHEAD, &[frame; 2]), 1);
        assert_eq!(g.schedule(bot, 1, &[frame]), 0);
        g.step();
        assert_eq!(g.held(me), frame);
        assert_eq!(g.car(me).unwrap().applied(), Some(1));
        assert_eq!(g.input_log().len(), 1);
    }
}
