//! The folder of every race's replay (`<data-dir>/replays/`), indexed in the store, kept
//! within a count and a size.

use super::write_atomically;
use crate::store::{ReplayRecord, Store};
use anyhow::Context;
use sim_core::replay::Replay;
use std::path::PathBuf;
use std::sync::Arc;

/// How many replays the archive keeps, and how many bytes of them; past either the oldest
/// go first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Retention {
    /// Most replay files kept. Raising it keeps a longer history.
    pub max_count: usize,
    /// Most bytes of replay files kept. Raising it keeps a longer history of big races.
    pub max_bytes: u64,
}

impl Default for Retention {
    fn default() -> Self {
        // About 10,000 races of 8 cars and 5 minutes at 2 KB a car-minute fit in 1 GiB.
        Retention {
            max_count: 10_000,
            max_bytes: 1 << 30,
        }
    }
}

/// The server's replay files (`<data-dir>/replays/`), indexed in the store. A replay is
/// written whole through a temporary file and only then indexed, so a server killed at any
/// moment leaves every earlier replay whole and lists no half file; on opening, leftover
/// temporary files are removed, files the index lacks (killed between the rename and the
/// index) are indexed, and rows whose file is gone are dropped.
#[derive(Clone)]
pub struct Archive {
    /// None: replays are not kept (a server with its store in memory).
    dir: Option<PathBuf>,
    store: Store,
    retention: Retention,
    /// Names files uniquely within one run (with the time and the room).
    serial: Arc<std::sync::atomic::AtomicU64>,
}

impl Archive {
    /// The archive in `dir` (created if missing), indexed in `store`.
    pub fn open(dir: PathBuf, store: Store, retention: Retention) -> anyhow::Result<Archive> {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating the replay folder {}", dir.display()))?;
        let archive = Archive {
            dir: Some(dir),
            store,
            retention,
            serial: Arc::default(),
        };
        archive.reconcile()?;
        Ok(archive)
    }

    /// An archive that keeps nothing.
    pub fn none(store: Store) -> Archive {
        Archive {
            dir: None,
            store,
            retention: Retention::default(),
            serial: Arc::default(),
        }
    }

    pub fn is_kept(&self) -> bool {
        self.dir.is_some()
    }

    fn reconcile(&self) -> anyhow::Result<()> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let indexed = self.store.replay_files()?;
        for (id, file) in &indexed {
            if !dir.join(file).is_file() {
                self.store.remove_replay(*id)?;
            }
        }
        let mut names: Vec<String> = std::fs::read_dir(dir)?
            .flatten()
            .filter_map(|e| e.file_name().into_string().ok())
            .collect();
        names.sort();
        for name in names {
            let path = dir.join(&name);
            if name.ends_with(".tmp") {
                let _ = std::fs::remove_file(&path);
            } else if name.ends_with(".hrp") && !indexed.iter().any(|(_, f)| *f == name) {
                let bytes = std::fs::read(&path)?;
                match Replay::decode(&bytes) {
                    Ok(replay) => {
                        let record =
                            ReplayRecord::of(&replay, name, "", SERVER, bytes.len() as u64);
                        self.store.add_replay(&record)?;
                    }
                    Err(e) => eprintln!("warning: {}: {e}; not listed", path.display()),
                }
            }
        }
        self.prune()
    }

    /// Writes `replay` (raced in `room`, empty for an upload, from `source`) and indexes it;
    /// then the oldest past the retention go. Returns its id. Blocking: call it off the
    /// room's task.
    pub fn save(&self, replay: &Replay, room: &str, source: &str) -> anyhow::Result<i64> {
        let Some(dir) = &self.dir else {
            anyhow::bail!("this server keeps no replays");
        };
        let n = self
            .serial
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let room_part: String = room.chars().filter(char::is_ascii_alphanumeric).collect();
        let name = format!(
            "{}-{}-{}-{n}.hrp",
            replay.recorded_at,
            if room_part.is_empty() {
                source
            } else {
                &room_part
            },
            std::process::id()
        );
        let bytes = replay.encode();
        write_atomically(&dir.join(&name), &bytes)
            .with_context(|| format!("writing {}", dir.join(&name).display()))?;
        let record = ReplayRecord::of(replay, name, room, source, bytes.len() as u64);
        let id = self.store.add_replay(&record)?;
        self.prune()?;
        Ok(id)
    }

    /// Removes the oldest replays past the retention.
    fn prune(&self) -> anyhow::Result<()> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let r = self.retention;
        for (id, file) in self.store.replays_beyond(r.max_count, r.max_bytes)? {
            self.store.remove_replay(id)?;
            let _ = std::fs::remove_file(dir.join(laps_name(&file)));
            let _ = std::fs::remove_file(dir.join(file));
        }
        Ok(())
    }

    /// Where replay `id`'s lap summary is kept once worked out (beside its file); None when
    /// there is no such replay.
    pub fn laps_path(&self, id: i64) -> anyhow::Result<Option<PathBuf>> {
        let (Some(dir), Some(file)) = (&self.dir, self.store.replay_file(id)?) else {
            return Ok(None);
        };
        Ok(Some(dir.join(laps_name(&file))))
    }

    /// The bytes of replay `id`; None when there is none.
    pub fn read(&self, id: i64) -> anyhow::Result<Option<Vec<u8>>> {
        let (Some(dir), Some(file)) = (&self.dir, self.store.replay_file(id)?) else {
            return Ok(None);
        };
        match std::fs::read(dir.join(file)) {
            Ok(bytes) => Ok(Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e.into()),
        }
    }
}

/// The lap summary's file beside replay file `file`.
fn laps_name(file: &str) -> String {
    format!("{}.laps.json", file.strip_suffix(".hrp").unwrap_or(file))
}

/// The `source` of a replay raced on this server.
pub const SERVER: &str = "server";
/// The `source` of a replay raced elsewhere (a browser's local race) and verified here.
pub const UPLOAD: &str = "upload";
