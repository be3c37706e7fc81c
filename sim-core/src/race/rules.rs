//! Race rules over car observations: a synchronized start, lap times, positions, the
//! chequered flag, wrong-way warnings and reset requests.
//!
//! Pure logic with no world in it, so it runs the same on the server and on scripted paths
//! in tests. Each tick the caller filters the drivers' inputs through [`Race::gate`], steps
//! the physics, hands [`Race::update`] what every car is doing and applies the
//! [`RaceEvent::Reset`]s it gets back (`World::reset_car`).
//!
//! The rules where a choice had to be made:
//! - **Start.** Go is at `now + countdown`. Before it, [`Race::gate`] holds the brakes and
//!   the handbrake (throttle and steering pass, so drivers can rev) and nothing is counted,
//!   not even progress: the lap counters first see the cars on the Go tick. The grid lies
//!   behind the line, so the first crossing after Go starts lap 1, which is timed from Go
//!   and so includes the run from the grid (a standing start). A car pushed over the line
//!   during the countdown starts its lap 1 where it stands at Go; with its brakes held that
//!   is at most the length of a shove, so there is no jump-start penalty.
//! - **Finish.** The first car to complete `laps` wins. From then on every other car
//!   finishes the next time it completes a lap (the chequered flag), so lapped cars finish
//!   with fewer laps. Finished cars are classified by laps completed, then by the order they
//!   took the flag: a backmarker that crosses just behind the winner does not beat the
//!   second car on the lead lap. The race is over when every car has finished or
//!   `finish_timeout` after the winner; cars still out are classified behind the finished
//!   ones by laps, then credited distance.
//! - **Wrong way.** On once the car has moved against the line faster than
//!   `wrong_way_speed` for `wrong_way_time`; off as soon as it moves forward along the line
//!   at any speed. The delay is the hysteresis: a car spinning round does not flash it.
//! - **Resets.** A car that is stuck (standing while its driver gives it throttle), upside down, fallen below the line or lost far from
//!   it is put back on the line `reset_back` behind its projection (but not behind the start
//!   of the sector it is in, so it does not have to earn that sector again), facing along
//!   the line. Resets only ever move a car back, so a reset cannot earn progress, let alone
//!   a lap.
//! - **Off the world.** From Go on, in every phase and for every car, finished ones and
//!   those still out once the race is over included, a car that has fallen below the line,
//!   has been off every surface for `airborne_time` (free fall) or is `bounds_margin`
//!   outside the track's bounding box is reset the same way: otherwise a car that left the
//!   mesh after the flag fell for ever. A finished car's lap counter is stopped, so its
//!   reset cannot change its results. Only these three watch finished cars: a car on its
//!   cool-down lap may stand, lie on its roof or wander as it likes.

use std::cmp::Ordering;

use glam::{DVec2, DVec3};

use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::progress::{DriveLine, LapCounter, NearProjection, Projection};
use crate::tick::{TICK_HZ, Tick};

/// Ticks per second, as a tick count.
const HZ: Tick = TICK_HZ as Tick;
/// How many times a reset point is moved back past occupied spots before it is used anyway.
const MAX_BACK_OFFS: usize = 8;
/// How far inside its sector a clamped reset point lies, m, so rounding cannot put it in
/// the sector before.
const SECTOR_MARGIN: f64 = 0.01;

/// The rules of one race.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RaceRules {
    /// Laps to win. Raising it makes the race longer.
    pub laps: u32,
    /// From the race's creation to Go, ticks. Raising it gives players longer on the grid.
    pub countdown: Tick,
    /// After the winner finishes, how long the others have to take the flag, ticks. Raising
    /// it lets slower cars finish instead of being classified as still running. The default
    /// lets a hatch on the ring (a 96 s lap) finish the lap it is on when a 917 wins.
    pub finish_timeout: Tick,
    /// Below this speed a racing car counts as standing, m/s. Raising it resets cars that
    /// are merely crawling.
    pub stuck_speed: f64,
    /// Standing this long gets a car reset, ticks. Raising it gives a driver longer to get
    /// out of trouble alone.
    pub stuck_time: Tick,
    /// Below this world-z component of the body's up axis a car counts as upside down
    /// (0.3 is about 73° of roll or pitch). Raising it resets cars lying on their side.
    pub upside_down_up: f64,
    /// Upside down this long gets a car reset, ticks. Raising it leaves time to roll back.
    pub upside_down_time: Tick,
    /// This far below the line's height at the car's projection, the car has fallen off the
    /// world and is reset at once, m. Raising it tolerates deeper ditches.
    pub fall_depth: f64,
    /// Farther than this from the line a car is lost, m. Raising it allows wider shortcuts
    /// and run-offs.
    pub off_line_distance: f64,
    /// Lost this long gets a car reset, ticks. Raising it gives longer to find the way back.
    pub off_line_time: Tick,
    /// Off every surface this long gets a car reset, ticks: no wheel touching anything and
    /// nothing solid straight below it ([`CarObservation::grounded`] false), which is a car
    /// falling off the world. A car in the air over ground (a crest, a jump, thrown over a
    /// wall onto the apron) is grounded and never counted. The default, 0.5 s, is a free fall
    /// of 1.2 m and 4.9 m/s (g·t), and rides over a tick or two over a seam of the mesh.
    /// Raising it lets a car fall longer and faster before it is put back.
    pub airborne_time: Tick,
    /// This far outside the track's bounding box (every mesh and the line, see
    /// [`Race::with_bounds`]) on any axis, a car is reset at once, m. Nothing is there to
    /// hold it up: the rule is the backstop for a car flung off too fast for free fall to
    /// catch it first. The default, 50 m, is 0.6 s at 300 km/h. Raising it lets a car get
    /// farther away before it is put back.
    pub bounds_margin: f64,
    /// Moving against the line faster than this counts as going the wrong way, m/s. Raising
    /// it ignores slow reversing (out of a wall, say).
    pub wrong_way_speed: f64,
    /// Going the wrong way this long turns the warning on, ticks. Raising it lets a driver
    /// turn round before being told.
    pub wrong_way_time: Tick,
    /// How far behind its projection a car is put back, m. Raising it gives a longer run-up
    /// to the spot that caught it out.
    pub reset_back: f64,
    /// A reset point closer than this to another car moves back along the line by this
    /// much, m. Raising it keeps reset cars farther from the traffic.
    pub reset_clearance: f64,
}

