//! Replays on the server's side: checking one against this server's tracks and cars
//! ([`verify`]), its telemetry by re-simulation ([`write_csv`]), and writing a file whole or
//! not at all ([`write_atomically`]).
//!
//! - [`archive`]: the folder of every race's replay, indexed in the store.
//! - [`api`]: `/api/replays`, `/replays/ID`, uploads and `/api/leaderboard`.

pub mod api;
pub mod archive;

pub use archive::{Archive, Retention, SERVER, UPLOAD};

use crate::catalog::Catalog;
use sim_core::ids::EntityId;
use sim_core::replay::{Replay, ReplayError, Replayer, Verified, builtin_cars};
use sim_core::telemetry::Telemetry;
use sim_core::track::Track;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Finds a track by name, with its file's digest; the error says which it has instead.
pub trait Tracks {
    fn find(&self, name: &str) -> Result<(Arc<Track>, u64), String>;
}

impl Tracks for Catalog {
    fn find(&self, name: &str) -> Result<(Arc<Track>, u64), String> {
        self.track_with_digest(name).ok_or_else(|| {
            let known: Vec<&str> = self.tracks.iter().map(|t| t.name.as_str()).collect();
            format!(
                "this server has no track `{name}` (it has {})",
                known.join(", ")
            )
        })
    }
}

/// Races `replay` again on its track found in `tracks` with the built-in cars, and checks
/// it (see [`sim_core::replay::verify`]); a track not found is named.
pub fn verify(tracks: &dyn Tracks, replay: &Replay) -> Result<Verified, ReplayError> {
    let (track, digest) = tracks
        .find(&replay.track.name)
        .map_err(ReplayError::Track)?;
    sim_core::replay::verify(replay, &track, digest, &builtin_cars(replay)?)
}

/// The replayer for `replay` on its track found in `tracks` and the built-in cars.
pub fn replayer(tracks: &dyn Tracks, replay: Arc<Replay>) -> Result<Replayer, ReplayError> {
    let (track, digest) = tracks
        .find(&replay.track.name)
        .map_err(ReplayError::Track)?;
    let cars = builtin_cars(&replay)?;
    Replayer::new(replay, &track, digest, &cars)
}

/// Races `replay` again and writes car `grid` (1 for the first on the grid)'s telemetry,
/// one row a tick while it is in the race, or only on lap `lap` (1 for the first), with the
/// columns of `hempster sim --csv`. Every keyframe is checked on the way: telemetry of a
/// race that went another way is refused.
pub fn write_csv(
    tracks: &dyn Tracks,
    replay: Replay,
    grid: usize,
    lap: Option<u32>,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let Some(car) = grid.checked_sub(1).and_then(|k| replay.cars.get(k)) else {
        anyhow::bail!(
            "no car {grid} on the grid (it has 1 to {})",
            replay.cars.len()
        );
    };
    if let Some(n) = lap.filter(|&n| n == 0 || n > replay.rules.laps) {
        anyhow::bail!("no lap {n} in the race (it has 1 to {})", replay.rules.laps);
    }
    let id = EntityId(car.id);
    let mut player = replayer(tracks, Arc::new(replay))?;
    player.keep_checkpoints(false);
    let go = player.grid().race().go();
    let wheels = player
        .grid()
        .world()
        .vehicle(id)
        .map_or(0, |v| v.wheels.len());
    writeln!(out, "{}", Telemetry::csv_header(wheels))?;
    let mut failed = None;
    sim_core::replay::samples(&mut player, id, |t| {
        if failed.is_none() && lap.is_none_or(|n| sim_core::replay::on_lap(t, go, n)) {
            failed = writeln!(out, "{}", t.csv_row()).err();
        }
    })?;
    failed.map_or(Ok(()), |e| Err(e.into()))
}

/// Writes `bytes` to `path` through a temporary file beside it, flushed to disk and then
/// renamed: a crash leaves either the whole file or none (and at most a `.tmp` file, which
/// nothing lists).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary(path);
    let write = || {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// The temporary file [`write_atomically`] writes `path` through.
pub fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}
