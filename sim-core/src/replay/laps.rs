//! A replay's telemetry, raced again: one car's samples tick by tick ([`samples`], for the
//! CSV files) and every car's laps ([`lap_summaries`], and as JSON [`laps_json`]).

use super::file::ReplayError;
use super::player::Replayer;
use crate::ids::EntityId;
use crate::telemetry::{LapSummarizer, LapSummary, SECTORS, Sampler, Telemetry};
use crate::tick::seconds;
use serde_json::{Value, json};

/// Races `player` on to its end, handing `each` every tick of car `id` while it is in the
/// race. Every keyframe is checked on the way: a race that went another way is the error.
pub fn samples(
    player: &mut Replayer,
    id: EntityId,
    mut each: impl FnMut(&Telemetry),
) -> Result<(), ReplayError> {
    let mut sampler = Sampler::new();
    while !player.is_over() {
        player.step()?;
        match sampler.grid(player.grid(), id) {
            Some(t) => each(&t),
            None => break,
        }
    }
    Ok(())
}

/// Whether `t` is of lap `lap` (1 for the first): after Go, with `lap - 1` laps completed.
pub fn on_lap(t: &Telemetry, go: crate::tick::Tick, lap: u32) -> bool {
    t.tick > go && t.lap.is_some_and(|l| l.laps + 1 == lap)
}

/// Races `player` from the start to the end and cuts every car's race into laps, in grid
/// order.
pub fn lap_summaries(player: &mut Replayer) -> Result<Vec<Vec<LapSummary>>, ReplayError> {
    player.seek(0)?;
    let go = player.grid().race().go();
    let laps = player.replay().rules.laps;
    let length = player.grid().line().length();
    let ids: Vec<EntityId> = player
        .replay()
        .cars
        .iter()
        .map(|c| EntityId(c.id))
        .collect();
    let mut cut: Vec<LapSummarizer> = ids
        .iter()
        .map(|_| LapSummarizer::new(go, laps, length))
        .collect();
    let mut sampler = Sampler::new();
    while !player.is_over() {
        player.step()?;
        for (id, t) in sampler.all(player.grid()) {
            if let Some(k) = ids.iter().position(|&c| c == id) {
                cut[k].push(&t);
            }
        }
    }
    Ok(cut.into_iter().map(LapSummarizer::finish).collect())
}

/// The lap summary of `player`'s replay as JSON: per car its laps, each with its time and
/// sector times (s), top speed and each corner's slowest point (km/h, and where along the
/// lap, m), and the largest sideways, braking and driving accelerations (g).
pub fn laps_json(player: &mut Replayer) -> Result<Value, ReplayError> {
    let summaries = lap_summaries(player)?;
    let replay = player.replay();
    let cars: Vec<Value> = replay
        .cars
        .iter()
        .zip(&summaries)
        .enumerate()
        .map(|(k, (car, laps))| {
            let laps: Vec<Value> = laps
                .iter()
                .map(|l| {
                    json!({
                        "lap": l.lap,
                        "complete": l.ticks.is_some(),
                        "time_s": l.ticks.map(seconds),
                        "sectors_s": l.sectors.iter().map(|&t| seconds(t)).collect::<Vec<_>>(),
                        "top_speed_kmh": round(l.top_speed_kmh, 1),
                        "corners": l.corners.iter().map(|c| json!({
                            "distance_m": (c.distance * 10.0).round() / 10.0,
                            "speed_kmh": round(c.speed_kmh, 1),
                            "time_s": seconds(c.tick - l.start),
                        })).collect::<Vec<_>>(),
                        "max_lateral_g": round(l.max_lateral_g, 3),
                        "max_braking_g": round(l.max_braking_g, 3),
                        "max_accel_g": round(l.max_accel_g, 3),
                    })
                })
                .collect();
            let best = replay
                .results
                .iter()
                .find(|r| r.car == k as u32)
                .and_then(|r| r.best);
            json!({
                "grid": k + 1,
                "name": car.name,
                "blueprint": car.blueprint,
                "best_lap_s": best.map(seconds),
                "laps": laps,
            })
        })
        .collect();
    Ok(json!({
        "track": replay.track.name,
        "length_m": (player.grid().line().length() * 10.0).round() / 10.0,
        "sectors": SECTORS,
        "cars": cars,
    }))
}

fn round(v: f32, places: i32) -> f64 {
    let scale = 10f64.powi(places);
    (f64::from(v) * scale).round() / scale
}
