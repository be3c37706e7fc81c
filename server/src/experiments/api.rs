//! The experiments over HTTP: `GET /api/experiments` lists them (and the files refused, with
//! why), `GET /api/experiments/NAME` gives one as JSON for the browser that runs it,
//! `POST /api/experiments/NAME/runs` takes a recorded run, races it again under the
//! experiment and keeps its measures (and its replay), and
//! `GET /api/experiments/NAME/results.csv` gives every run's measures.

use crate::AppState;
use crate::replays::UPLOAD;
use crate::replays::api::{MAX_UPLOAD_BYTES, MAX_UPLOAD_CAR_MINUTES, RACING, blocking, error};
use crate::store::ExperimentRunRecord;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Json, Response};
use axum::routing::{get, post};
use serde_json::json;
use sim_core::replay::Replay;

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/experiments", get(list))
        .route("/api/experiments/{name}", get(one))
        .route(
            "/api/experiments/{name}/runs",
            post(submit).layer(DefaultBodyLimit::max(MAX_UPLOAD_BYTES)),
        )
        .route("/api/experiments/{name}/results.csv", get(results_csv))
}

/// `GET /api/experiments`: `experiments`, each with its name, title, track, car, duration,
/// conditions, number of events, whether it has a detection task and how many runs are
/// kept; and `refused`, the files that do not load, each with its error.
async fn list(State(state): State<AppState>) -> Response {
    let dir = state.experiments.clone();
    let catalog = state.catalog.clone();
    let store = state.store.clone();
    let listed = blocking(move || {
        let counts = store.experiment_run_counts()?;
        Ok((super::list(&dir, &catalog), counts))
    })
    .await;
    let (listed, counts) = match listed {
        Ok(v) => v,
        Err(response) => return response,
    };
    let runs = |name: &str| counts.iter().find(|(n, _)| n == name).map_or(0, |c| c.1);
    let mut experiments = Vec::new();
    let mut refused = Vec::new();
    for l in listed {
        match &l.experiment {
            Ok(e) => {
                let mut info =
                    serde_json::to_value(super::ExperimentInfo::of(&l.name, e)).unwrap_or_default();
                info["runs"] = json!(runs(&l.name));
                experiments.push(info);
            }
            Err(why) => refused.push(json!({ "name": l.name, "error": why })),
        }
    }
    Json(json!({ "experiments": experiments, "refused": refused })).into_response()
}

/// `GET /api/experiments/NAME`: `experiment` (the file as JSON, every default filled in),
/// `source` (the file's text, which the browser reads with the same parser, so that its run
/// names the same digest) and `digest`, which a run's replay must name; 404 for no such
/// experiment, 422 with the error for one that does not load.
async fn one(State(state): State<AppState>, Path(name): Path<String>) -> Response {
    if !super::valid_name(&name) {
        return error(StatusCode::NOT_FOUND, "no such experiment");
    }
    let file = state.experiments.join(format!("{name}.toml"));
    if !file.is_file() {
        return error(StatusCode::NOT_FOUND, format!("no experiment `{name}`"));
    }
    match super::load_source(&file, &state.catalog) {
        Ok((e, source)) => Json(json!({
            "name": name,
            "digest": format!("{:016x}", e.digest()),
            "experiment": e,
            "source": source,
        }))
        .into_response(),
        Err(why) => error(StatusCode::UNPROCESSABLE_ENTITY, why),
    }
}

/// `POST /api/experiments/NAME/runs` with a recorded run (a replay file) as the body: raced
/// again under the experiment (see `sim_core::experiment::rerun`); when it is a faithful run
/// its measures are stored and its replay kept (201: `run`, `replay` and the measures), else
/// 422 with the reason.
async fn submit(State(state): State<AppState>, Path(name): Path<String>, body: Bytes) -> Response {
    let replay = match Replay::decode(&body) {
        Ok(r) => r,
        Err(e) => return error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
    };
    let Some(study) = replay.study.clone() else {
        return error(
            StatusCode::UNPROCESSABLE_ENTITY,
            "the replay is not a run of an experiment",
        );
    };
    if study.experiment != name {
        return error(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!(
                "the replay is a run of `{}`, not of `{name}`",
                study.experiment
            ),
        );
    }
    let participant = match sim_core::protocol::clean_name(&study.participant) {
        Ok(p) => p,
        Err(e) => {
            return error(
                StatusCode::UNPROCESSABLE_ENTITY,
                format!("the participant's id: {e}"),
            );
        }
    };
    let car_minutes = replay.cars.len() as f64 * replay.duration_s() / 60.0;
    if car_minutes > MAX_UPLOAD_CAR_MINUTES {
        return error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "the run is {car_minutes:.0} car-minutes of driving; this server races at most \
                 {MAX_UPLOAD_CAR_MINUTES:.0} again for a submission"
            ),
        );
    }
    let Ok(_permit) = RACING.acquire().await else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "shutting down");
    };
    let dir = state.experiments.clone();
    let catalog = state.catalog.clone();
    let archive = state.archive.clone();
    let store = state.store.clone();
    let verdict = blocking(move || {
        let (_, results) = match super::verify(&dir, &replay, &catalog) {
            Ok(v) => v,
            Err(why) => return Ok(Err(why)),
        };
        let kept = if archive.is_kept() {
            Some(archive.save(&replay, "", UPLOAD)?)
        } else {
            None
        };
        let record = ExperimentRunRecord {
            id: 0,
            experiment: study.experiment.clone(),
            participant,
            condition: study.condition.clone(),
            replay: kept,
            recorded_at: replay.recorded_at as i64,
            measures: super::measure_records(&results),
        };
        let id = store.add_experiment_run(&record)?;
        Ok(Ok((id, kept, results)))
    })
    .await;
    match verdict {
        Ok(Ok((id, replay, results))) => (
            StatusCode::CREATED,
            Json(json!({
                "run": id,
                "replay": replay,
                "condition": results.condition,
                "measures": {
                    "run": results.run,
                    "events": results.events,
                    "detection": results.detection,
                },
            })),
        )
            .into_response(),
        Ok(Err(why)) => error(StatusCode::UNPROCESSABLE_ENTITY, why),
        Err(response) => response,
    }
}

/// `GET /api/experiments/NAME/results.csv`: one row per run and measure (see
/// [`super::CSV_HEADER`]), oldest run first.
async fn results_csv(State(state): State<AppState>, Path(name): Path<String>) -> Response {
    if !super::valid_name(&name) {
        return error(StatusCode::NOT_FOUND, "no such experiment");
    }
    let store = state.store.clone();
    let n = name.clone();
    match blocking(move || Ok(store.experiment_runs(&n)?)).await {
        Ok(runs) => (
            [
                (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{name}-results.csv\""),
                ),
            ],
            super::results_csv(&runs),
        )
            .into_response(),
        Err(response) => response,
    }
}