impl Default for RaceRules {
    fn default() -> Self {
        RaceRules {
            laps: 3,
            countdown: 3 * HZ,
            finish_timeout: 120 * HZ,
            stuck_speed: 1.0,
            stuck_time: 5 * HZ,
            upside_down_up: 0.3,
            upside_down_time: 2 * HZ,
            fall_depth: 20.0,
            off_line_distance: 40.0,
            off_line_time: 3 * HZ,
            airborne_time: HZ / 2,
            bounds_margin: 50.0,
            wrong_way_speed: 3.0,
            wrong_way_time: 3 * HZ / 2,
            reset_back: 5.0,
            reset_clearance: 8.0,
        }
    }
}

/// What one car is doing on a tick, after the physics stepped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarObservation {
    pub id: EntityId,
    /// Body position, world m.
    pub position: DVec3,
    /// Body velocity, world m/s.
    pub velocity: DVec3,
    /// The body's up axis in world space (unit).
    pub up: DVec3,
    /// The driver is trying to move: an autopilot racing, or a person giving over 5 %
    /// throttle. Only such a car can be stuck: a person standing idle or a car pulled over
    /// for its absent driver is parked, and resetting it onto the racing line would put it
    /// in everyone's way.
    pub trying: bool,
    /// Some wheel touches the ground, or the fixed world lies straight below the body
    /// within reach ([`crate::world::World::grounded`]): false only while the car is off
    /// every surface, falling off the world.
    pub grounded: bool,
    /// Where `position` projects onto the line, when the caller has followed the car there
    /// already: taken instead of searching again when it was found from where the rules
    /// last saw the car ([`DriveLine::project_near_known`]).
    pub near: Option<NearProjection>,
}

/// [`Race::gate`] for a race whose Go is at tick `go`, without a [`Race`]: what a predicting
/// client applies.
pub fn start_gate(go: Tick, tick: Tick, input: DriverInput) -> DriverInput {
    if tick < go {
        DriverInput {
            brake: 1.0,
            handbrake: 1.0,
            ..input
        }
    } else {
        input
    }
}

/// Where the race stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// On the grid until tick `go`.
    Countdown {
        go: Tick,
    },
    Racing,
    /// Every car is classified; nothing changes any more.
    Over,
}

/// What happened on a tick, in this order within it.
#[derive(Clone, Debug, PartialEq)]
pub enum RaceEvent {
    /// From the first update: the start is at tick `go`.
    Countdown { go: Tick },
    /// The start; timing runs from `tick`.
    Go { tick: Tick },
    /// `car` completed lap number `lap` in `time` ticks; `best` when that beats every lap
    /// it drove before (so always on lap 1).
    Lap {
        car: EntityId,
        lap: u32,
        time: Tick,
        best: bool,
    },
    /// `car` took the flag after `laps` laps, `total` ticks after Go. `place` is final
    /// unless a car counted ahead of it (one with more laps to come) fails to finish, which
    /// moves this one up.
    Finished {
        car: EntityId,
        place: u32,
        laps: u32,
        total: Tick,
    },
    /// The wrong-way warning for `car` turned on or off.
    WrongWay { car: EntityId, on: bool },
    /// Put `car` at `position` (on the drive line) facing `heading` (rad, counter-clockwise
    /// from +y, as `Spawn`), at rest.
    Reset {
        car: EntityId,
        position: DVec3,
        heading: f32,
    },
    /// Every car is classified.
    Over,
}

/// One car's place in the running order.
#[derive(Clone, Debug, PartialEq)]
pub struct Standing {
    pub car: EntityId,
    /// 1 for the leader.
    pub position: u32,
    pub laps: u32,
    /// Credited distance since the car first crossed the line, m.
    pub distance: f64,
    pub finished: bool,
}

/// One car's line in the classification: the one shape of a result, in ticks. `Id` names
/// the car: its entity in the world here, the room's car id on the wire
/// ([`crate::protocol::ServerMessage::Results`]) and in the server's store.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ResultRow<Id = EntityId> {
    pub car: Id,
    /// 1 for the winner.
    pub place: u32,
    /// Took the chequered flag.
    pub finished: bool,
    pub laps: u32,
    /// From Go to the flag, ticks; only for finished cars.
    pub total: Option<Tick>,
    /// Fastest lap, ticks.
    pub best: Option<Tick>,
    /// Every completed lap in order, ticks.
    pub lap_times: Vec<Tick>,
}

impl<Id> ResultRow<Id> {
    /// The same row, its car named by `f`.
    pub fn map_car<J>(self, f: impl FnOnce(Id) -> J) -> ResultRow<J> {
        ResultRow {
            car: f(self.car),
            place: self.place,
            finished: self.finished,
            laps: self.laps,
            total: self.total,
            best: self.best,
            lap_times: self.lap_times,
        }
    }
}

#[derive(Clone, Debug)]
struct Car {
    id: EntityId,
    counter: LapCounter,
    lap_times: Vec<Tick>,
    /// When the current lap began (Go for lap 1).
    lap_start: Tick,
    /// The order it took the flag in (0 for the winner) and its total time.
    finish: Option<(u32, Tick)>,
    slow_since: Option<Tick>,
    upside_down_since: Option<Tick>,
    off_line_since: Option<Tick>,
    backwards_since: Option<Tick>,
    airborne_since: Option<Tick>,
    wrong_way: bool,
    /// Its projection onto the line after the flag, kept here because the lap counter
    /// stops (a finished car's laps and distance must not change).
    after_flag: Option<Projection>,
}

impl Car {
    fn laps(&self) -> u32 {
        self.counter.laps()
    }
}

/// One race: its cars' laps, times, places and warnings.
#[derive(Clone, Debug)]
pub struct Race {
    line: DriveLine,
    rules: RaceRules,
    go: Tick,
    cars: Vec<Car>,
    announced: bool,
    started: bool,
    /// When the winner took the flag.
    won_at: Option<Tick>,
    flagged: u32,
    over: bool,
    /// The track's bounding box (min, max), world m: cars `bounds_margin` outside it are
    /// reset. None (a race made without [`Race::with_bounds`]) skips that rule.
    bounds: Option<(DVec3, DVec3)>,
}

