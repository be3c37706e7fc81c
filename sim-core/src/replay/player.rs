//! Racing a replay again: the grid set up as the file says, each recorded input scheduled
//! on its tick and each change made before its tick, every keyframe's digest checked on the
//! way ([`Replayer`]); all of it to the end, and the results, is [`verify`].
//!
//! Seeking is exact: while it races forward the replayer keeps a copy of the whole race at
//! every keyframe (a [`Grid`] clone steps on as the original would), and a seek starts from
//! the nearest one before the tick and races on from there.

use super::file::{KEYFRAME_EVERY, KeyCar, Keyframe, Replay, ReplayError};
use super::recorder::{keyframe, results};
use crate::blueprint::{Assembly, builtin_car};
use crate::ids::EntityId;
use crate::input_log::InputLog;
use crate::protocol::InputFrame;
use crate::race::{CarChange, Grid};
use crate::tick::{Tick, seconds};
use crate::track::Track;
use crate::world::Spawn;
use crate::world_space::WorldPosition;
use glam::{IVec3, Vec3};
use std::sync::Arc;

/// What a whole re-simulation found: everything matched.
#[derive(Clone, Debug, PartialEq)]
pub struct Verified {
    /// Ticks raced.
    pub ticks: Tick,
    /// Keyframe digests checked (the end's included).
    pub keyframes: usize,
}

/// Races `replay` again from its inputs on `track` (whose file's digest is
/// `track_digest`) with `cars` (in grid order, see [`builtin_cars`]), and checks every
/// keyframe and the results. The first difference is the error.
pub fn verify(
    replay: &Replay,
    track: &Track,
    track_digest: u64,
    cars: &[Assembly],
) -> Result<Verified, ReplayError> {
    let mut player = Replayer::new(Arc::new(replay.clone()), track, track_digest, cars)?;
    player.keep_checkpoints(false);
    while !player.is_over() {
        player.step()?;
    }
    let got = results(player.grid());
    if got != replay.results {
        let first = replay
            .results
            .iter()
            .zip(&got)
            .find(|(a, b)| a != b)
            .map(|(a, b)| format!("recorded {a:?}, raced again {b:?}"))
            .unwrap_or_else(|| {
                format!(
                    "{} rows recorded, {} raced again",
                    replay.results.len(),
                    got.len()
                )
            });
        return Err(ReplayError::Differs {
            tick: player.tick(),
            matched: Some(player.tick()),
            detail: format!("the results differ: {first}"),
        });
    }
    Ok(Verified {
        ticks: player.tick() - replay.start,
        keyframes: replay.keyframes.len(),
    })
}

/// The built-in blueprint of each car of `replay`, in grid order; a car not built in, or
/// not the same as it was, is named.
pub fn builtin_cars(replay: &Replay) -> Result<Vec<Assembly>, ReplayError> {
    replay
        .cars
        .iter()
        .enumerate()
        .map(|(k, car)| {
            builtin_car(&car.blueprint)
                .map_err(|e| ReplayError::Car(format!("car {} ({}): {e}", k + 1, car.name)))
        })
        .collect()
}

/// The race at one tick and how far through the replay it is.
#[derive(Clone)]
struct Run {
    grid: Grid,
    frame: usize,
    change: usize,
    key: usize,
}

/// A replay raced again tick by tick, with exact seeking.
pub struct Replayer {
    replay: Arc<Replay>,
    /// Every recorded input as (tick, car id, frame), in tick order.
    frames: Vec<(Tick, u32, InputFrame)>,
    run: Run,
    /// Copies of the race at keyframes reached, in tick order (the start's first).
    checkpoints: Vec<Run>,
    keep: bool,
}

