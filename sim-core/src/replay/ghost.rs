//! A ghost: one car's best lap of a replay, raced again and kept tick by tick (its pose,
//! its wheels and how far round the lap it is), to be driven beside a player's lap without
//! touching anything, and the time the player is ahead or behind it.

use super::player::Replayer;
use crate::race::Phase;
use crate::tick::Tick;
use glam::{DVec3, Quat};

/// One tick of a ghost's lap.
#[derive(Clone, Debug, PartialEq)]
pub struct GhostFrame {
    /// World metres, and the body's rotation.
    pub position: DVec3,
    pub rotation: Quat,
    /// Per wheel: joint length (m), steering and spin angle (rad).
    pub wheels: Vec<[f32; 3]>,
    /// The furthest it has been into the lap along the drive line so far, m (0 until a car
    /// starting behind the line first crosses it).
    pub distance: f64,
}

/// A lap to race against.
#[derive(Clone, Debug, PartialEq)]
pub struct Ghost {
    /// Who drove it, in which car (the built-in blueprint's name).
    pub name: String,
    pub blueprint: String,
    /// Its place on the replay's grid (0 for the first) and which lap (1 for the first).
    pub grid: u32,
    pub lap: u32,
    /// Ticks from the lap's start: `frames` has one more (its start, then each tick).
    pub ticks: Tick,
    pub frames: Vec<GhostFrame>,
}

impl Ghost {
    /// The best lap in `player`'s replay of the car `grid` places on its grid (None: the
    /// quickest lap of any car), raced again from the nearest checkpoint.
    pub fn best_lap(player: &mut Replayer, grid: Option<u32>) -> Result<Ghost, String> {
        // What the lap needs of the file, taken before racing on borrows the player.
        let replay = player.replay();
        let row = match grid {
            Some(k) => replay.results.iter().find(|r| r.car == k),
            None => replay
                .results
                .iter()
                .filter(|r| r.best.is_some())
                .min_by_key(|r| (r.best, r.car)),
        }
        .filter(|r| r.best.is_some())
        .ok_or("the replay has no completed lap of that car")?
        .clone();
        let best = row.best.expect("filtered");
        let k = row
            .lap_times
            .iter()
            .position(|&t| t == best)
            .ok_or("the replay's best lap is not among its laps")?;
        let go = replay.start + replay.rules.countdown;
        let start = go + row.lap_times[..k].iter().sum::<Tick>();
        let car = replay.cars[row.car as usize].clone();
        let id = crate::ids::EntityId(car.id);
        let length = player.grid().line().length();
        player.seek(start).map_err(|e| e.to_string())?;
        let mut frames = Vec::with_capacity(best as usize + 1);
        loop {
            let grid = player.grid();
            let world = grid.world();
            let (Some(position), Some(frame), Some(vehicle)) = (
                world.world_position(id),
                world.body_frame(id),
                world.vehicle(id),
            ) else {
                return Err("the ghost's car left the race during its lap".into());
            };
            let standing = grid.race().standings().into_iter().find(|s| s.car == id);
            // The furthest it has been: a car rolling back a little within a sector is
            // credited less for a moment, and the lap's distance is to only grow.
            let reached = frames.last().map_or(0.0, |f: &GhostFrame| f.distance);
            let distance = standing
                .map_or(0.0, |s| s.distance - f64::from(k as u32) * length)
                .max(reached);
            frames.push(GhostFrame {
                position,
                rotation: frame.rotation,
                wheels: vehicle
                    .state
                    .wheels
                    .iter()
                    .map(|w| [w.length, w.steer, w.angle])
                    .collect(),
                distance,
            });
            if player.tick() >= start + best || player.grid().race().phase() == Phase::Over {
                break;
            }
            player.step().map_err(|e| e.to_string())?;
        }
        Ok(Ghost {
            name: car.name,
            blueprint: car.blueprint,
            grid: row.car,
            lap: k as u32 + 1,
            ticks: best,
            frames,
        })
    }

    /// Where it is `elapsed` ticks into its lap (at the end, it waits at the line).
    pub fn at(&self, elapsed: Tick) -> &GhostFrame {
        let last = self.frames.len().saturating_sub(1);
        &self.frames[(elapsed as usize).min(last)]
    }

    /// The first tick of its lap at which it was `distance` m into it (None: it never got
    /// that far, or `distance` is not past the line yet).
    pub fn tick_at(&self, distance: f64) -> Option<Tick> {
        if distance <= 0.0 {
            return None;
        }
        let k = self.frames.partition_point(|f| f.distance < distance);
        (k < self.frames.len()).then_some(k as Tick)
    }
}
