//! [`Sampler`]: telemetry tick after tick, with what one tick alone cannot give: the
//! accelerations (the velocity's change since the tick before) and, in a race, the lap.

use super::sample::{LapPoint, Telemetry, body_accel};
use crate::ids::EntityId;
use crate::race::Grid;
use crate::tick::Tick;
use crate::world::World;
use glam::Vec3;

/// Longest gap between two samples of a car that an acceleration is read over, ticks (a
/// quarter of a second: an online car sampled once a frame); after a longer one (a jump in
/// a replay) it reads none.
pub const MAX_GAP: Tick = 30;

/// Remembers each car's velocity at its last sample.
#[derive(Clone, Debug, Default)]
pub struct Sampler {
    last: Vec<(EntityId, Tick, Vec3)>,
}

impl Sampler {
    pub fn new() -> Sampler {
        Sampler::default()
    }

    /// Car `id` of `world` after its last step (None: no such car). A car's first sample,
    /// or the first after a gap of more than [`MAX_GAP`], reads no acceleration.
    pub fn world(&mut self, world: &World, id: EntityId) -> Option<Telemetry> {
        let frame = world.body_frame(id)?;
        let mut t = Telemetry::capture(world, id);
        self.accelerate(id, &mut t, frame.rotation);
        Some(t)
    }

    /// Sets `t`'s accelerations (car `id`, its body turned by `rotation`) from its velocity
    /// at the car's last sample, and remembers this one.
    pub fn accelerate(&mut self, id: EntityId, t: &mut Telemetry, rotation: glam::Quat) {
        let slot = match self.last.iter().position(|(c, ..)| *c == id) {
            Some(k) => k,
            None => {
                self.last.push((id, t.tick, t.velocity));
                self.last.len() - 1
            }
        };
        let (_, tick, before) = self.last[slot];
        if t.tick > tick && t.tick - tick <= MAX_GAP {
            (t.accel_long, t.accel_lat) = body_accel(before, t.velocity, rotation, t.tick - tick);
        }
        self.last[slot] = (id, t.tick, t.velocity);
    }

    /// Car `id` of `grid` with its lap (None: not racing).
    pub fn grid(&mut self, grid: &Grid, id: EntityId) -> Option<Telemetry> {
        grid.car(id)?;
        let standing = grid.race().standings().into_iter().find(|s| s.car == id);
        let mut t = self.world(grid.world(), id)?;
        t.lap = standing.map(|s| lap_point(grid, s.laps, s.distance));
        Some(t)
    }

    /// Every car racing in `grid`, in its order.
    pub fn all(&mut self, grid: &Grid) -> Vec<(EntityId, Telemetry)> {
        let standings = grid.race().standings();
        grid.cars()
            .iter()
            .filter_map(|c| {
                let mut t = self.world(grid.world(), c.id)?;
                t.lap = standings
                    .iter()
                    .find(|s| s.car == c.id)
                    .map(|s| lap_point(grid, s.laps, s.distance));
                Some((c.id, t))
            })
            .collect()
    }
}

/// `laps` completed and `distance` credited in all: how far into the lap in progress.
fn lap_point(grid: &Grid, laps: u32, distance: f64) -> LapPoint {
    let length = grid.line().length();
    LapPoint {
        laps,
        distance: (distance - f64::from(laps) * length).max(0.0),
    }
}