impl Race {
    /// A race on `line` whose countdown starts at `now`, for the cars standing on `grid`
    /// (behind the line's first knot).
    pub fn new(line: DriveLine, rules: RaceRules, now: Tick, grid: &[(EntityId, DVec3)]) -> Race {
        let cars = grid
            .iter()
            .map(|&(id, p)| Car {
                id,
                counter: LapCounter::new(&line, p),
                lap_times: Vec::new(),
                lap_start: now + rules.countdown,
                finish: None,
                slow_since: None,
                upside_down_since: None,
                off_line_since: None,
                backwards_since: None,
                airborne_since: None,
                wrong_way: false,
                after_flag: None,
            })
            .collect();
        Race {
            line,
            rules,
            go: now + rules.countdown,
            cars,
            announced: false,
            started: false,
            won_at: None,
            flagged: 0,
            over: false,
            bounds: None,
        }
    }

    /// The same race on a track whose surfaces span the box from `min` to `max` (world m,
    /// as [`crate::track::Track::bounds`]): a car `bounds_margin` outside it (grown to
    /// take in the line) is reset. Without it that rule is skipped, since the line alone
    /// says nothing of how far its meshes reach (the proving ground's reach 300 m past its
    /// skidpad circle).
    pub fn with_bounds(mut self, min: DVec3, max: DVec3) -> Race {
        let (lo, hi) = self
            .line
            .knots()
            .iter()
            .fold((min, max), |(lo, hi), &k| (lo.min(k), hi.max(k)));
        self.bounds = Some((lo, hi));
        self
    }

    /// The same race bounded by `track`'s surfaces ([`Race::with_bounds`]), when it has any.
    pub fn within(self, track: &crate::track::Track) -> Race {
        match track.bounds() {
            Some((min, max)) => self.with_bounds(min, max),
            None => self,
        }
    }

    pub fn rules(&self) -> &RaceRules {
        &self.rules
    }

    /// The tick of the start (past or to come).
    pub fn go(&self) -> Tick {
        self.go
    }

    pub fn phase(&self) -> Phase {
        if self.over {
            Phase::Over
        } else if self.started {
            Phase::Racing
        } else {
            Phase::Countdown { go: self.go }
        }
    }

    /// The input a car gets on `tick` (the tick about to be stepped): before Go, full brake
    /// and handbrake with the rest as asked, so players can rev but not roll; from Go on,
    /// as asked, finished cars included (they drive their cool-down lap).
    pub fn gate(&self, tick: Tick, input: DriverInput) -> DriverInput {
        start_gate(self.go, tick, input)
    }

    /// Feeds the cars' state after stepping to `tick`; call once per tick. Cars missing from
    /// `cars` are left as they were; unknown ids are ignored.
    pub fn update(&mut self, tick: Tick, cars: &[CarObservation]) -> Vec<RaceEvent> {
        let mut events = Vec::new();
        if !self.announced {
            self.announced = true;
            events.push(RaceEvent::Countdown { go: self.go });
        }
        if tick < self.go {
            return events;
        }
        if self.over {
            // Nothing is counted any more, but the cars still drive about (a server's room,
            // a bot after the flag): keep them on the world.
            let mut occupied: Vec<(EntityId, DVec3)> =
                cars.iter().map(|c| (c.id, c.position)).collect();
            for i in 0..self.cars.len() {
                if let Some(obs) = cars.iter().find(|c| c.id == self.cars[i].id) {
                    self.keep_on_the_world(i, tick, obs, &mut occupied, &mut events);
                }
            }
            return events;
        }
        if !self.started {
            self.started = true;
            events.push(RaceEvent::Go { tick: self.go });
        }
        let seen = |id: EntityId| cars.iter().find(|c| c.id == id);

        // Progress for everyone first, so places on this tick see every crossing.
        let mut crossed = Vec::new();
        for (i, car) in self.cars.iter_mut().enumerate() {
            let Some(obs) = seen(car.id) else { continue };
            if car.finish.is_some()
                || !car
                    .counter
                    .update_known(&self.line, obs.position, obs.near.as_ref())
            {
                continue;
            }
            let time = tick - car.lap_start;
            let best = car.lap_times.iter().all(|&t| time < t);
            car.lap_times.push(time);
            car.lap_start = tick;
            events.push(RaceEvent::Lap {
                car: car.id,
                lap: car.lap_times.len() as u32,
                time,
                best,
            });
            crossed.push(i);
        }
        // Cars crossing on the same tick take the flag farthest past the line first.
        crossed.sort_by(|&a, &b| self.compare_running(a, b));
        for (k, &i) in crossed.iter().enumerate() {
            let laps = self.cars[i].laps();
            if self.won_at.is_none() && laps >= self.rules.laps {
                self.won_at = Some(tick);
            }
            if self.won_at.is_none() {
                continue;
            }
            let place = self.place_on_finishing(i, &crossed[k + 1..]);
            self.cars[i].finish = Some((self.flagged, tick - self.go));
            self.flagged += 1;
            events.push(RaceEvent::Finished {
                car: self.cars[i].id,
                place,
                laps,
                total: tick - self.go,
            });
        }

        // Reset points keep clear of where the other cars are, or are being put this tick.
        let mut occupied: Vec<(EntityId, DVec3)> =
            cars.iter().map(|c| (c.id, c.position)).collect();
        for i in 0..self.cars.len() {
            let Some(obs) = seen(self.cars[i].id) else {
                continue;
            };
            if self.cars[i].finish.is_some() {
                self.keep_on_the_world(i, tick, obs, &mut occupied, &mut events);
            } else {
                self.watch(i, tick, obs, &mut occupied, &mut events);
            }
        }

        let everyone = self.cars.iter().all(|c| c.finish.is_some());
        let timed_out = self
            .won_at
            .is_some_and(|won| tick >= won + self.rules.finish_timeout);
        if everyone || timed_out {
            self.over = true;
            events.push(RaceEvent::Over);
        }
        events
    }

    /// The running order: finished cars by laps then the order they took the flag, then the
    /// rest by laps, then credited distance; ties by id.
    pub fn standings(&self) -> Vec<Standing> {
        self.order()
            .into_iter()
            .enumerate()
            .map(|(k, i)| {
                let car = &self.cars[i];
                Standing {
                    car: car.id,
                    position: k as u32 + 1,
                    laps: car.laps(),
                    distance: car.counter.distance(),
                    finished: car.finish.is_some(),
                }
            })
            .collect()
    }

