//! Recording a race as it runs: the grid keeps the inputs and the changes itself, so all
//! the recorder adds is a keyframe every [`KEYFRAME_EVERY`] ticks, the moments marked, and
//! the [`Replay`] at the end.

use super::file::{
    KEYFRAME_EVERY, KeyCar, Keyframe, MAX_MARKERS, Marker, Replay, ReplayCar, Study, TrackRef,
};
use crate::blueprint::builtin_car_name;
use crate::ids::EntityId;
use crate::race::{Grid, ResultRow};
use crate::snapshot::CarSnapshot;
use crate::tick::Tick;

/// Watches one grid from its first tick and makes its [`Replay`].
#[derive(Clone, Debug)]
pub struct Recorder {
    track: TrackRef,
    names: Vec<String>,
    recorded_at: u64,
    keyframes: Vec<Keyframe>,
    markers: Vec<Marker>,
    study: Option<Study>,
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
            markers: Vec::new(),
            study: None,
        }
    }

    /// The race is a run of an experiment: the replay says which.
    pub fn study(&mut self, study: Study) {
        self.study = Some(study);
    }

    /// Marks tick `tick` (kept within the race so far) with `note` by `author` about car
    /// `car` of `grid`; the tick kept. None, and nothing kept, for a car not on the grid or
    /// past [`MAX_MARKERS`].
    pub fn mark(
        &mut self,
        grid: &Grid,
        tick: Tick,
        car: EntityId,
        author: &str,
        note: &str,
    ) -> Option<Tick> {
        let k = index(grid, car)?;
        if self.markers.len() >= MAX_MARKERS {
            return None;
        }
        let start = self.keyframes.first().map_or(0, |k| k.tick);
        let tick = tick.clamp(start, grid.tick());
        // In tick order, a later mark of an earlier moment among them.
        let at = self.markers.partition_point(|m| m.tick <= tick);
        self.markers.insert(
            at,
            Marker {
                tick,
                car: k,
                author: author.to_string(),
                note: note.to_string(),
            },
        );
        Some(tick)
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
            markers: self.markers.clone(),
            study: self.study.clone(),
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
