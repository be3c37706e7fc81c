//! The experiments a server offers: the `*.toml` files in its experiments folder
//! (`experiments/` by default), each checked against the tracks and cars of its catalog; a
//! headless run of one with the stand-in participant (`hempster experiment run`); a recorded
//! run raced again to verify it and take its measures; and the measures as the results
//! CSV.
//!
//! - [`api`]: `/api/experiments`, a run's submission and the results CSV.

pub mod api;

use crate::catalog::Catalog;
use crate::store::{ExperimentRunRecord, MeasureRecord};
use serde::Serialize;
use sim_core::autopilot::StandIn;
use sim_core::blueprint::builtin_car;
use sim_core::experiment::{Experiment, Run, RunResults, parse, rerun};
use sim_core::race::Driver;
use sim_core::replay::{Replay, TrackRef};
use sim_core::tick::TICK_HZ;
use std::path::{Path, PathBuf};

/// An experiment file as the lists show it: its name (the file's stem) and what it is, or
/// why it is refused.
#[derive(Clone, Debug)]
pub struct Listed {
    pub name: String,
    pub file: PathBuf,
    pub experiment: Result<Experiment, String>,
}

/// An experiment as `/api/experiments` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentInfo {
    pub name: String,
    pub title: String,
    pub track: String,
    pub car: String,
    pub duration_s: f64,
    pub conditions: Vec<String>,
    pub events: usize,
    pub detection: bool,
}

impl ExperimentInfo {
    pub fn of(name: &str, e: &Experiment) -> ExperimentInfo {
        ExperimentInfo {
            name: name.to_string(),
            title: e.title.clone(),
            track: e.track.clone(),
            car: e.car.clone(),
            duration_s: e.duration_s,
            conditions: e.conditions.iter().map(|c| c.name.clone()).collect(),
            events: e.events.len(),
            detection: e.detection.is_some(),
        }
    }
}

/// Whether `name` may name an experiment: letters, digits, `_` and `-`, 1 to 64 of them (it
/// is a file name in a URL).
pub fn valid_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// Reads and checks experiment file `file` against `catalog`.
pub fn load_file(file: &Path, catalog: &Catalog) -> Result<Experiment, String> {
    load_source(file, catalog).map(|(e, _)| e)
}

/// [`load_file`], with the file's text.
pub fn load_source(file: &Path, catalog: &Catalog) -> Result<(Experiment, String), String> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| format!("{}: error: cannot read: {e}", file.display()))?;
    let tracks: Vec<&str> = catalog.tracks.iter().map(|t| t.name.as_str()).collect();
    let cars: Vec<&str> = catalog.cars.iter().map(|c| c.name.as_str()).collect();
    let e = parse(&file.display().to_string(), &text, &tracks, &cars)?;
    Ok((e, text))
}

/// Experiment `name` in `dir`.
pub fn load(dir: &Path, name: &str, catalog: &Catalog) -> Result<Experiment, String> {
    if !valid_name(name) {
        return Err(format!("`{name}` is not an experiment's name"));
    }
    let file = dir.join(format!("{name}.toml"));
    if !file.is_file() {
        let known: Vec<String> = list(dir, catalog).into_iter().map(|l| l.name).collect();
        return Err(format!(
            "no experiment `{name}` in {} (there are: {})",
            dir.display(),
            known.join(", ")
        ));
    }
    load_file(&file, catalog)
}

/// Every `*.toml` in `dir`, by name, each loaded or with its error.
pub fn list(dir: &Path, catalog: &Catalog) -> Vec<Listed> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    files
        .into_iter()
        .filter_map(|file| {
            let name = file.file_stem()?.to_string_lossy().into_owned();
            valid_name(&name).then(|| Listed {
                experiment: load_file(&file, catalog),
                name,
                file,
            })
        })
        .collect()
}