    /// The classification in the order of [`Race::standings`]; final once the phase is
    /// [`Phase::Over`].
    pub fn results(&self) -> Vec<ResultRow> {
        self.order()
            .into_iter()
            .enumerate()
            .map(|(k, i)| {
                let car = &self.cars[i];
                ResultRow {
                    car: car.id,
                    place: k as u32 + 1,
                    finished: car.finish.is_some(),
                    laps: car.laps(),
                    total: car.finish.map(|(_, total)| total),
                    best: car.lap_times.iter().copied().min(),
                    lap_times: car.lap_times.clone(),
                }
            })
            .collect()
    }

    fn order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.cars.len()).collect();
        order.sort_by(|&a, &b| {
            let (ca, cb) = (&self.cars[a], &self.cars[b]);
            match (ca.finish, cb.finish) {
                (Some((fa, _)), Some((fb, _))) => cb.laps().cmp(&ca.laps()).then(fa.cmp(&fb)),
                (Some(_), None) => Ordering::Less,
                (None, Some(_)) => Ordering::Greater,
                (None, None) => self.compare_running(a, b),
            }
        });
        order
    }

    /// Laps, then credited distance, then id.
    fn compare_running(&self, a: usize, b: usize) -> Ordering {
        let (ca, cb) = (&self.cars[a], &self.cars[b]);
        cb.laps()
            .cmp(&ca.laps())
            .then(cb.counter.distance().total_cmp(&ca.counter.distance()))
            .then(ca.id.cmp(&cb.id))
    }

    /// The place car `i` takes the flag in, given the cars still to take it on this tick
    /// (`later`, already counted with this crossing's lap). Ahead of it: every finished car
    /// with at least its laps (they crossed earlier), and every car still out that will
    /// have more laps when it takes the flag.
    fn place_on_finishing(&self, i: usize, later: &[usize]) -> u32 {
        let laps = self.cars[i].laps();
        let ahead = (0..self.cars.len())
            .filter(|&j| j != i)
            .filter(|&j| {
                let other = &self.cars[j];
                match other.finish {
                    Some(_) => other.laps() >= laps,
                    None if later.contains(&j) => other.laps() > laps,
                    None => other.laps() + 1 > laps,
                }
            })
            .count();
        ahead as u32 + 1
    }

    /// Wrong-way warning and reset requests for racing car `i`.
    fn watch(
        &mut self,
        i: usize,
        tick: Tick,
        obs: &CarObservation,
        occupied: &mut [(EntityId, DVec3)],
        events: &mut Vec<RaceEvent>,
    ) {
        let rules = self.rules;
        let projection = self.cars[i].counter.projection();
        let on_line = self.line.point_at(projection.s);
        let direction = on_line.1;
        let off_the_world = self.off_the_world(i, tick, obs, on_line.0);
        let car = &mut self.cars[i];

        let stuck = held(
            &mut car.slow_since,
            obs.velocity.length() < rules.stuck_speed && obs.trying,
            tick,
        )
        .is_some_and(|t| t >= rules.stuck_time);
        let upside_down = held(
            &mut car.upside_down_since,
            obs.up.z < rules.upside_down_up,
            tick,
        )
        .is_some_and(|t| t >= rules.upside_down_time);
        let lost = held(
            &mut car.off_line_since,
            projection.distance > rules.off_line_distance,
            tick,
        )
        .is_some_and(|t| t >= rules.off_line_time);

        // Speed along the line, on the ground plane (a car falling is not going backwards).
        let along = DVec2::new(direction.x, direction.y)
            .normalize_or_zero()
            .dot(DVec2::new(obs.velocity.x, obs.velocity.y));
        let backwards = held(
            &mut car.backwards_since,
            along < -rules.wrong_way_speed,
            tick,
        );

        if stuck || upside_down || lost || off_the_world {
            self.reset(i, projection.s, occupied, events);
        } else if !car.wrong_way && backwards.is_some_and(|t| t >= rules.wrong_way_time) {
            car.wrong_way = true;
            events.push(RaceEvent::WrongWay {
                car: car.id,
                on: true,
            });
        } else if car.wrong_way && along > 0.0 {
            car.wrong_way = false;
            events.push(RaceEvent::WrongWay {
                car: car.id,
                on: false,
            });
        }
    }

    /// The off-the-world resets for car `i` once its laps no longer count (it has taken the
    /// flag, or the race is over): it is followed along the line from where its counter
    /// stopped.
    fn keep_on_the_world(
        &mut self,
        i: usize,
        tick: Tick,
        obs: &CarObservation,
        occupied: &mut [(EntityId, DVec3)],
        events: &mut Vec<RaceEvent>,
    ) {
        let car = &self.cars[i];
        let last = car.after_flag.unwrap_or_else(|| car.counter.projection());
        let projection = self
            .line
            .project_near_known(obs.position, last, obs.near.as_ref());
        self.cars[i].after_flag = Some(projection);
        let on_line = self.line.point_at(projection.s).0;
        if self.off_the_world(i, tick, obs, on_line) {
            self.reset(i, projection.s, occupied, events);
        }
    }

    /// Whether car `i`, projecting onto the line at `on_line`, has left the world: fallen
    /// `fall_depth` below the line, off every surface for `airborne_time`, or
    /// `bounds_margin` outside the track's box. Counts the airborne time.
    fn off_the_world(
        &mut self,
        i: usize,
        tick: Tick,
        obs: &CarObservation,
        on_line: DVec3,
    ) -> bool {
        let rules = self.rules;
        let fallen = obs.position.z < on_line.z - rules.fall_depth;
        let airborne = held(&mut self.cars[i].airborne_since, !obs.grounded, tick)
            .is_some_and(|t| t >= rules.airborne_time);
        let outside = self.bounds.is_some_and(|(lo, hi)| {
            let margin = DVec3::splat(rules.bounds_margin);
            obs.position.cmplt(lo - margin).any() || obs.position.cmpgt(hi + margin).any()
        });
        fallen || airborne || outside
    }

    /// Puts car `i`, projecting at arc length `s`, back on the line: every clock restarts,
    /// its wrong-way warning goes off, and its spot is marked taken in `occupied`.
    fn reset(
        &mut self,
        i: usize,
        s: f64,
        occupied: &mut [(EntityId, DVec3)],
        events: &mut Vec<RaceEvent>,
    ) {
        let car = &mut self.cars[i];
        car.slow_since = None;
        car.upside_down_since = None;
        car.off_line_since = None;
        car.backwards_since = None;
        car.airborne_since = None;
        let id = car.id;
        if car.wrong_way {
            car.wrong_way = false;
            events.push(RaceEvent::WrongWay { car: id, on: false });
        }
        let (position, heading) = self.reset_point(i, s, occupied);
        if let Some(slot) = occupied.iter_mut().find(|(other, _)| *other == id) {
            slot.1 = position;
        }
        events.push(RaceEvent::Reset {
            car: id,
            position,
            heading,
        });
    }

    /// Where car `i`, projecting at arc length `s`, goes back on the line, and its heading.
    fn reset_point(&self, i: usize, s: f64, occupied: &[(EntityId, DVec3)]) -> (DVec3, f32) {
        let id = self.cars[i].id;
        let sector = self.cars[i].counter.sector_length();
        let sector_start = (s / sector).floor() * sector;
        let mut s = (s - self.rules.reset_back).max(sector_start + SECTOR_MARGIN);
        for _ in 0..MAX_BACK_OFFS {
            let p = self.line.point_at(s).0;
            let free = occupied
                .iter()
                .all(|&(other, q)| other == id || q.distance(p) >= self.rules.reset_clearance);
            if free {
                break;
            }
            s -= self.rules.reset_clearance;
        }
        let (position, direction) = self.line.point_at(s);
        (position, (-direction.x).atan2(direction.y) as f32)
    }
}

