//! What a replay holds, as JSON: `hempster replay info`, and the server's replay list.

use super::file::Replay;
use crate::tick::seconds;
use serde_json::{Value, json};

impl Replay {
    /// Seconds raced, from the grid's set-up to the last recorded tick.
    pub fn duration_s(&self) -> f64 {
        seconds(self.end() - self.start)
    }

    /// The best lap of each car that completed one, as (grid index, ticks), quickest first.
    pub fn best_laps(&self) -> Vec<(u32, u64)> {
        let mut laps: Vec<(u32, u64)> = self
            .results
            .iter()
            .filter_map(|r| Some((r.car, r.best?)))
            .collect();
        laps.sort_by_key(|&(car, best)| (best, car));
        laps
    }

    /// Track, cars, laps, duration, size (`bytes`, the file's), results, markers and the
    /// study it is a run of.
    pub fn summary(&self, bytes: usize) -> Value {
        let name = |k: u32| {
            self.cars
                .get(k as usize)
                .map_or_else(String::new, |c| c.name.clone())
        };
        let cars: Vec<Value> = self
            .cars
            .iter()
            .enumerate()
            .map(|(k, c)| {
                json!({
                    "grid": k + 1,
                    "name": c.name,
                    "blueprint": c.blueprint,
                    "driver": c.driver.name(),
                    "input_bytes": self.inputs.iter().find(|(id, _)| *id == c.id).map_or(0, |(_, b)| b.len()),
                })
            })
            .collect();
        let results: Vec<Value> = self
            .results
            .iter()
            .map(|r| {
                json!({
                    "place": r.place,
                    "grid": r.car + 1,
                    "name": name(r.car),
                    "finished": r.finished,
                    "laps": r.laps,
                    "total_s": r.total.map(seconds),
                    "best_lap_s": r.best.map(seconds),
                    "lap_times_s": r.lap_times.iter().map(|&t| seconds(t)).collect::<Vec<_>>(),
                })
            })
            .collect();
        json!({
            "format_version": super::file::FORMAT_VERSION,
            "sim_version": self.sim_version,
            "recorded_at": self.recorded_at,
            "track": self.track.name,
            "track_digest": format!("{:016x}", self.track.digest),
            "laps": self.rules.laps,
            "ticks": self.end() - self.start,
            "duration_s": self.duration_s(),
            "bytes": bytes,
            "keyframes": self.keyframes.len(),
            "changes": self.changes.len(),
            "end_digest": format!("{:016x}", self.keyframes.last().map_or(0, |k| k.digest)),
            "cars": cars,
            "results": results,
            "markers": self.markers.iter().map(|m| json!({
                "time_s": seconds(m.tick - self.start),
                "tick": m.tick,
                "grid": m.car + 1,
                "name": name(m.car),
                "author": m.author,
                "note": m.note,
            })).collect::<Vec<_>>(),
            "study": self.study.as_ref().map(|s| json!({
                "experiment": s.experiment,
                "condition": s.condition,
                "participant": s.participant,
            })),
        })
    }
}