impl Replayer {
    /// The replay's grid set up on `track` with `cars` (see [`verify`]), before its first
    /// tick. Refuses a replay of another simulation version, another track, other cars, or
    /// one whose inputs do not decode.
    pub fn new(
        replay: Arc<Replay>,
        track: &Track,
        track_digest: u64,
        cars: &[Assembly],
    ) -> Result<Replayer, ReplayError> {
        if replay.sim_version != crate::SIM_VERSION {
            return Err(ReplayError::SimVersion {
                found: replay.sim_version,
            });
        }
        if track_digest != replay.track.digest {
            return Err(ReplayError::Track(format!(
                "it was raced on a `{}` whose file's digest is {:016x}; this one's is {:016x}",
                replay.track.name, replay.track.digest, track_digest
            )));
        }
        if cars.len() != replay.cars.len() {
            return Err(ReplayError::Car(format!(
                "{} on its grid, {} given",
                replay.cars.len(),
                cars.len()
            )));
        }
        for (k, (car, assembly)) in replay.cars.iter().zip(cars).enumerate() {
            if assembly.digest() != car.blueprint_digest {
                return Err(ReplayError::Car(format!(
                    "car {} ({}) was a `{}` other than this build's (its blueprint changed)",
                    k + 1,
                    car.name,
                    car.blueprint
                )));
            }
        }
        let entries: Vec<_> = replay
            .cars
            .iter()
            .zip(cars)
            .map(|(c, a)| (a, c.driver.driver(), c.start_slot()))
            .collect();
        let grid = Grid::with_rules(track, replay.rules, &entries).map_err(ReplayError::Track)?;
        let corrupt = |why: String| ReplayError::Corrupt(why);
        if grid.tick() != replay.start {
            return Err(corrupt(format!(
                "it starts at tick {}; a race starts at {}",
                replay.start,
                grid.tick()
            )));
        }
        if let Some((c, e)) = replay
            .cars
            .iter()
            .zip(grid.entrants())
            .find(|(c, e)| c.id != e.id.0)
        {
            return Err(corrupt(format!(
                "its car {} has id {}; set up again it has {}",
                c.name, c.id, e.id.0
            )));
        }
        let frames = InputLog::from_coded(replay.start, &replay.inputs)
            .map_err(corrupt)?
            .frames();
        let mut player = Replayer {
            replay,
            frames,
            run: Run {
                grid,
                frame: 0,
                change: 0,
                key: 0,
            },
            checkpoints: Vec::new(),
            keep: true,
        };
        player.check_keyframe()?;
        Ok(player)
    }

    /// Whether copies of the race are kept at keyframes for seeking (on by default; a
    /// single pass, as [`verify`], needs none).
    pub fn keep_checkpoints(&mut self, keep: bool) {
        self.keep = keep;
        if !keep {
            self.checkpoints.clear();
        }
    }

    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    pub fn grid(&self) -> &Grid {
        &self.run.grid
    }

    pub fn tick(&self) -> Tick {
        self.run.grid.tick()
    }

    /// True at the last recorded tick.
    pub fn is_over(&self) -> bool {
        self.tick() >= self.replay.end()
    }

    /// One tick, checked against the keyframe recorded at it, if any. Past the end it does
    /// nothing.
    pub fn step(&mut self) -> Result<(), ReplayError> {
        if self.is_over() {
            return Ok(());
        }
        let run = &mut self.run;
        let tick = run.grid.tick();
        let changes = &self.replay.changes;
        while let Some(c) = changes.get(run.change).filter(|c| c.tick <= tick) {
            apply(&mut run.grid, EntityId(c.car), c.change);
            run.change += 1;
        }
        while let Some(&(t, car, frame)) = self.frames.get(run.frame).filter(|f| f.0 <= tick) {
            if t == tick {
                run.grid.schedule(EntityId(car), t, &[frame]);
            }
            run.frame += 1;
        }
        run.grid.step();
        self.check_keyframe()
    }

