//! One run of an experiment: its scene set up on the race loop (the participant, the placed
//! cars and the density traffic), its events fired when their triggers are met, and one
//! [`Sample`] of the participant a tick for the measures. The browser's run, the headless
//! run and the re-run of a replay are all this.

use super::detection::{self, DetectionMeasures, Stimulus};
use super::file::{Action, Condition, Experiment, PlacedCar, Trigger};
use super::measures::{
    EventMeasures, LaneGeometry, RunMeasures, Sample, event_measures, run_measures,
};
use crate::autopilot::place_on;
use crate::blueprint::Assembly;
use crate::ids::EntityId;
use crate::impairment::MotorImpairment;
use crate::input_log::InputLog;
use crate::race::{Driver, Grid, RaceRules};
use crate::random::{gaussian, seeded, uniform};
use crate::replay::{Recorder, Replay, Study, TrackRef};
use crate::tick::{TICK_HZ, Tick};
use crate::track::check::road_height_near;
use crate::track::{StartSlot, Track};
use crate::traffic::{CAR_LENGTH, Idm, TrafficOrder, TrafficSpec};
use crate::world::Spawn;
use glam::DVec3;
use serde::Serialize;

/// Closest two density cars are placed in one lane, m.
const MIN_SPACING: f64 = 25.0;
/// Density traffic starts this far ahead of the participant at least, m.
const CLEAR_AHEAD: f64 = 40.0;

/// A speed sign stands this far right of the participant's lane's edge, m.
const SIGN_OUT: f32 = 1.5;
/// The road's own limit is signed this far past the participant's start, m.
const SIGN_AFTER_START: f64 = 30.0;

/// A speed-limit sign by the road, facing the participant: the road's limit just past the
/// start, and each limit a distance event sets, where it sets it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadSign {
    /// World metres, at the foot of its post.
    pub position: DVec3,
    /// The way the participant drives past it (as [`StartSlot::heading`]).
    pub heading: f32,
    pub kmh: f32,
}

/// An event that has fired.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fired {
    pub event: String,
    pub tick: Tick,
    /// The car it acted on, when it acted on one.
    pub car: Option<u32>,
}

/// Everything a run found, for the results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunResults {
    pub condition: String,
    pub run: RunMeasures,
    pub events: Vec<EventMeasures>,
    /// The detection task's, when the experiment has one.
    pub detection: Option<DetectionMeasures>,
}

/// A run in progress.
pub struct Run {
    experiment: Experiment,
    condition: Condition,
    grid: Grid,
    me: EntityId,
    /// The placed cars' ids, in the file's order.
    placed: Vec<EntityId>,
    lanes: Lanes,
    lane: LaneGeometry,
    fired: Vec<Option<Fired>>,
    /// Metres driven along the line since Go.
    driven: f64,
    last_s: f64,
    limit: f32,
    samples: Vec<Sample>,
    over: bool,
    /// The detection task's stimuli, and the answers given (ticks).
    stimuli: Vec<Stimulus>,
    answers: Vec<Tick>,
    /// The run's replay as it goes, and who the participant is in it ([`Run::record`]).
    recorder: Option<(Recorder, String)>,
    signs: Vec<RoadSign>,
    /// A stand-in answers stimuli by itself, this many ticks after they appear.
    answers_after: Option<Tick>,
}

/// Where the lanes lie.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Lanes {
    /// Centre of the rightmost lane each way, m left of the line in that way.
    right: f32,
    width: f32,
    count: u8,
}

impl Lanes {
    fn of(e: &Experiment) -> Lanes {
        let (w, n) = (e.road.lane_width, e.road.lanes.max(1));
        let right = if e.road.two_way {
            -(n as f32 - 0.5) * w
        } else {
            -(n as f32 - 1.0) * w / 2.0
        };
        Lanes {
            right,
            width: w,
            count: n,
        }
    }

    /// Centre of lane `k` (0 the rightmost), m left of the line driven the race's way.
    fn offset(&self, k: u8) -> f32 {
        self.right + k as f32 * self.width
    }

