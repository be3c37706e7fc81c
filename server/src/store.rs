//! Results and lap records in SQLite (`<data-dir>/hempster.sqlite`). A race is written in
//! one transaction when it ends, so a crash or `kill -9` loses at most the race in progress;
//! WAL mode keeps readers (the API) off the writer's back.

use rusqlite::{Connection, params};
use serde::Serialize;
use sim_core::race::ResultRow;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// One car's line in a finished race.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResultRecord {
    pub car: u32,
    pub name: String,
    /// Built-in car name (`p917`, `hatch`).
    pub blueprint: String,
    pub place: u32,
    pub finished: bool,
    pub laps: u32,
    /// Ticks from the start, for a finisher.
    pub total_ticks: Option<u64>,
    pub best_lap_ticks: Option<u64>,
    pub lap_ticks: Vec<u64>,
}

impl ResultRecord {
    /// Row `r` of a race's results as it is stored, with the name and blueprint the car
    /// raced under.
    pub fn of(r: ResultRow<u32>, name: String, blueprint: String) -> ResultRecord {
        ResultRecord {
            car: r.car,
            name,
            blueprint,
            place: r.place,
            finished: r.finished,
            laps: r.laps,
            total_ticks: r.total,
            best_lap_ticks: r.best,
            lap_ticks: r.lap_times,
        }
    }
}

/// A race as it is stored.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RaceRecord {
    pub room: String,
    pub track: String,
    pub laps: u32,
    /// Seconds since the Unix epoch when it ended.
    pub ended_at: i64,
    pub results: Vec<ResultRecord>,
}

/// The best lap driven on a track in a car.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BestLap {
    pub track: String,
    pub blueprint: String,
    pub name: String,
    pub lap_ticks: u64,
}

/// A replay file as the index lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayRecord {
    /// 0 until it is indexed.
    pub id: i64,
    /// Its file's name in the replay folder.
    pub file: String,
    /// The room that raced it; empty for an upload.
    pub room: String,
    /// `server` (raced here) or `upload` (raced elsewhere, verified here).
    pub source: String,
    pub track: String,
    pub laps: u32,
    /// Seconds since the Unix epoch when it was recorded.
    pub recorded_at: i64,
    pub duration_ticks: u64,
    pub bytes: u64,
    pub cars: Vec<ReplayCarRecord>,
}

/// One car of an indexed replay.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayCarRecord {
    /// 1 for the first on the grid.
    pub grid: u32,
    pub name: String,
    /// Built-in car name.
    pub blueprint: String,
    /// `person`, `autopilot` or `parked`, at the start ([`sim_core::race::DriverKind::name`]).
    pub driver: String,
    pub place: Option<u32>,
    pub finished: bool,
    pub best_lap_ticks: Option<u64>,
}

impl ReplayRecord {
    /// The index's row for `replay`, kept as `file` of `bytes` bytes.
    pub fn of(
        replay: &sim_core::replay::Replay,
        file: String,
        room: &str,
        source: &str,
        bytes: u64,
    ) -> Self {
        let cars = replay
            .cars
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let result = replay.results.iter().find(|r| r.car == k as u32);
                ReplayCarRecord {
                    grid: k as u32 + 1,
                    name: c.name.clone(),
                    blueprint: c.blueprint.clone(),
                    driver: c.driver.name().into(),
                    place: result.map(|r| r.place),
                    finished: result.is_some_and(|r| r.finished),
                    best_lap_ticks: result.and_then(|r| r.best),
                }
            })
            .collect();
        ReplayRecord {
            id: 0,
            file,
            room: room.into(),
            source: source.into(),
            track: replay.track.name.clone(),
            laps: replay.rules.laps,
            recorded_at: replay.recorded_at as i64,
            duration_ticks: replay.end() - replay.start,
            bytes,
            cars,
        }
    }
}

/// A best lap of the leaderboard: in a verified replay (every replay indexed is).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LeaderboardRow {
    pub track: String,
    pub blueprint: String,
    pub name: String,
    pub lap_ticks: u64,
    pub replay: i64,
    /// The car's place on that replay's grid, 1 for the first.
    pub grid: u32,
    pub recorded_at: i64,
}

