//! Recording a race as it runs: the grid keeps the inputs and the changes itself, so all
//! the recorder adds is a keyframe every [`KEYFRAME_EVERY`] ticks, and the [`Replay`] at
//! the end.

use super::file::{KEYFRAME_EVERY, KeyCar, Keyframe, Replay, ReplayCar, TrackRef};
use crate::blueprint::builtin_car_name;
use crate::ids::EntityId;
use crate::race::{Grid, ResultRow};
use crate::snapshot::CarSnapshot;

/// Watches one grid from its first tick and makes its [`Replay`].
#[derive(Clone, Debug)]
pub struct Recorder {
    track: TrackRef,
    names: Vec<String>,
    recorded_at: u64,
    keyframes: Vec<Keyframe>,
}

impl Recorder {
    /// Starts recording `grid` (not stepped yet) on `track`, its drivers called `names` in
    /// grid order, at `recorded_at` (seconds since 1970, 0 when unknown).
    pub fn new(grid: &Grid, track: TrackRef, names: Vec<String>, recorded_at: u64) -> Recorder {
        Recorder {
            track,
            names,
            recorded_at,
            keyframes: vec![keyframe(grid)],
        }
    }

    /// Call after every [`Grid::step`].
    pub fn stepped(&mut self, grid: &Grid) {
        let start = self.keyframes.first().map_or(0, |k| k.tick);
        if (grid.tick() - start).is_multiple_of(KEYFRAME_EVERY) {
            self.keyframes.push(keyframe(grid));
        }
    }

    /// The replay of `grid` as far as it has raced.
    pub fn replay(&self, grid: &Grid) -> Replay {
        let mut keyframes = self.keyframes.clone();
        if keyframes.last().is_none_or(|k| k.tick < grid.tick()) {
            keyframes.push(keyframe(grid));
        }
        let entrants = grid.entrants();
        let cars = entrants
            .iter()
            .enumerate()
            .map(|(k, e)| ReplayCar {
                id: e.id.0,
                // A built-in car by its short name, which finds it again.
                blueprint: builtin_car_name(&e.blueprint)
                    .map_or_else(|| e.blueprint.clone(), str::to_string),
                blueprint_digest: e.blueprint_digest,
                name: self.names.get(k).cloned().unwrap_or_default(),
                slot: e.slot.position.to_array(),
                heading: e.slot.heading,
                driver: e.driver,
            })
            .collect();
        let log = grid.input_log();
        Replay {
            sim_version: crate::SIM_VERSION,
            recorded_at: self.recorded_at,
            track: self.track.clone(),
            rules: *grid.race().rules(),
            start: log.start(),
            cars,
            inputs: log.coded().map(|(car, b)| (car, b.to_vec())).collect(),
            changes: grid.changes().to_vec(),
            keyframes,
            results: results(grid),
        }
    }
}

/// Index of car `id` in the grid's entrants.
fn index(grid: &Grid, id: EntityId) -> Option<u32> {
    grid.entrants()
        .iter()
        .position(|e| e.id == id)
        .map(|k| k as u32)
}

/// The race's state now, as a replay keeps it.
pub fn keyframe(grid: &Grid) -> Keyframe {
    let world = grid.world();
    let reference = world.origin();
    let cars = grid
        .cars()
        .iter()
        .filter_map(|c| {
            let state = world.car_state(c.id)?;
            Some(KeyCar::of(
                index(grid, c.id)?,
                &CarSnapshot::of(reference, &state),
            ))
        })
        .collect();
    Keyframe {
        tick: grid.tick(),
        digest: world.state_digest(),
        cars,
    }
}

/// The classification now, each car by its grid index.
pub fn results(grid: &Grid) -> Vec<ResultRow<u32>> {
    grid.race()
        .results()
        .into_iter()
        .filter_map(|r| {
            let k = index(grid, r.car)?;
            Some(r.map_car(|_| k))
        })
        .collect()
}