/// How long `condition` has held on end of `tick`, restarting the clock when it fails.
fn held(since: &mut Option<Tick>, condition: bool, tick: Tick) -> Option<Tick> {
    if condition {
        Some(tick - *since.get_or_insert(tick))
    } else {
        *since = None;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    const GO: Tick = 360;

    /// A 1200 m loop whose first knot (the start line) is mid-way along its bottom straight:
    /// 200 m east, 200 m north, 400 m west, 200 m south and 200 m east back to the line; 12
    /// sectors of 100 m. The grid is on the last straight, behind the line.
    fn track() -> DriveLine {
        DriveLine::new(vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(200.0, 0.0, 0.0),
            DVec3::new(200.0, 200.0, 0.0),
            DVec3::new(-200.0, 200.0, 0.0),
            DVec3::new(-200.0, 0.0, 0.0),
        ])
    }

    /// A car on rails along the line.
    struct Scripted {
        id: EntityId,
        /// Arc length, m, not wrapped.
        s: f64,
        /// Along the line, m/s; negative backwards.
        speed: f64,
        /// Where it stops (driving forward).
        stop_at: Option<f64>,
        /// Added to its place on the line, m.
        offset: DVec3,
        up: DVec3,
        /// Its driver gives throttle.
        trying: bool,
        /// A wheel or the ground below touches something.
        grounded: bool,
    }

    fn car(id: u32, s: f64, speed: f64) -> Scripted {
        Scripted {
            id: EntityId(id),
            s,
            speed,
            stop_at: None,
            offset: DVec3::ZERO,
            up: DVec3::Z,
            trying: true,
            grounded: true,
        }
    }

    impl Scripted {
        fn observe(&self, line: &DriveLine) -> CarObservation {
            let (p, d) = line.point_at(self.s);
            CarObservation {
                id: self.id,
                position: p + self.offset,
                velocity: d * self.speed,
                up: self.up,
                trying: self.trying,
                grounded: self.grounded,
                near: None,
            }
        }

        fn step(&mut self) {
            self.s += self.speed / TICK_HZ as f64;
            if let Some(stop) = self.stop_at.filter(|&stop| self.s >= stop) {
                self.s = stop;
                self.speed = 0.0;
            }
        }
    }

    /// A race of scripted cars, countdown from tick 0, Go at [`GO`].
    struct Run {
        line: DriveLine,
        race: Race,
        cars: Vec<Scripted>,
        tick: Tick,
        events: Vec<(Tick, RaceEvent)>,
    }

    impl Run {
        fn new(rules: RaceRules, cars: Vec<Scripted>) -> Run {
            assert_eq!(rules.countdown, GO);
            let line = track();
            let grid: Vec<_> = cars
                .iter()
                .map(|c| (c.id, c.observe(&line).position))
                .collect();
            Run {
                race: Race::new(line.clone(), rules, 0, &grid),
                line,
                cars,
                tick: 0,
                events: Vec::new(),
            }
        }

        /// Observes and steps up to and including tick `to`; `script` changes the cars before
        /// each tick is observed. Resets put the car on the line at rest, upright.
        fn until(&mut self, to: Tick, mut script: impl FnMut(Tick, &mut [Scripted])) {
            while self.tick <= to {
                script(self.tick, &mut self.cars);
                let seen: Vec<_> = self.cars.iter().map(|c| c.observe(&self.line)).collect();
                for event in self.race.update(self.tick, &seen) {
                    if let RaceEvent::Reset { car, position, .. } = event {
                        let c = self.cars.iter_mut().find(|c| c.id == car).unwrap();
                        c.s = self.line.project(position).s;
                        (c.speed, c.stop_at, c.offset, c.up) = (0.0, None, DVec3::ZERO, DVec3::Z);
                        c.grounded = true;
                    }
                    self.events.push((self.tick, event));
                }
                // The gate holds every car on the grid until Go.
                if self.tick >= GO {
                    self.cars.iter_mut().for_each(Scripted::step);
                }
                self.tick += 1;
            }
        }

        fn laps(&self, id: u32) -> Vec<(Tick, u32, Tick, bool)> {
            self.events
                .iter()
                .filter_map(|(tick, e)| match *e {
                    RaceEvent::Lap {
                        car,
                        lap,
                        time,
                        best,
                    } if car == EntityId(id) => Some((*tick, lap, time, best)),
                    _ => None,
                })
                .collect()
        }

        fn finishes(&self) -> Vec<(Tick, EntityId, u32, u32, Tick)> {
            self.events
                .iter()
                .filter_map(|(tick, e)| match *e {
                    RaceEvent::Finished {
                        car,
                        place,
                        laps,
                        total,
                    } => Some((*tick, car, place, laps, total)),
                    _ => None,
                })
                .collect()
        }

        fn resets(&self) -> Vec<(Tick, EntityId, DVec3, f32)> {
            self.events
                .iter()
                .filter_map(|(tick, e)| match *e {
                    RaceEvent::Reset {
                        car,
                        position,
                        heading,
                    } => Some((*tick, car, position, heading)),
                    _ => None,
                })
                .collect()
        }

        fn order(&self) -> Vec<u32> {
            self.race.standings().iter().map(|s| s.car.0).collect()
        }
    }

    fn near(a: DVec3, b: DVec3) -> bool {
        a.distance(b) < 1e-9
    }

    #[test]
    fn the_countdown_ends_with_go_at_exactly_now_plus_countdown_and_nothing_counts_before() {
        let mut run = Run::new(
            RaceRules::default(),
            vec![car(1, -10.1, 0.0), car(2, -18.1, 0.0)],
        );
        // Car 1 is shoved 10 cm a tick, over the line and on, while the brakes are held.
        run.until(GO - 1, |t, cars| cars[0].s = -10.1 + t as f64 * 0.1);
        assert_eq!(run.events, [(0, RaceEvent::Countdown { go: GO })]);
        assert_eq!(run.race.phase(), Phase::Countdown { go: GO });
        assert!(
            run.race
                .standings()
                .iter()
                .all(|s| s.laps == 0 && s.distance == 0.0)
        );

        run.until(GO, |_, _| {});
        assert_eq!(run.events[1..], [(GO, RaceEvent::Go { tick: GO })]);
        assert_eq!(run.race.phase(), Phase::Racing);
    }

    #[test]
    fn the_gate_holds_the_brakes_but_lets_players_rev_until_go() {
        let race = Race::new(track(), RaceRules::default(), 100, &[]);
        let asked = DriverInput {
            steering: 0.5,
            throttle: 1.0,
            ..DriverInput::default()
        };
        let held = DriverInput {
            brake: 1.0,
            handbrake: 1.0,
            ..asked
        };
        assert_eq!(race.gate(100 + GO - 1, asked), held);
        assert_eq!(race.gate(100 + GO, asked), asked);
    }

    /// Car 1 at 20 m/s from 10.1 m behind the line; car 2 at 24 m/s from 18.1 m behind.
    fn two_car_race() -> Run {
        Run::new(
            RaceRules::default(),
            vec![car(1, -10.1, 20.0), car(2, -18.1, 24.0)],
        )
    }

    #[test]
    fn three_laps_at_known_speeds_give_exact_lap_times_order_and_best_laps() {
        let mut run = two_car_race();
        run.until(30_000, |_, _| {});
        // Car 1 covers 1/6 m a tick: lap 1 is 1210.1 m, done after ⌈7260.6⌉ ticks; laps 2
        // and 3 end at ⌈14460.6⌉ and ⌈21660.6⌉ (1200 m, 7200 ticks each, no new best).
        assert_eq!(
            run.laps(1),
            [
                (GO + 7261, 1, 7261, true),
                (GO + 14461, 2, 7200, true),
                (GO + 21661, 3, 7200, false)
            ]
        );
        // Car 2 covers 0.2 m a tick: 1218.1 m is ⌈6090.5⌉ ticks, then 6000 a lap.
        assert_eq!(
            run.laps(2),
            [
                (GO + 6091, 1, 6091, true),
                (GO + 12091, 2, 6000, true),
                (GO + 18091, 3, 6000, false)
            ]
        );
        assert_eq!(
            run.finishes(),
            [
                (GO + 18091, EntityId(2), 1, 3, 18091),
                (GO + 21661, EntityId(1), 2, 3, 21661)
            ]
        );
        assert_eq!(run.events.last(), Some(&(GO + 21661, RaceEvent::Over)));
        assert_eq!(run.race.phase(), Phase::Over);
        assert_eq!(
            run.race.results(),
            [
                ResultRow {
                    car: EntityId(2),
                    place: 1,
                    finished: true,
                    laps: 3,
                    total: Some(18091),
                    best: Some(6000),
                    lap_times: vec![6091, 6000, 6000],
                },
                ResultRow {
                    car: EntityId(1),
                    place: 2,
                    finished: true,
                    laps: 3,
                    total: Some(21661),
                    best: Some(7200),
                    lap_times: vec![7261, 7200, 7200],
                }
            ]
        );
    }

    #[test]
    fn positions_swap_when_the_faster_car_overtakes() {
        let mut run = two_car_race();
        // Both over the line (car 1 after 61 ticks, car 2 after 91): 6.57 m against 1.9 m.
        run.until(GO + 100, |_, _| {});
        assert_eq!(run.order(), [1, 2]);
        let standings = run.race.standings();
        assert!((standings[0].distance - (-10.1 + 100.0 / 6.0)).abs() < 1e-9);
        assert!((standings[1].distance - 1.9).abs() < 1e-9);
        // Car 2 gains 1/30 m a tick on 8 m: level after 240 ticks, ahead after.
        run.until(GO + 300, |_, _| {});
        assert_eq!(run.order(), [2, 1]);
        assert_eq!(run.race.standings()[0].position, 1);
    }

    #[test]
    fn a_lapped_car_finishes_at_the_next_crossing_after_the_winner_but_behind_the_lead_lap() {
        let rules = RaceRules {
            laps: 2,
            ..RaceRules::default()
        };
        // 1 wins at 30 m/s (lap 2 after ⌈9640.4⌉ ticks). 3 at 15 m/s completes its first
        // lap after ⌈9744.8⌉, just behind the winner: its flag, one lap down. 2 at 20 m/s
        // completes lap 2 after ⌈14556.6⌉ and is second.
        let mut run = Run::new(
            rules,
            vec![
                car(1, -10.1, 30.0),
                car(2, -26.1, 20.0),
                car(3, -18.1, 15.0),
            ],
        );
        run.until(20_000, |_, _| {});
        assert_eq!(
            run.finishes(),
            [
                (GO + 9641, EntityId(1), 1, 2, 9641),
                (GO + 9745, EntityId(3), 3, 1, 9745),
                (GO + 14557, EntityId(2), 2, 2, 14557)
            ]
        );
        let results = run.race.results();
        let rows: Vec<_> = results
            .iter()
            .map(|r| (r.car.0, r.place, r.finished, r.laps))
            .collect();
        assert_eq!(rows, [(1, 1, true, 2), (2, 2, true, 2), (3, 3, true, 1)]);
        assert_eq!(run.events.last(), Some(&(GO + 14557, RaceEvent::Over)));
    }

    #[test]
    fn the_timeout_after_the_winner_classifies_a_car_still_out_as_not_finished() {
        let rules = RaceRules {
            laps: 1,
            finish_timeout: 600,
            ..RaceRules::default()
        };
        let mut run = Run::new(rules, vec![car(1, -10.1, 30.0), car(2, -18.1, 10.0)]);
        run.until(10_000, |_, _| {});
        // The winner's lap is ⌈4840.4⌉ ticks; the race ends 600 ticks later.
        assert_eq!(run.finishes(), [(GO + 4841, EntityId(1), 1, 1, 4841)]);
        let over: Vec<_> = run
            .events
            .iter()
            .filter(|(_, e)| *e == RaceEvent::Over)
            .collect();
        assert_eq!(over, [&(GO + 4841 + 600, RaceEvent::Over)]);
        assert_eq!(
            run.race.results()[1],
            ResultRow {
                car: EntityId(2),
                place: 2,
                finished: false,
                laps: 0,
                total: None,
                best: None,
                lap_times: vec![],
            }
        );
    }

    #[test]
    fn wrong_way_turns_on_after_the_delay_backwards_and_off_going_forward_again() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, -10.0)]);
        run.until(GO + 400, |t, cars| {
            if t == GO + 300 {
                cars[0].speed = 10.0;
            }
        });
        let warnings: Vec<_> = run
            .events
            .iter()
            .filter(|(_, e)| matches!(e, RaceEvent::WrongWay { .. }))
            .cloned()
            .collect();
        assert_eq!(
            warnings,
            [
                (
                    GO + 180,
                    RaceEvent::WrongWay {
                        car: EntityId(1),
                        on: true
                    }
                ),
                (
                    GO + 300,
                    RaceEvent::WrongWay {
                        car: EntityId(1),
                        on: false
                    }
                )
            ]
        );
    }

    #[test]
    fn a_car_standing_still_is_reset_on_the_line_once_per_stuck_time() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        // It stops at 150 m: standing from ⌈960.6⌉ ticks after Go.
        run.cars[0].stop_at = Some(150.0);
        run.until(GO + 961 + 600 + 1 + 600, |_, _| {});
        // 5 m back, facing east; standing on where it was put, again 600 ticks after the
        // first tick it is seen there.
        let resets = run.resets();
        assert_eq!(resets.len(), 2, "{resets:?}");
        assert_eq!((resets[0].0, resets[0].1), (GO + 961 + 600, EntityId(1)));
        assert!(near(resets[0].2, DVec3::new(145.0, 0.0, 0.0)));
        assert_eq!(resets[0].3, -FRAC_PI_2);
        assert_eq!(resets[1].0, GO + 961 + 600 + 1 + 600);
        assert!(near(resets[1].2, DVec3::new(140.0, 0.0, 0.0)));
    }

    #[test]
    fn a_car_standing_idle_is_parked_not_stuck() {
        // Its driver gives no throttle (a player yet to start, a car pulled over): it stands
        // where it is for a minute, and is never put on the racing line.
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 0.0)]);
        run.cars[0].trying = false;
        run.until(GO + 60 * TICK_HZ as u64, |_, _| {});
        assert_eq!(run.resets(), []);
    }

    #[test]
    fn an_upside_down_car_is_reset_once_after_upside_down_time() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        // Flipped and stopped 640 ticks after Go, 96.57 m along: reset 240 ticks later, and
        // not again for being stuck (that clock restarted too).
        run.until(GO + 640 + 240 + 600, |t, cars| {
            if t == GO + 640 {
                (cars[0].speed, cars[0].up) = (0.0, -DVec3::Z);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 640 + 240);
        assert!(
            resets[0]
                .2
                .abs_diff_eq(DVec3::new(-10.1 + 640.0 / 6.0 - 5.0, 0.0, 0.0), 1e-9)
        );
    }

    #[test]
    fn a_car_fallen_below_the_track_is_reset_at_once() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        run.until(GO + 700, |t, cars| {
            if t == GO + 640 {
                cars[0].offset = DVec3::new(0.0, 0.0, -25.0);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 640);
        assert!(
            resets[0]
                .2
                .abs_diff_eq(DVec3::new(-10.1 + 640.0 / 6.0 - 5.0, 0.0, 0.0), 1e-9)
        );
    }

    #[test]
    fn a_car_lost_far_from_the_line_is_reset_after_off_line_time() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        // 50 m south of the first straight, still driving, from 640 ticks after Go.
        run.until(GO + 640 + 360, |t, cars| {
            if t == GO + 640 {
                cars[0].offset = DVec3::new(0.0, -50.0, 0.0);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 640 + 360);
        assert!(
            resets[0]
                .2
                .abs_diff_eq(DVec3::new(-10.1 + 1000.0 / 6.0 - 5.0, 0.0, 0.0), 1e-9)
        );
    }

    #[test]
    fn the_reset_point_moves_back_past_other_cars() {
        // Both stand still from Go, 4 m apart, and are reset on the same tick. 1's spot
        // (145 m) is 1 m from 2, so it goes 8 m back to 137; 2's spot (141 m) is 4 m from
        // where 1 now is, and so is 133: it goes to 125.
        let mut run = Run::new(
            RaceRules::default(),
            vec![car(1, 150.0, 0.0), car(2, 146.0, 0.0)],
        );
        run.until(GO + 600, |_, _| {});
        let resets = run.resets();
        assert_eq!(resets.len(), 2, "{resets:?}");
        assert_eq!((resets[0].0, resets[0].1), (GO + 600, EntityId(1)));
        assert!(near(resets[0].2, DVec3::new(137.0, 0.0, 0.0)));
        assert_eq!((resets[1].0, resets[1].1), (GO + 600, EntityId(2)));
        assert!(near(resets[1].2, DVec3::new(125.0, 0.0, 0.0)));
    }

    #[test]
    fn a_reset_behind_the_line_just_crossed_does_not_earn_a_lap() {
        let rules = RaceRules {
            stuck_time: 1_000_000,
            ..RaceRules::default()
        };
        // Car 2 stands just behind the line. Car 1 completes lap 1 (⌈7260.6⌉ ticks), stops
        // 3 m past the line and falls through it: its spot (the sector's start) is 1 m from
        // car 2 and so is the next, 8 m back: it is put 15.99 m behind the line.
        let mut run = Run::new(rules, vec![car(1, -10.1, 20.0), car(2, -1.0, 0.0)]);
        run.cars[0].stop_at = Some(1203.0);
        let fell = GO + 7280;
        run.until(fell, |t, cars| {
            if t == fell {
                cars[0].offset = DVec3::new(0.0, 0.0, -25.0);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert!(near(resets[0].2, DVec3::new(-15.99, 0.0, 0.0)));

        // Driving on from there: over the line after 96 ticks, which is no lap, and on
        // round: 1215.99 m is ⌈7295.94⌉ ticks.
        run.until(fell + 1 + 100, |t, cars| {
            if t == fell + 1 {
                cars[0].speed = 20.0;
            }
        });
        let standings = run.race.standings();
        assert_eq!(standings[0].laps, 1);
        assert!(
            (standings[0].distance - (1200.0 - 15.99 + 100.0 / 6.0)).abs() < 1e-6,
            "credited once: {}",
            standings[0].distance
        );
        run.until(fell + 1 + 7296, |_, _| {});
        assert_eq!(
            run.laps(1),
            [
                (GO + 7261, 1, 7261, true),
                (fell + 1 + 7296, 2, 7316, false)
            ]
        );
    }

    /// One lap: car 1 at 20 m/s finishes after ⌈7260.6⌉ ticks and wins; car 2 at 10 m/s is
    /// still out, so the race goes on.
    fn one_lap_won_by_car_1() -> Run {
        let rules = RaceRules {
            laps: 1,
            ..RaceRules::default()
        };
        let mut run = Run::new(rules, vec![car(1, -10.1, 20.0), car(2, -18.1, 10.0)]);
        run.until(GO + 7261, |_, _| {});
        assert_eq!(run.finishes(), [(GO + 7261, EntityId(1), 1, 1, 7261)]);
        run
    }

    #[test]
    fn a_finished_car_off_every_surface_is_put_back_after_airborne_time_and_keeps_its_results() {
        let mut run = one_lap_won_by_car_1();
        let first = |run: &Run| {
            (
                run.race.results()[0].clone(),
                run.race.standings()[0].clone(),
            )
        };
        let before = first(&run);
        // Off the edge of the mesh 39 ticks after the flag, still rolling along: its first
        // tick in the air is 0, so the 60th after it (0.5 s, 4.9 m/s of free fall) resets.
        let left = GO + 7300;
        run.until(left + 100, |t, cars| {
            if t == left {
                cars[0].grounded = false;
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!((resets[0].0, resets[0].1), (left + 60, EntityId(1)));
        // 7360 ticks at 1/6 m is 16.57 m into lap 2: put 5 m back.
        assert!(
            resets[0].2.abs_diff_eq(
                DVec3::new(-10.1 + 7360.0 / 6.0 - 1200.0 - 5.0, 0.0, 0.0),
                1e-9
            ),
            "{resets:?}"
        );
        // Its laps, times, place and credited distance are as they were at the flag.
        assert_eq!(first(&run), before);
    }

    #[test]
    fn a_car_in_the_air_for_less_than_airborne_time_is_left_alone() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        // 60 ticks off every surface (clocks 0 to 59) and down again: no reset. Then off for
        // good from GO + 900: reset when the clock reaches 60.
        run.until(GO + 1000, |t, cars| {
            if t == GO + 640 || t == GO + 900 {
                cars[0].grounded = false;
            }
            if t == GO + 700 {
                cars[0].grounded = true;
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 960);
    }

    #[test]
    fn a_finished_car_that_falls_below_the_line_is_reset_at_once() {
        let mut run = one_lap_won_by_car_1();
        run.until(GO + 7400, |t, cars| {
            if t == GO + 7300 {
                cars[0].offset = DVec3::new(0.0, 0.0, -25.0);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!((resets[0].0, resets[0].1), (GO + 7300, EntityId(1)));
    }

    #[test]
    fn a_finished_car_may_stand_lie_on_its_roof_or_wander_without_a_reset() {
        // Its cool-down lap is its own: only leaving the world gets it put back.
        let mut run = one_lap_won_by_car_1();
        run.until(GO + 7300 + 1200, |t, cars| {
            if t == GO + 7300 {
                (cars[0].speed, cars[0].up) = (0.0, -DVec3::Z);
                cars[0].offset = DVec3::new(0.0, -60.0, 0.0);
            }
        });
        assert_eq!(run.resets(), []);
    }

    #[test]
    fn once_the_race_is_over_a_car_that_falls_off_the_world_is_still_put_back() {
        let rules = RaceRules {
            laps: 1,
            ..RaceRules::default()
        };
        let mut run = Run::new(rules, vec![car(1, -10.1, 20.0)]);
        run.until(GO + 7300, |_, _| {});
        assert_eq!(run.race.phase(), Phase::Over);
        run.until(GO + 7400, |t, cars| {
            if t == GO + 7320 {
                cars[0].grounded = false;
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 7320 + 60);
        assert_eq!(run.race.results()[0].lap_times, [7261]);
    }

    #[test]
    fn a_car_far_outside_the_tracks_bounds_is_reset_at_once() {
        let mut run = Run::new(RaceRules::default(), vec![car(1, -10.1, 20.0)]);
        // The meshes reach 30 m beyond the line's box on every side: a car counts as far
        // outside from 30 + 50 m south of the first straight.
        run.race = run.race.clone().with_bounds(
            DVec3::new(-230.0, -30.0, -30.0),
            DVec3::new(230.0, 230.0, 30.0),
        );
        run.until(GO + 700, |t, cars| {
            if t == GO + 640 {
                cars[0].offset = DVec3::new(0.0, -79.0, 0.0);
            }
            if t == GO + 650 {
                cars[0].offset = DVec3::new(0.0, -81.0, 0.0);
            }
        });
        let resets = run.resets();
        assert_eq!(resets.len(), 1, "{resets:?}");
        assert_eq!(resets[0].0, GO + 650);
    }
}