/// Runs experiment `name` headless under `condition` with the stand-in participant
/// reacting `reaction_ms` late, to its end; with its replay (a study's run of `participant`)
/// when `record`.
pub fn run_stand_in(
    name: &str,
    experiment: &Experiment,
    condition: &str,
    reaction_ms: u32,
    catalog: &Catalog,
    record: bool,
) -> Result<(RunResults, Option<Replay>), String> {
    let (track, digest) = catalog
        .track_with_digest(&experiment.track)
        .ok_or_else(|| format!("no track `{}`", experiment.track))?;
    let car = builtin_car(&experiment.car)?;
    let traffic = builtin_car(&experiment.traffic.car)?;
    let driver = Driver::StandIn(StandIn {
        reaction: (reaction_ms as u64 * TICK_HZ as u64 + 500) / 1000,
        ..StandIn::default()
    });
    let mut run = Run::new(experiment, condition, driver, &track, &car, &traffic)?;
    if record {
        let track = TrackRef {
            name: experiment.track.clone(),
            digest,
        };
        run.record(track, "autopilot", crate::unix_now());
    }
    while !run.is_over() {
        run.step();
    }
    let replay = run.replay(name);
    Ok((run.results(), replay))
}

/// Races a recorded run again under the experiment it names (in `dir`): its measures, or
/// why it is not a faithful run of that experiment.
pub fn verify(
    dir: &Path,
    replay: &Replay,
    catalog: &Catalog,
) -> Result<(Experiment, RunResults), String> {
    let study = replay
        .study
        .as_ref()
        .ok_or("the replay is not a run of an experiment")?;
    let experiment = load(dir, &study.experiment, catalog)?;
    let (track, digest) = catalog
        .track_with_digest(&experiment.track)
        .ok_or_else(|| format!("no track `{}`", experiment.track))?;
    let car = builtin_car(&experiment.car)?;
    let traffic = builtin_car(&experiment.traffic.car)?;
    let results = rerun(&experiment, replay, &track, digest, &car, &traffic)?;
    Ok((experiment, results))
}

/// A run's measures as rows: the run's (event empty) and each event's, each measure by the
/// name the CSV and `--json` give it; a yes or no as 1 or 0, a missing one as None.
pub fn measure_records(results: &RunResults) -> Vec<MeasureRecord> {
    let rows = |event: &str, onset_s: Option<f64>, value: serde_json::Value| {
        let map = value.as_object().cloned().unwrap_or_default();
        map.into_iter()
            .filter(|(k, _)| k != "event" && k != "onset_s")
            .map(|(measure, v)| MeasureRecord {
                event: event.to_string(),
                onset_s,
                value: match v {
                    serde_json::Value::Bool(b) => Some(if b { 1.0 } else { 0.0 }),
                    v => v.as_f64(),
                },
                measure,
            })
            .collect::<Vec<_>>()
    };
    let mut out = rows(
        "",
        None,
        serde_json::to_value(&results.run).unwrap_or_default(),
    );
    for e in &results.events {
        out.extend(rows(
            &e.event,
            Some(e.onset_s),
            serde_json::to_value(e).unwrap_or_default(),
        ));
    }
    if let Some(d) = &results.detection {
        out.extend(rows("", None, serde_json::to_value(d).unwrap_or_default()));
    }
    out
}

/// The header of the results CSV: one row per run and measure (long format, for R's
/// `tidyr` or pandas' `pivot`).
pub const CSV_HEADER: &str =
    "experiment,run,participant,condition,recorded_at,replay,event,onset_s,measure,value";

/// `runs` as the results CSV, header first.
pub fn results_csv(runs: &[ExperimentRunRecord]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    let num = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v}"));
    for r in runs {
        for m in &r.measures {
            let fields = [
                csv_field(&r.experiment),
                r.id.to_string(),
                csv_field(&r.participant),
                csv_field(&r.condition),
                r.recorded_at.to_string(),
                r.replay.map_or_else(String::new, |id| id.to_string()),
                csv_field(&m.event),
                num(m.onset_s),
                csv_field(&m.measure),
                num(m.value),
            ];
            out.push_str(&fields.join(","));
            out.push('\n');
        }
    }
    out
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180); a
/// leading `=`, `+`, `-` or `@` is prefixed with `'` so that a spreadsheet does not run it.
fn csv_field(text: &str) -> String {
    let text = if text.starts_with(['=', '+', '-', '@']) {
        format!("'{text}")
    } else {
        text.to_string()
    };
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_field_with_a_comma_quote_or_formula_is_quoted_or_defused() {
        assert_eq!(csv_field("P1"), "P1");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("=1+1"), "'=1+1");
    }
}