/// A verified run of an experiment and its measures, as it is stored.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExperimentRunRecord {
    /// 0 until it is stored.
    pub id: i64,
    pub experiment: String,
    pub participant: String,
    pub condition: String,
    /// Its replay's id, when the server keeps replays.
    pub replay: Option<i64>,
    /// Seconds since the Unix epoch when it was driven.
    pub recorded_at: i64,
    pub measures: Vec<MeasureRecord>,
}

/// One measure of a run: of the whole run (`event` empty) or of one event.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeasureRecord {
    pub event: String,
    /// The event's onset, s after the start.
    pub onset_s: Option<f64>,
    pub measure: String,
    /// None when it could not be measured (no brake press after the event, no car ahead).
    pub value: Option<f64>,
}

#[derive(Clone)]
pub struct Store {
    db: Arc<Mutex<Connection>>,
    /// Why the last race could not be written, until one is again (`/healthz`, `/metrics`).
    failure: Arc<Mutex<Option<String>>>,
}

/// How long a write waits for a lock another process holds on the database, ms.
const BUSY_TIMEOUT_MS: u64 = 2000;

const SCHEMA: &str = "
PRAGMA journal_mode = WAL;
CREATE TABLE IF NOT EXISTS server (
    key TEXT PRIMARY KEY,
    value INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS races (
    id INTEGER PRIMARY KEY,
    room TEXT NOT NULL,
    track TEXT NOT NULL,
    laps INTEGER NOT NULL,
    ended_at INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS results (
    race INTEGER NOT NULL REFERENCES races(id),
    car INTEGER NOT NULL,
    name TEXT NOT NULL,
    blueprint TEXT NOT NULL,
    place INTEGER NOT NULL,
    finished INTEGER NOT NULL,
    laps INTEGER NOT NULL,
    total_ticks INTEGER,
    best_lap_ticks INTEGER,
    PRIMARY KEY (race, car)
);
CREATE TABLE IF NOT EXISTS replays (
    id INTEGER PRIMARY KEY,
    file TEXT NOT NULL UNIQUE,
    room TEXT NOT NULL,
    source TEXT NOT NULL,
    track TEXT NOT NULL,
    laps INTEGER NOT NULL,
    recorded_at INTEGER NOT NULL,
    duration_ticks INTEGER NOT NULL,
    bytes INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS replay_cars (
    replay INTEGER NOT NULL REFERENCES replays(id),
    grid INTEGER NOT NULL,
    name TEXT NOT NULL,
    blueprint TEXT NOT NULL,
    driver TEXT NOT NULL,
    place INTEGER,
    finished INTEGER NOT NULL,
    best_lap_ticks INTEGER,
    PRIMARY KEY (replay, grid)
);
CREATE INDEX IF NOT EXISTS replay_laps ON replay_cars (blueprint, best_lap_ticks);
CREATE TABLE IF NOT EXISTS experiment_runs (
    id INTEGER PRIMARY KEY,
    experiment TEXT NOT NULL,
    participant TEXT NOT NULL,
    condition TEXT NOT NULL,
    replay INTEGER,
    recorded_at INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS experiment_runs_by_name ON experiment_runs (experiment);
CREATE TABLE IF NOT EXISTS experiment_measures (
    run INTEGER NOT NULL REFERENCES experiment_runs(id),
    event TEXT NOT NULL,
    onset_s REAL,
    measure TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (run, event, measure)
);
CREATE TABLE IF NOT EXISTS laps (
    race INTEGER NOT NULL REFERENCES races(id),
    car INTEGER NOT NULL,
    lap INTEGER NOT NULL,
    ticks INTEGER NOT NULL,
    PRIMARY KEY (race, car, lap)
);
";

impl Store {
    /// Opens (creating if needed) the database in `dir`, and writes to it once: a folder
    /// or file the server cannot write (read-only, locked by another process) is an error
    /// here, at start, rather than a lost race later.
    pub fn open(dir: &Path) -> rusqlite::Result<Store> {
        std::fs::create_dir_all(dir)
            .map_err(|e| rusqlite::Error::InvalidPath(format!("{}: {e}", dir.display()).into()))?;
        let store = Store::with(Connection::open(dir.join("hempster.sqlite"))?)?;
        store.check_writable()?;
        Ok(store)
    }

    /// Writes the start time into the database (one row, replaced each start).
    pub fn check_writable(&self) -> rusqlite::Result<()> {
        let db = self.db.lock().expect("the database");
        if db.is_readonly(rusqlite::MAIN_DB)? {
            return Err(rusqlite::Error::SqliteFailure(
                rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_READONLY),
                Some("the database file is read-only".into()),
            ));
        }
        let now = crate::unix_now() as i64;
        db.execute(
            "INSERT OR REPLACE INTO server (key, value) VALUES ('started_at', ?1)",
            params![now],
        )?;
        Ok(())
    }

    /// Why results are not being stored (the last write failed), if they are not.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().expect("the store's health").clone()
    }

    /// A database in memory (tests, and `--data-dir` left out of a throwaway server).
    pub fn in_memory() -> rusqlite::Result<Store> {
        Store::with(Connection::open_in_memory()?)
    }

    fn with(conn: Connection) -> rusqlite::Result<Store> {
        conn.busy_timeout(std::time::Duration::from_millis(BUSY_TIMEOUT_MS))?;
        conn.execute_batch(SCHEMA)?;
        Ok(Store {
            db: Arc::new(Mutex::new(conn)),
            failure: Arc::default(),
        })
    }

    /// Writes a whole race in one transaction; the outcome is what [`Store::failure`] says
    /// until the next.
    pub fn record(&self, race: &RaceRecord) -> rusqlite::Result<i64> {
        let written = self.write(race);
        *self.failure.lock().expect("the store's health") =
            written.as_ref().err().map(|e| e.to_string());
        written
    }

    fn write(&self, race: &RaceRecord) -> rusqlite::Result<i64> {
        let mut db = self.db.lock().expect("the database");
        let tx = db.transaction()?;
        tx.execute(
            "INSERT INTO races (room, track, laps, ended_at) VALUES (?1, ?2, ?3, ?4)",
            params![race.room, race.track, race.laps, race.ended_at],
        )?;
        let id = tx.last_insert_rowid();
        for r in &race.results {
            tx.execute(
                "INSERT INTO results (race, car, name, blueprint, place, finished, laps, \
                 total_ticks, best_lap_ticks) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
                params![
                    id,
                    r.car,
                    r.name,
                    r.blueprint,
                    r.place,
                    r.finished,
                    r.laps,
                    r.total_ticks.map(|t| t as i64),
                    r.best_lap_ticks.map(|t| t as i64)
                ],
            )?;
            for (k, ticks) in r.lap_ticks.iter().enumerate() {
                tx.execute(
                    "INSERT INTO laps (race, car, lap, ticks) VALUES (?1, ?2, ?3, ?4)",
                    params![id, r.car, k as i64 + 1, *ticks as i64],
                )?;
            }
        }
        tx.commit()?;
        Ok(id)
    }

    /// Stores a run of an experiment and its measures (one transaction); returns its id.
    pub fn add_experiment_run(&self, run: &ExperimentRunRecord) -> rusqlite::Result<i64> {
        let mut db = self.db.lock().expect("the database");
        let tx = db.transaction()?;
        tx.execute(
            "INSERT INTO experiment_runs (experiment, participant, condition, replay, \
             recorded_at) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                run.experiment,
                run.participant,
                run.condition,
                run.replay,
                run.recorded_at
            ],
        )?;
        let id = tx.last_insert_rowid();
        for m in &run.measures {
            tx.execute(
                "INSERT INTO experiment_measures (run, event, onset_s, measure, value) \
                 VALUES (?1, ?2, ?3, ?4, ?5)",
                params![id, m.event, m.onset_s, m.measure, m.value],
            )?;
        }
        tx.commit()?;
        Ok(id)
    }

    /// Every stored run of experiment `name`, oldest first, with its measures in the order
    /// they were stored.
    pub fn experiment_runs(&self, name: &str) -> rusqlite::Result<Vec<ExperimentRunRecord>> {
        let db = self.db.lock().expect("the database");
        let mut runs = db.prepare(
            "SELECT id, experiment, participant, condition, replay, recorded_at \
             FROM experiment_runs WHERE experiment = ?1 ORDER BY id",
        )?;
        let mut out: Vec<ExperimentRunRecord> = runs
            .query_map(params![name], |r| {
                Ok(ExperimentRunRecord {
                    id: r.get(0)?,
                    experiment: r.get(1)?,
                    participant: r.get(2)?,
                    condition: r.get(3)?,
                    replay: r.get(4)?,
                    recorded_at: r.get(5)?,
                    measures: Vec::new(),
                })
            })?
            .collect::<rusqlite::Result<_>>()?;
        let mut measures = db.prepare(
            "SELECT event, onset_s, measure, value FROM experiment_measures WHERE run = ?1 \
             ORDER BY rowid",
        )?;
        for run in &mut out {
            run.measures = measures
                .query_map(params![run.id], |r| {
                    Ok(MeasureRecord {
                        event: r.get(0)?,
                        onset_s: r.get(1)?,
                        measure: r.get(2)?,
                        value: r.get(3)?,
                    })
                })?
                .collect::<rusqlite::Result<_>>()?;
        }
        Ok(out)
    }

    /// How many runs of each experiment are stored.
    pub fn experiment_run_counts(&self) -> rusqlite::Result<Vec<(String, u64)>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare(
            "SELECT experiment, COUNT(*) FROM experiment_runs GROUP BY experiment ORDER BY experiment",
        )?;
        q.query_map([], |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as u64)))?
            .collect()
    }

    /// Indexes a replay file (one transaction); returns its id.
    pub fn add_replay(&self, r: &ReplayRecord) -> rusqlite::Result<i64> {
        let mut db = self.db.lock().expect("the database");
        let tx = db.transaction()?;
        tx.execute(
            "INSERT INTO replays (file, room, source, track, laps, recorded_at, duration_ticks, \
             bytes) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            params![
                r.file,
                r.room,
                r.source,
                r.track,
                r.laps,
                r.recorded_at,
                r.duration_ticks as i64,
                r.bytes as i64
            ],
        )?;
        let id = tx.last_insert_rowid();
        for c in &r.cars {
            tx.execute(
                "INSERT INTO replay_cars (replay, grid, name, blueprint, driver, place, finished, \
                 best_lap_ticks) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                params![
                    id,
                    c.grid,
                    c.name,
                    c.blueprint,
                    c.driver,
                    c.place,
                    c.finished,
                    c.best_lap_ticks.map(|t| t as i64)
                ],
            )?;
        }
        tx.commit()?;
        Ok(id)
    }

    /// The newest `limit` replays, newest first (`track`: only those raced there).
    pub fn replays(
        &self,
        limit: usize,
        track: Option<&str>,
    ) -> rusqlite::Result<Vec<ReplayRecord>> {
        let db = self.db.lock().expect("the database");
        let mut heads = db.prepare(
            "SELECT id, file, room, source, track, laps, recorded_at, duration_ticks, bytes \
             FROM replays WHERE ?2 IS NULL OR track = ?2 ORDER BY id DESC LIMIT ?1",
        )?;
        let mut records: Vec<ReplayRecord> = heads
            .query_map(params![limit as i64, track], |row| {
                Ok(ReplayRecord {
                    id: row.get(0)?,
                    file: row.get(1)?,
                    room: row.get(2)?,
                    source: row.get(3)?,
                    track: row.get(4)?,
                    laps: row.get(5)?,
                    recorded_at: row.get(6)?,
                    duration_ticks: row.get::<_, i64>(7)? as u64,
                    bytes: row.get::<_, i64>(8)? as u64,
                    cars: Vec::new(),
                })
            })?
            .collect::<Result<_, _>>()?;
        let mut cars = db.prepare(
            "SELECT grid, name, blueprint, driver, place, finished, best_lap_ticks \
             FROM replay_cars WHERE replay = ?1 ORDER BY grid",
        )?;
        for r in &mut records {
            r.cars = cars
                .query_map(params![r.id], |row| {
                    Ok(ReplayCarRecord {
                        grid: row.get(0)?,
                        name: row.get(1)?,
                        blueprint: row.get(2)?,
                        driver: row.get(3)?,
                        place: row.get(4)?,
                        finished: row.get(5)?,
                        best_lap_ticks: row.get::<_, Option<i64>>(6)?.map(|t| t as u64),
                    })
                })?
                .collect::<Result<_, _>>()?;
        }
        Ok(records)
    }

    /// The file of replay `id`.
    pub fn replay_file(&self, id: i64) -> rusqlite::Result<Option<String>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare("SELECT file FROM replays WHERE id = ?1")?;
        let mut rows = q.query_map(params![id], |row| row.get(0))?;
        rows.next().transpose()
    }

    /// Every indexed replay's id and file.
    pub fn replay_files(&self) -> rusqlite::Result<Vec<(i64, String)>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare("SELECT id, file FROM replays ORDER BY id")?;
        q.query_map([], |row| Ok((row.get(0)?, row.get(1)?)))?
            .collect()
    }

    /// Takes replay `id` out of the index.
    pub fn remove_replay(&self, id: i64) -> rusqlite::Result<()> {
        let mut db = self.db.lock().expect("the database");
        let tx = db.transaction()?;
        tx.execute("DELETE FROM replay_cars WHERE replay = ?1", params![id])?;
        tx.execute("DELETE FROM replays WHERE id = ?1", params![id])?;
        tx.commit()
    }

    /// The oldest replays past the newest `count` or past `bytes` in all, oldest first:
    /// what retention removes.
    pub fn replays_beyond(&self, count: usize, bytes: u64) -> rusqlite::Result<Vec<(i64, String)>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare("SELECT id, file, bytes FROM replays ORDER BY id DESC")?;
        let all: Vec<(i64, String, i64)> = q
            .query_map([], |row| Ok((row.get(0)?, row.get(1)?, row.get(2)?)))?
            .collect::<Result<_, _>>()?;
        let mut kept = 0u64;
        let mut beyond = Vec::new();
        for (k, (id, file, size)) in all.into_iter().enumerate() {
            kept = kept.saturating_add(size as u64);
            if k >= count || kept > bytes {
                beyond.push((id, file));
            }
        }
        beyond.reverse();
        Ok(beyond)
    }

    /// The quickest `limit` laps on `track` in `blueprint`, one per driver name, from the
    /// indexed (verified) replays.
    pub fn leaderboard(
        &self,
        track: &str,
        blueprint: &str,
        limit: usize,
    ) -> rusqlite::Result<Vec<LeaderboardRow>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare(
            "SELECT c.name, MIN(c.best_lap_ticks) AS best, \
                    (SELECT c2.replay FROM replay_cars c2 JOIN replays r2 ON r2.id = c2.replay \
                     WHERE r2.track = ?1 AND c2.blueprint = ?2 AND c2.name = c.name \
                     ORDER BY c2.best_lap_ticks, c2.replay LIMIT 1) AS replay \
             FROM replay_cars c JOIN replays r ON r.id = c.replay \
             WHERE r.track = ?1 AND c.blueprint = ?2 AND c.best_lap_ticks IS NOT NULL \
             GROUP BY c.name ORDER BY best, replay LIMIT ?3",
        )?;
        let heads: Vec<(String, i64, i64)> = q
            .query_map(params![track, blueprint, limit as i64], |row| {
                Ok((row.get(0)?, row.get(1)?, row.get(2)?))
            })?
            .collect::<Result<_, _>>()?;
        let mut detail = db.prepare(
            "SELECT c.grid, r.recorded_at FROM replay_cars c JOIN replays r ON r.id = c.replay \
             WHERE c.replay = ?1 AND c.name = ?2 AND c.blueprint = ?3 \
             ORDER BY c.best_lap_ticks LIMIT 1",
        )?;
        heads
            .into_iter()
            .map(|(name, best, replay)| {
                let (grid, recorded_at) = detail
                    .query_row(params![replay, name, blueprint], |row| {
                        Ok((row.get(0)?, row.get(1)?))
                    })?;
                Ok(LeaderboardRow {
                    track: track.into(),
                    blueprint: blueprint.into(),
                    name,
                    lap_ticks: best as u64,
                    replay,
                    grid,
                    recorded_at,
                })
            })
            .collect()
    }

    /// The newest `limit` races, newest first, with their results in place order.
    pub fn recent(&self, limit: usize) -> rusqlite::Result<Vec<RaceRecord>> {
        let db = self.db.lock().expect("the database");
        let mut races = db.prepare(
            "SELECT id, room, track, laps, ended_at FROM races ORDER BY id DESC LIMIT ?1",
        )?;
        let mut results = db.prepare(
            "SELECT car, name, blueprint, place, finished, laps, total_ticks, best_lap_ticks \
             FROM results WHERE race = ?1 ORDER BY place",
        )?;
        let mut laps =
            db.prepare("SELECT ticks FROM laps WHERE race = ?1 AND car = ?2 ORDER BY lap")?;
        let heads: Vec<(i64, String, String, u32, i64)> = races
            .query_map([limit as i64], |row| {
                Ok((
                    row.get(0)?,
                    row.get(1)?,
                    row.get(2)?,
                    row.get(3)?,
                    row.get(4)?,
                ))
            })?
            .collect::<Result<_, _>>()?;
        let mut out = Vec::with_capacity(heads.len());
        for (id, room, track, lap_count, ended_at) in heads {
            let mut rows: Vec<ResultRecord> = results
                .query_map([id], |row| {
                    Ok(ResultRecord {
                        car: row.get(0)?,
                        name: row.get(1)?,
                        blueprint: row.get(2)?,
                        place: row.get(3)?,
                        finished: row.get(4)?,
                        laps: row.get(5)?,
                        total_ticks: row.get::<_, Option<i64>>(6)?.map(|t| t as u64),
                        best_lap_ticks: row.get::<_, Option<i64>>(7)?.map(|t| t as u64),
                        lap_ticks: Vec::new(),
                    })
                })?
                .collect::<Result<_, _>>()?;
            for r in &mut rows {
                r.lap_ticks = laps
                    .query_map(params![id, r.car], |row| row.get::<_, i64>(0))?
                    .map(|t| t.map(|t| t as u64))
                    .collect::<Result<_, _>>()?;
            }
            out.push(RaceRecord {
                room,
                track,
                laps: lap_count,
                ended_at,
                results: rows,
            });
        }
        Ok(out)
    }

    /// The best lap on every track in every car, and who drove it.
    pub fn best_laps(&self) -> rusqlite::Result<Vec<BestLap>> {
        let db = self.db.lock().expect("the database");
        let mut q = db.prepare(
            "SELECT r.track, res.blueprint, res.name, MIN(l.ticks) FROM laps l \
             JOIN races r ON r.id = l.race \
             JOIN results res ON res.race = l.race AND res.car = l.car \
             GROUP BY r.track, res.blueprint ORDER BY r.track, res.blueprint",
        )?;
        q.query_map([], |row| {
            Ok(BestLap {
                track: row.get(0)?,
                blueprint: row.get(1)?,
                name: row.get(2)?,
                lap_ticks: row.get::<_, i64>(3)? as u64,
            })
        })?
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn race(room: &str, best: u64) -> RaceRecord {
        RaceRecord {
            room: room.into(),
            track: "ring".into(),
            laps: 2,
            ended_at: 1_800_000_000,
            results: vec![
                ResultRecord {
                    car: 0,
                    name: "<b>Ada</b>".into(),
                    blueprint: "p917".into(),
                    place: 1,
                    finished: true,
                    laps: 2,
                    total_ticks: Some(best + 9000),
                    best_lap_ticks: Some(best),
                    lap_ticks: vec![9000, best],
                },
                ResultRecord {
                    car: 1,
                    name: "Bob".into(),
                    blueprint: "hatch".into(),
                    place: 2,
                    finished: false,
                    laps: 1,
                    total_ticks: None,
                    best_lap_ticks: Some(12_000),
                    lap_ticks: vec![12_000],
                },
            ],
        }
    }

    #[test]
    fn a_race_reads_back_as_it_was_written() {
        let store = Store::in_memory().unwrap();
        store.record(&race("K7M2Q", 8700)).unwrap();
        assert_eq!(store.recent(10).unwrap(), vec![race("K7M2Q", 8700)]);
    }

    #[test]
    fn best_laps_are_per_track_and_car_across_races() {
        let store = Store::in_memory().unwrap();
        store.record(&race("AAAAA", 8700)).unwrap();
        store.record(&race("BBBBB", 8650)).unwrap();
        let best = store.best_laps().unwrap();
        assert_eq!(best.len(), 2);
        assert_eq!(
            (best[0].blueprint.as_str(), best[0].lap_ticks),
            ("hatch", 12_000)
        );
        assert_eq!(
            (best[1].blueprint.as_str(), best[1].lap_ticks),
            ("p917", 8650)
        );
        // Newest first.
        assert_eq!(store.recent(1).unwrap()[0].room, "BBBBB");
    }

    #[test]
    fn races_survive_reopening_the_file() {
        let dir = std::env::temp_dir().join(format!("hempster-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        Store::open(&dir)
            .unwrap()
            .record(&race("K7M2Q", 8700))
            .unwrap();
        // A new process on the same folder sees the committed race.
        let again = Store::open(&dir).unwrap();
        assert_eq!(again.recent(10).unwrap().len(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
