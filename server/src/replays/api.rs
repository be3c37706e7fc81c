//! The replays over HTTP: `GET /api/replays` lists them, `GET /replays/ID` downloads one,
//! `POST /api/replays` takes a replay raced elsewhere (a browser's local race), races it
//! again and keeps it only when it verifies, `GET /api/replays/ID/laps` gives its lap
//! summary, and `GET /api/leaderboard?track=&car=` gives the best laps of the verified
//! replays.

use crate::AppState;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Json, Response};
use axum::routing::get;
use serde::Deserialize;
use serde_json::json;
use sim_core::replay::Replay;
use sim_core::tick::seconds;

/// The largest replay upload taken, bytes: a 16-car local race of an hour at 2 KB a
/// car-minute is 2 MB. Larger is refused with 413 before it is read whole.
pub const MAX_UPLOAD_BYTES: usize = 4 << 20;
/// The most racing an upload may ask to be raced again, car-minutes (16 cars for half an
/// hour: well under a minute of one core).
pub const MAX_UPLOAD_CAR_MINUTES: f64 = 480.0;
/// Replays listed at most by one `GET /api/replays`.
pub const MAX_LISTED: usize = 200;
/// Rows of one leaderboard.
pub const LEADERBOARD_ROWS: usize = 20;

/// One replay is raced again at a time (an upload's check, a lap summary): each takes a core
/// for seconds.
pub(crate) static RACING: tokio::sync::Semaphore = tokio::sync::Semaphore::const_new(1);

pub fn routes() -> Router<AppState> {
    Router::new()
        .route(
            "/api/replays",
            get(list)
                .post(upload)
                .layer(DefaultBodyLimit::max(MAX_UPLOAD_BYTES)),
        )
        .route("/replays/{file}", get(download))
        .route("/api/replays/{id}/laps", get(laps))
        .route("/api/leaderboard", get(leaderboard))
}

pub(crate) fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({ "error": message.into() }))).into_response()
}

/// Runs `f` on the blocking pool; a failure is a 500 saying why.
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> anyhow::Result<T> + Send + 'static,
) -> Result<T, Response> {
    match tokio::task::spawn_blocking(f).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}"))),
        Err(e) => Err(error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())),
    }
}

#[derive(Deserialize)]
struct ListQuery {
    track: Option<String>,
    limit: Option<usize>,
}

/// `GET /api/replays[?track=NAME][&limit=N]`: the newest replays first, each with its cars
/// (name, blueprint, driver, place, best lap) and a `url` to download it.
async fn list(State(state): State<AppState>, Query(q): Query<ListQuery>) -> Response {
    let store = state.store.clone();
    let limit = q.limit.unwrap_or(50).min(MAX_LISTED);
    let rows = blocking(move || Ok(store.replays(limit, q.track.as_deref())?)).await;
    match rows {
        Ok(rows) => {
            let list: Vec<_> = rows
                .into_iter()
                .map(|r| {
                    json!({
                        "id": r.id,
                        "url": format!("/replays/{}.hrp", r.id),
                        "source": r.source,
                        "room": r.room,
                        "track": r.track,
                        "laps": r.laps,
                        "recorded_at": r.recorded_at,
                        "duration_s": seconds(r.duration_ticks),
                        "bytes": r.bytes,
                        "cars": r.cars.iter().map(|c| json!({
                            "grid": c.grid,
                            "name": c.name,
                            "blueprint": c.blueprint,
                            "driver": c.driver,
                            "place": c.place,
                            "finished": c.finished,
                            "best_lap_s": c.best_lap_ticks.map(seconds),
                        })).collect::<Vec<_>>(),
                    })
                })
                .collect();
            Json(json!({ "replays": list })).into_response()
        }
        Err(response) => response,
    }
}

/// `GET /replays/ID` (or `ID.hrp`): the replay file.
async fn download(State(state): State<AppState>, Path(file): Path<String>) -> Response {
    let Ok(id) = file.strip_suffix(".hrp").unwrap_or(&file).parse::<i64>() else {
        return error(StatusCode::NOT_FOUND, "no such replay");
    };
    let archive = state.archive.clone();
    match blocking(move || archive.read(id)).await {
        Ok(Some(bytes)) => (
            [
                (header::CONTENT_TYPE, "application/octet-stream".to_string()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"hempster-{id}.hrp\""),
                ),
            ],
            bytes,
        )
            .into_response(),
        Ok(None) => error(StatusCode::NOT_FOUND, format!("no replay {id}")),
        Err(response) => response,
    }
}