    /// Races to `tick` (at most the end): from the latest checkpoint at or before it when
    /// that is nearer than the race as it stands, else on from here.
    pub fn seek(&mut self, tick: Tick) -> Result<(), ReplayError> {
        let target = tick.clamp(self.replay.start, self.replay.end());
        let here = self.tick();
        let from = self
            .checkpoints
            .iter()
            .rev()
            .find(|c| c.grid.tick() <= target)
            .filter(|c| here > target || c.grid.tick() > here);
        if let Some(c) = from {
            self.run = c.clone();
        }
        while self.tick() < target {
            self.step()?;
        }
        Ok(())
    }

    /// Ticks of the checkpoints kept so far.
    pub fn checkpoints(&self) -> Vec<Tick> {
        self.checkpoints.iter().map(|c| c.grid.tick()).collect()
    }

    /// Checks the keyframe recorded at this tick, if there is one, and keeps a checkpoint
    /// there.
    fn check_keyframe(&mut self) -> Result<(), ReplayError> {
        let tick = self.tick();
        let keys = &self.replay.keyframes;
        while keys.get(self.run.key).is_some_and(|k| k.tick < tick) {
            self.run.key += 1;
        }
        let Some(recorded) = keys.get(self.run.key).filter(|k| k.tick == tick) else {
            return Ok(());
        };
        let now = keyframe(&self.run.grid);
        if now.digest != recorded.digest {
            let matched = self.run.key.checked_sub(1).map(|k| keys[k].tick);
            return Err(ReplayError::Differs {
                tick,
                matched,
                detail: self.describe(recorded, &now),
            });
        }
        self.run.key += 1;
        if self.keep
            && (tick - self.replay.start).is_multiple_of(KEYFRAME_EVERY)
            && self.checkpoints.last().is_none_or(|c| c.grid.tick() < tick)
        {
            self.checkpoints.push(self.run.clone());
        }
        Ok(())
    }

    /// What differs between a recorded keyframe and the race's state at its tick.
    fn describe(&self, recorded: &Keyframe, now: &Keyframe) -> String {
        let name = |k: u32| {
            let c = &self.replay.cars[k as usize];
            format!("car {} ({}, {})", k + 1, c.name, c.blueprint)
        };
        let at = |cars: &[KeyCar], k: u32| cars.iter().find(|c| c.car == k).map(|c| c.snapshot());
        let mut worst: Option<(f64, u32)> = None;
        for c in &recorded.cars {
            match at(&now.cars, c.car) {
                None => return format!("{} is no longer racing", name(c.car)),
                Some(s) => {
                    let d = (s.position().to_world() - c.snapshot().position().to_world()).length();
                    if worst.is_none_or(|(w, _)| d > w) {
                        worst = Some((d, c.car));
                    }
                }
            }
        }
        if let Some(c) = now
            .cars
            .iter()
            .find(|c| at(&recorded.cars, c.car).is_none())
        {
            return format!("{} is still racing, but had left", name(c.car));
        }
        match worst {
            Some((d, k)) if d > 0.0 => format!(
                "the state digest differs at {:.2} s; {} is furthest from its recorded place, {d:.3} m",
                seconds(recorded.tick),
                name(k)
            ),
            _ => format!(
                "the state digest differs at {:.2} s, every car within a snapshot's step of its recorded place",
                seconds(recorded.tick)
            ),
        }
    }
}

/// Does again what [`Grid`] recorded as `change`.
fn apply(grid: &mut Grid, id: EntityId, change: CarChange) {
    match change {
        CarChange::Driver(kind) => grid.set_driver(id, kind.driver()),
        CarChange::Park { until } => grid.park(id, until),
        CarChange::Reclaim => {
            grid.reclaim(id);
        }
        CarChange::Place {
            cell,
            local,
            heading,
            speed,
        } => {
            let spawn = Spawn {
                position: WorldPosition {
                    cell: IVec3::from_array(cell),
                    local: Vec3::from_array(local),
                },
                heading,
                speed,
            };
            grid.place(id, spawn);
        }
        CarChange::Order(order) => {
            grid.order(id, order);
        }
        CarChange::Impair(impairment) => grid.impair(id, impairment),
        CarChange::Aids(aids) => grid.set_aids(id, aids),
    }
}