    fn spec(&self, lane: u8, oncoming: bool, parked: bool, idm: Idm) -> TrafficSpec {
        TrafficSpec {
            right_lane: self.right,
            lanes: self.count,
            lane_width: self.width,
            lane,
            oncoming,
            parked,
            idm,
        }
    }
}

/// The slot `s` m along `track`'s line, `lateral` m left of it, facing along it (or against
/// it, `against`).
fn slot_on(
    track: &Track,
    line: &crate::progress::DriveLine,
    s: f64,
    lateral: f32,
    against: bool,
) -> StartSlot {
    let (p, dir) = line.point_at(s.rem_euclid(line.length()));
    let left = DVec3::new(-dir.y, dir.x, 0.0).normalize_or_zero();
    let mut at = p + left * lateral as f64;
    if let Some(z) = road_height_near(track, at) {
        at.z = z;
    }
    let d = if against { -dir } else { dir };
    StartSlot {
        position: at,
        heading: libm::atan2(-d.x, d.y) as f32,
    }
}

impl Run {
    /// Run `experiment` under condition `condition` (its name), the participant driven by
    /// `driver` (a person's controls, or a stand-in), in `car`, with traffic in
    /// `traffic_car`, on `track`.
    pub fn new(
        experiment: &Experiment,
        condition: &str,
        driver: Driver,
        track: &Track,
        car: &Assembly,
        traffic_car: &Assembly,
    ) -> Result<Run, String> {
        let e = experiment;
        let condition = e
            .condition(condition)
            .ok_or_else(|| {
                let names: Vec<&str> = e.conditions.iter().map(|c| c.name.as_str()).collect();
                format!(
                    "no condition called `{condition}` (there are: {})",
                    names.join(", ")
                )
            })?
            .clone();
        let line = crate::progress::DriveLine::new(track.drive_line.clone());
        let length = line.length();
        let lanes = Lanes::of(e);
        let start = e.participant.start_m;
        let idm = |desired_kmh: f32, headway: f32| Idm {
            desired_speed: desired_kmh.max(5.0) / 3.6,
            time_headway: headway,
            ..Idm::default()
        };
        let sign = |s: f64, kmh: f32| {
            let lateral = lanes.offset(0) - lanes.width / 2.0 - SIGN_OUT;
            let slot = slot_on(track, &line, s, lateral, false);
            RoadSign {
                position: slot.position,
                heading: slot.heading,
                kmh,
            }
        };
        let mut signs = Vec::new();
        if e.road.speed_limit_kmh > 0.0 {
            signs.push(sign(start + SIGN_AFTER_START, e.road.speed_limit_kmh));
        }
        for ev in &e.events {
            if let (Trigger::Distance { m }, Action::SpeedLimit { kmh }) = (&ev.when, &ev.action)
                && *kmh > 0.0
            {
                signs.push(sign(start + m, *kmh));
            }
        }
        let mut entries: Vec<(&Assembly, Driver, StartSlot)> = Vec::new();
        let driver = match driver {
            Driver::StandIn(mut s) => {
                s.lane = lanes.offset(e.participant.lane);
                if e.road.speed_limit_kmh > 0.0 {
                    s.max_speed = e.road.speed_limit_kmh / 3.6;
                }
                Driver::StandIn(s)
            }
            d => d,
        };
        entries.push((
            car,
            driver,
            slot_on(track, &line, start, lanes.offset(e.participant.lane), false),
        ));
        let t = &e.traffic;
        let placed_spec = |c: &PlacedCar| {
            lanes.spec(
                c.lane,
                c.oncoming,
                c.parked,
                idm(
                    c.desired_kmh.unwrap_or(t.desired_kmh),
                    c.headway_s.unwrap_or(t.headway_s),
                ),
            )
        };
        for c in &t.cars {
            let spec = placed_spec(c);
            // A parked car waits a lane's width right of its lane, in its own way.
            let own = spec.lane_offset(c.lane) - if c.parked { lanes.width } else { 0.0 };
            let lateral = if c.oncoming { -own } else { own };
            let slot = slot_on(track, &line, start + c.ahead_m, lateral, c.oncoming);
            entries.push((traffic_car, Driver::Traffic(spec), slot));
        }
        // Density traffic: evenly at random over the span ahead, no two closer than
        // MIN_SPACING in a lane nor to a placed car.
        let mut rng = seeded(t.seed);
        let mut taken: Vec<(f64, f32)> = entries
            .iter()
            .map(|(_, _, slot)| {
                let (s, lat) = place_on(&line, line.project(slot.position), slot.position);
                (s, lat)
            })
            .collect();
        for (oncoming, per_km) in [(false, t.per_km), (true, t.oncoming_per_km)] {
            let n = (per_km as f64 * t.span_m / 1000.0).round() as usize;
            let mut tries = 0;
            let mut made = 0;
            while made < n && tries < 50 * n.max(1) {
                tries += 1;
                let s = start + CLEAR_AHEAD + uniform(&mut rng) * (t.span_m - CLEAR_AHEAD).max(1.0);
                let lane = (uniform(&mut rng) * lanes.count as f64) as u8 % lanes.count;
                let lateral = if oncoming {
                    -lanes.offset(lane)
                } else {
                    lanes.offset(lane)
                };
                let clash = taken.iter().any(|&(ts, tl)| {
                    let d = (ts - s.rem_euclid(length)).rem_euclid(length);
                    d.min(length - d) < MIN_SPACING && (tl - lateral).abs() < lanes.width / 2.0
                });
                let desired = (t.desired_kmh as f64 + t.spread_kmh as f64 * gaussian(&mut rng))
                    .max(20.0) as f32;
                if clash {
                    continue;
                }
                taken.push((s.rem_euclid(length), lateral));
                let spec = lanes.spec(lane, oncoming, false, idm(desired, t.headway_s));
                entries.push((
                    traffic_car,
                    Driver::Traffic(spec),
                    slot_on(track, &line, s, lateral, oncoming),
                ));
                made += 1;
            }
        }
        let rules = RaceRules {
            // A run is not a race: it ends by time or distance, and nobody is put back for
            // standing behind a car that stopped.
            laps: 1000,
            stuck_time: Tick::MAX / 4,
            ..RaceRules::default()
        };
        let mut grid = Grid::with_rules(track, rules, &entries)?;
        let ids: Vec<EntityId> = grid.cars().iter().map(|c| c.id).collect();
        let me = ids[0];
        let placed = ids[1..=t.cars.len()].to_vec();
        let m = condition.motor;
        let impairment = MotorImpairment {
            delay: (m.delay_ms / 1000.0 * TICK_HZ as f32).round() as Tick,
            steering_gain: m.steering_gain,
            steering_noise: m.steering_noise,
            noise_time: m.noise_time_s,
            seed: t.seed ^ 0x005e_ed0f_5eed,
        };
        if impairment
            != (MotorImpairment {
                seed: impairment.seed,
                ..MotorImpairment::default()
            })
        {
            grid.impair(me, impairment);
        }
        let limit = e.road.speed_limit_kmh / 3.6;
        if limit > 0.0 {
            for &id in &ids[1..] {
                grid.order(id, TrafficOrder::Limit { speed: limit });
            }
        }
        let half_car = {
            let v = grid.world().vehicle(me).expect("spawned");
            v.wheels
                .iter()
                .map(|w| w.suspension.mount.x.abs() + w.width / 2.0)
                .fold(0.0, f32::max)
        };
        let last_s = grid.car(me).expect("spawned").place().s;
        let go = grid.race().go();
        let stimuli = e.detection.as_ref().map_or_else(Vec::new, |d| {
            let end = go + (e.duration_s * TICK_HZ as f64) as Tick;
            detection::schedule(d, t.seed, go, end)
        });
        let answers_after = match driver {
            Driver::StandIn(s) => Some(s.reaction),
            _ => None,
        };
        Ok(Run {
            stimuli,
            answers: Vec::new(),
            recorder: None,
            signs,
            answers_after,
            fired: vec![None; e.events.len()],
            experiment: e.clone(),
            condition,
            me,
            placed,
            lane: LaneGeometry {
                half_lane: lanes.width / 2.0,
                half_car,
            },
            lanes,
            driven: 0.0,
            last_s,
            limit,
            samples: Vec::new(),
            over: false,
            grid,
        })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The race loop under the run, for a person's controls.
    pub fn grid_mut(&mut self) -> &mut Grid {
        &mut self.grid
    }

    pub fn experiment(&self) -> &Experiment {
        &self.experiment
    }

    pub fn condition(&self) -> &Condition {
        &self.condition
    }

    /// The participant's car.
    pub fn participant(&self) -> EntityId {
        self.me
    }

    /// The speed signs by the road.
    pub fn signs(&self) -> &[RoadSign] {
        &self.signs
    }

    /// The speed limit now, m/s (0: none).
    pub fn limit(&self) -> f32 {
        self.limit
    }

    /// Metres the participant has driven since the start.
    pub fn driven(&self) -> f64 {
        self.driven
    }

    /// The events fired so far, in the file's order (None: not yet).
    pub fn fired(&self) -> impl Iterator<Item = &Fired> {
        self.fired.iter().flatten()
    }

    /// The run has ended (its time or distance is up).
    pub fn is_over(&self) -> bool {
        self.over
    }

    /// The samples so far, from the start (Go) on.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// Ticks since the start (Go), 0 before it.
    pub fn elapsed(&self) -> Tick {
        self.grid.tick().saturating_sub(self.grid.race().go())
    }

    /// One tick: the events whose triggers are met fire (before the tick, so that what they
    /// do acts on it), the race loop steps, and the participant is sampled. Returns the
    /// events that fired.
    pub fn step(&mut self) -> Vec<Fired> {
        if self.over {
            return Vec::new();
        }
        let fired = self.fire();
        self.stand_in_answers();
        self.grid.step();
        self.sample();
        if let Some((recorder, _)) = &mut self.recorder {
            // Each event on the replay's timeline, about the participant's car.
            for f in &fired {
                recorder.mark(&self.grid, f.tick, self.me, "experiment", &f.event);
            }
            recorder.stepped(&self.grid);
        }
        let e = &self.experiment;
        let time_up = self.elapsed() as f64 >= e.duration_s * TICK_HZ as f64;
        let far = e.distance_m > 0.0 && self.driven >= e.distance_m;
        self.over = time_up || far;
        fired
    }

    fn fire(&mut self) -> Vec<Fired> {
        let tick = self.grid.tick();
        let go = self.grid.race().go();
        let mut out = Vec::new();
        let Some(position) = self.grid.world().world_position(self.me) else {
            return out;
        };
        for k in 0..self.experiment.events.len() {
            if self.fired[k].is_some() {
                continue;
            }
            let event = &self.experiment.events[k];
            let due = tick >= go
                && match event.when {
                    Trigger::Time { s } => (tick - go) as f64 >= s * TICK_HZ as f64,
                    Trigger::Distance { m } => self.driven >= m,
                    Trigger::Position { x, y, radius_m } => {
                        let d = position.truncate() - glam::DVec2::new(x, y);
                        d.length() <= radius_m
                    }
                };
            if !due {
                continue;
            }
            let action = event.action.clone();
            let name = event.name.clone();
            let car = self.act(&action);
            let f = Fired {
                event: name,
                tick,
                car: car.map(|c| c.0),
            };
            self.fired[k] = Some(f.clone());
            out.push(f);
        }
        out
    }

    /// Does `action`; the car it acted on.
    fn act(&mut self, action: &Action) -> Option<EntityId> {
        let named = |run: &Run, name: &str| run.experiment.placed(name).map(|(k, _)| run.placed[k]);
        match action {
            Action::LeadBrakes {
                decel_m_s2,
                to_kmh,
                car,
            } => {
                let id = match car {
                    Some(name) => named(self, name),
                    None => self.lead().map(|(id, _, _)| id),
                }?;
                let order = TrafficOrder::Brake {
                    decel: *decel_m_s2,
                    speed: to_kmh / 3.6,
                };
                self.grid.order(id, order).then_some(id)
            }
            Action::PullOut { car } => {
                let id = named(self, car)?;
                self.grid.order(id, TrafficOrder::Go).then_some(id)
            }
            Action::Obstacle { car, ahead_m, lane } => {
                let id = named(self, car)?;
                let me = self.grid.car(self.me)?.place().s;
                let lane = lane.unwrap_or(self.experiment.participant.lane);
                let line = self.grid.line().clone();
                let (p, dir) = line.point_at((me + ahead_m).rem_euclid(line.length()));
                let left = DVec3::new(-dir.y, dir.x, 0.0).normalize_or_zero();
                let at = p + left * self.lanes.offset(lane) as f64;
                let spawn = Spawn {
                    position: crate::world_space::WorldPosition::from_world(at),
                    heading: libm::atan2(-dir.x, dir.y) as f32,
                    speed: 0.0,
                };
                self.grid.place(id, spawn).then_some(id)
            }
            Action::SpeedLimit { kmh } => {
                self.limit = kmh / 3.6;
                let ids: Vec<EntityId> = self.grid.cars().iter().skip(1).map(|c| c.id).collect();
                for id in ids {
                    self.grid
                        .order(id, TrafficOrder::Limit { speed: self.limit });
                }
                None
            }
        }
    }

    /// The car ahead of the participant in its lane, its way, within the measures' range:
    /// its id, the gap bumper to bumper (m) and its speed (m/s).
    pub fn lead(&self) -> Option<(EntityId, f32, f32)> {
        let line = self.grid.line();
        let length = line.length();
        let world = self.grid.world();
        let me = self.grid.car(self.me)?;
        let my = world.world_position(self.me)?;
        let (s, lateral) = place_on(line, me.place(), my);
        let fwd = world.body_frame(self.me)?.rotation * glam::Vec3::Y;
        let mut best: Option<(EntityId, f32, f32)> = None;
        for c in self.grid.cars().iter().filter(|c| c.id != self.me) {
            let p = world.world_position(c.id)?;
            let (os, ol) = place_on(line, c.place(), p);
            let ahead = (os - s).rem_euclid(length);
            if ahead > super::measures::LEAD_RANGE as f64
                || (ol - lateral).abs() > self.lanes.width / 2.0
            {
                continue;
            }
            let frame = world.body_frame(c.id)?;
            // Its way: moving along the participant's heading (a standing car counts).
            let speed = frame.linvel.dot(fwd);
            if c.traffic().is_some_and(|t| t.spec().oncoming) && speed < -1.0 {
                continue;
            }
            let gap = ahead as f32 - CAR_LENGTH;
            if best.is_none_or(|(_, g, _)| gap < g) {
                best = Some((c.id, gap, speed.max(0.0)));
            }
        }
        best
    }

    /// Samples the participant after the step of tick `grid.tick() - 1`: the sample is
    /// that tick's, as the inputs in it and the events fired before it are.
    fn sample(&mut self) {
        let tick = self.grid.tick().saturating_sub(1);
        let go = self.grid.race().go();
        let world = self.grid.world();
        let (Some(frame), Some(v), Some(me), Some(p)) = (
            world.body_frame(self.me),
            world.vehicle(self.me),
            self.grid.car(self.me),
            world.world_position(self.me),
        ) else {
            return;
        };
        let line = self.grid.line();
        let (s, lateral) = place_on(line, me.place(), p);
        let length = line.length();
        let mut ds = s - self.last_s;
        if ds > length / 2.0 {
            ds -= length;
        } else if ds < -length / 2.0 {
            ds += length;
        }
        self.last_s = s;
        if tick < go {
            return;
        }
        self.driven += ds;
        let (_, dir) = line.point_at(s);
        let left = glam::DVec3::new(-dir.y, dir.x, 0.0)
            .normalize_or_zero()
            .as_vec3();
        let fwd = frame.rotation * glam::Vec3::Y;
        let centre = self.lanes.offset(self.experiment.participant.lane);
        let touching = world
            .cars_touching()
            .iter()
            .any(|&(a, b)| a == self.me || b == self.me);
        let lead = self.lead().map(|(_, gap, speed)| (gap, speed));
        self.samples.push(Sample {
            tick,
            speed: frame.linvel.dot(fwd),
            lateral: lateral - centre,
            lateral_speed: frame.linvel.dot(left),
            steering: v.input.steering,
            throttle: v.input.throttle,
            brake: v.input.brake,
            lead,
            limit: self.limit,
            touching,
        });
    }

    /// Records the run from here on (call it before the first step) as a replay of `track`,
    /// the participant called `participant` and the traffic `traffic 1`, `traffic 2`, ...,
    /// recorded at `recorded_at` (seconds since 1970).
    pub fn record(&mut self, track: TrackRef, participant: &str, recorded_at: u64) {
        let names = self.names(participant);
        let recorder = Recorder::new(&self.grid, track, names, recorded_at);
        self.recorder = Some((recorder, participant.to_string()));
    }

    /// Every car's name in grid order: the participant's `participant`, the traffic's
    /// `traffic 1`, `traffic 2`, ...
    pub fn names(&self, participant: &str) -> Vec<String> {
        self.grid
            .entrants()
            .iter()
            .enumerate()
            .map(|(k, e)| {
                if e.id == self.me {
                    participant.to_string()
                } else {
                    format!("traffic {k}")
                }
            })
            .collect()
    }

    /// The run so far as a replay of experiment `name` (its file's), when it is recorded:
    /// the study it names holds the answers given so far.
    pub fn replay(&self, name: &str) -> Option<Replay> {
        let (recorder, participant) = self.recorder.as_ref()?;
        let mut replay = recorder.replay(&self.grid);
        replay.study = Some(self.study(name, participant));
        Some(replay)
    }

    /// What the run's replay says of it: a run of experiment `name` (its file's) by
    /// `participant`, with the answers given so far.
    pub fn study(&self, name: &str, participant: &str) -> Study {
        Study {
            experiment: name.to_string(),
            experiment_digest: self.experiment.digest(),
            condition: self.condition.name.clone(),
            participant: participant.to_string(),
            answers: self.answers.clone(),
        }
    }

    /// The detection task's stimuli for the whole run.
    pub fn stimuli(&self) -> &[Stimulus] {
        &self.stimuli
    }

    /// The stimulus to show now (from its onset to its end, until answered).
    pub fn stimulus_now(&self) -> Option<&Stimulus> {
        let tick = self.grid.tick();
        let k = self
            .stimuli
            .partition_point(|s| s.onset <= tick)
            .checked_sub(1)?;
        let s = &self.stimuli[k];
        let answered = self.answers.iter().any(|&a| a >= s.onset && a <= tick);
        (tick < s.until && !answered).then_some(s)
    }

    /// The participant answered the detection task (a key, a button) before this tick.
    pub fn answer(&mut self) {
        if self.answers.len() < 4 * detection::MAX_STIMULI {
            self.answers.push(self.grid.tick());
        }
    }

    /// The answers given so far, ticks.
    pub fn answers(&self) -> &[Tick] {
        &self.answers
    }

    /// A stand-in sees a stimulus inside its visual field (the condition's) and answers it
    /// its reaction time later.
    fn stand_in_answers(&mut self) {
        let Some(after) = self.answers_after else {
            return;
        };
        let field = self.condition.visual.field_deg;
        let Some(onset) = self.grid.tick().checked_sub(after) else {
            return;
        };
        // The stimuli are in onset order: the one shown `after` ticks ago, if any.
        let k = self.stimuli.partition_point(|s| s.onset < onset);
        let due = self
            .stimuli
            .get(k)
            .is_some_and(|s| s.onset == onset && (field <= 0.0 || s.eccentricity_deg <= field));
        if due {
            self.answer();
        }
    }

    /// The measures so far: the run's, each fired event's, and the detection task's.
    pub fn results(&self) -> RunResults {
        let go = self.grid.race().go();
        let detection = self.experiment.detection.as_ref().map(|d| {
            let tick = self.grid.tick();
            let shown = &self.stimuli[..self.stimuli.partition_point(|s| s.onset < tick)];
            detection::score(d, shown, &self.answers).1
        });
        RunResults {
            condition: self.condition.name.clone(),
            run: run_measures(&self.samples, self.lane),
            events: self
                .fired()
                .map(|f| event_measures(&f.event, f.tick, go, &self.samples))
                .collect(),
            detection,
        }
    }
}

/// Races a recorded run of `experiment` again from the participant's inputs in `replay`
/// (on `track`, whose file's digest is `track_digest`): the experiment sets the scene and
/// fires its events itself, as it did when it was driven, and every keyframe's state digest
/// and every change to a car (the orders to the traffic, the impairment) must come out as
/// recorded. Returns the measures worked out on the way: the server's own, not the
/// browser's word.
pub fn rerun(
    experiment: &Experiment,
    replay: &Replay,
    track: &Track,
    track_digest: u64,
    car: &Assembly,
    traffic_car: &Assembly,
) -> Result<RunResults, String> {
    let study = replay
        .study
        .as_ref()
        .ok_or("the replay is not a run of an experiment")?;
    if study.experiment_digest != experiment.digest() {
        return Err(format!(
            "the experiment `{}` has changed since this run was driven",
            study.experiment
        ));
    }
    if replay.sim_version != crate::SIM_VERSION {
        return Err(format!(
            "it was raced by simulation version {}; this is version {}",
            replay.sim_version,
            crate::SIM_VERSION
        ));
    }
    if replay.track.name != experiment.track || replay.track.digest != track_digest {
        return Err(format!(
            "it was driven on another `{}` than this experiment's `{}`",
            replay.track.name, experiment.track
        ));
    }
    let first = replay.cars.first().ok_or("the replay has no cars")?;
    let mut run = Run::new(
        experiment,
        &study.condition,
        first.driver.driver(),
        track,
        car,
        traffic_car,
    )?;
    let entrants = run.grid().entrants();
    let same = entrants.len() == replay.cars.len()
        && entrants.iter().zip(&replay.cars).all(|(e, c)| {
            e.id.0 == c.id
                && e.blueprint_digest == c.blueprint_digest
                && e.driver == c.driver
                && e.slot.position.to_array() == c.slot
                && e.slot.heading == c.heading
        });
    if !same || replay.start != run.grid().tick() {
        return Err("its cars are not where this experiment puts them".into());
    }
    let frames = InputLog::from_coded(replay.start, &replay.inputs)?.frames();
    let me = run.participant();
    if let Some(&(_, other, _)) = frames.iter().find(|f| f.1 != me.0) {
        return Err(format!("it has inputs for car {other}, which is traffic"));
    }
    let mut next = 0;
    let mut answered = 0;
    let mut keys = replay.keyframes.iter().peekable();
    while keys.peek().is_some_and(|k| k.tick <= run.grid().tick()) {
        let k = keys.next().expect("peeked");
        if k.tick == run.grid().tick() && k.digest != run.grid().world().state_digest() {
            return Err("the state differs at the start".into());
        }
    }
    while run.grid().tick() < replay.end() {
        if run.is_over() {
            return Err(format!(
                "the run ends at {:.2} s; the replay goes on to {:.2} s",
                crate::tick::seconds(run.grid().tick() - replay.start),
                crate::tick::seconds(replay.end() - replay.start)
            ));
        }
        let tick = run.grid().tick();
        // A person's answers as recorded (in tick order); a stand-in answers by itself.
        while run.answers_after.is_none() && study.answers.get(answered) == Some(&tick) {
            run.answer();
            answered += 1;
        }
        while let Some(&(t, _, frame)) = frames.get(next).filter(|f| f.0 <= tick) {
            if t == tick {
                run.grid_mut().schedule(me, t, &[frame]);
            }
            next += 1;
        }
        run.step();
        let now = run.grid().tick();
        if let Some(k) = keys.next_if(|k| k.tick <= now)
            && (k.tick != now || k.digest != run.grid().world().state_digest())
        {
            return Err(format!(
                "the state differs at {:.2} s",
                crate::tick::seconds(k.tick - replay.start)
            ));
        }
    }
    if run.answers() != study.answers.as_slice() {
        return Err("its detection task answers are not where it says".into());
    }
    if run.grid().changes() != replay.changes.as_slice() {
        return Err(
            "what happened to the cars (orders, impairments) differs from the recording".into(),
        );
    }
    Ok(run.results())
}