/// `GET /api/replays/ID/laps`: every car's laps (see `sim_core::replay::laps_json`), from
/// racing the replay again the first time it is asked for, then kept beside the file.
async fn laps(State(state): State<AppState>, Path(id): Path<String>) -> Response {
    let Ok(id) = id.parse::<i64>() else {
        return error(StatusCode::NOT_FOUND, "no such replay");
    };
    let archive = state.archive.clone();
    let path = match blocking(move || archive.laps_path(id)).await {
        Ok(Some(path)) => path,
        Ok(None) => return error(StatusCode::NOT_FOUND, format!("no replay {id}")),
        Err(response) => return response,
    };
    let json = |text: Vec<u8>| ([(header::CONTENT_TYPE, "application/json")], text).into_response();
    if let Ok(text) = tokio::fs::read(&path).await {
        return json(text);
    }
    let Ok(_permit) = RACING.acquire().await else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "shutting down");
    };
    let (catalog, archive) = (state.catalog.clone(), state.archive.clone());
    let made = blocking(move || {
        // Another request may have made it while this one waited.
        if let Ok(text) = std::fs::read(&path) {
            return Ok(Ok(text));
        }
        let Some(bytes) = archive.read(id)? else {
            anyhow::bail!("replay {id} went while its laps were asked for");
        };
        let summary = Replay::decode(&bytes).and_then(|replay| {
            let mut player = super::replayer(&*catalog, std::sync::Arc::new(replay))?;
            player.keep_checkpoints(false);
            sim_core::replay::laps_json(&mut player)
        });
        Ok(match summary {
            Ok(v) => {
                let text = v.to_string().into_bytes();
                super::write_atomically(&path, &text)?;
                Ok(text)
            }
            Err(e) => Err(e),
        })
    })
    .await;
    match made {
        Ok(Ok(text)) => json(text),
        Ok(Err(e)) => error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
        Err(response) => response,
    }
}

/// `POST /api/replays` with a replay file as the body: raced again on this server's track
/// and cars; kept (201, its id and best laps) only when every keyframe and the results
/// match. A file that cannot be read, names a track or car this server lacks, or was
/// edited, is refused with the reason (422).
async fn upload(State(state): State<AppState>, body: Bytes) -> Response {
    if !state.archive.is_kept() {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            "this server keeps no replays",
        );
    }
    let replay = match Replay::decode(&body) {
        Ok(r) => r,
        Err(e) => return error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
    };
    let car_minutes = replay.cars.len() as f64 * replay.duration_s() / 60.0;
    if car_minutes > MAX_UPLOAD_CAR_MINUTES {
        return error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "the replay is {car_minutes:.0} car-minutes of racing; this server races at most \
                 {MAX_UPLOAD_CAR_MINUTES:.0} again for an upload"
            ),
        );
    }
    let Ok(_permit) = RACING.acquire().await else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "shutting down");
    };
    let catalog = state.catalog.clone();
    let archive = state.archive.clone();
    let verdict = blocking(move || {
        Ok(match super::verify(&*catalog, &replay) {
            Ok(v) => Ok((archive.save(&replay, "", super::UPLOAD)?, v, replay)),
            Err(e) => Err(e),
        })
    })
    .await;
    match verdict {
        Ok(Ok((id, verified, replay))) => {
            let best: Vec<_> = replay
                .best_laps()
                .into_iter()
                .map(|(k, ticks)| {
                    let car = &replay.cars[k as usize];
                    json!({
                        "grid": k + 1,
                        "name": car.name,
                        "blueprint": car.blueprint,
                        "lap_s": seconds(ticks),
                    })
                })
                .collect();
            (
                StatusCode::CREATED,
                Json(json!({
                    "id": id,
                    "url": format!("/replays/{id}.hrp"),
                    "verified_ticks": verified.ticks,
                    "best_laps": best,
                })),
            )
                .into_response()
        }
        Ok(Err(e)) => error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
        Err(response) => response,
    }
}

#[derive(Deserialize)]
struct BoardQuery {
    track: Option<String>,
    car: Option<String>,
}

/// `GET /api/leaderboard?track=NAME&car=NAME`: the quickest lap of each driver on that track
/// in that car, from verified replays only, with the replay it is in.
async fn leaderboard(State(state): State<AppState>, Query(q): Query<BoardQuery>) -> Response {
    let (Some(track), Some(car)) = (q.track, q.car) else {
        return error(
            StatusCode::BAD_REQUEST,
            "name a track and a car: /api/leaderboard?track=ring&car=hatch",
        );
    };
    let store = state.store.clone();
    let (t, c) = (track.clone(), car.clone());
    match blocking(move || Ok(store.leaderboard(&t, &c, LEADERBOARD_ROWS)?)).await {
        Ok(rows) => {
            let laps: Vec<_> = rows
                .into_iter()
                .map(|r| {
                    json!({
                        "name": r.name,
                        "lap_s": seconds(r.lap_ticks),
                        "lap_ticks": r.lap_ticks,
                        "replay": r.replay,
                        "url": format!("/replays/{}.hrp", r.replay),
                        "grid": r.grid,
                        "recorded_at": r.recorded_at,
                    })
                })
                .collect();
            Json(json!({ "track": track, "car": car, "laps": laps })).into_response()
        }
        Err(response) => response,
    }
}
