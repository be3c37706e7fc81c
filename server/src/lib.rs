//! The Hempster server: an axum app that serves the web client, the HTTP API and a WebSocket
//! hub where clients speak [`sim_core::protocol`]. One task per room owns the room: its
//! lobby, and while it races its world ([`session::Session`]), stepped at 120 Hz with
//! snapshots to every member at 60 Hz; each socket task talks to its room through channels
//! and never locks it. Results go to SQLite ([`store`]); bots ([`bot`]) drive over real
//! sockets; the server finds its LAN neighbours over mDNS ([`discovery`]).
//!
//! [`app`] builds the router from an [`AppState`], apart from `main`, and
//! [`listener::serve`] runs it behind the server's own accept loop (connection caps, header
//! and idle timeouts), so tests run the same server in-process on port 0.
//!
//! - [`socket`]: one WebSocket connection, its handshake and phase.
//! - [`room`]: the rooms, one task each; [`session`]: a race as a room runs it.
//! - [`sessions`]: session tokens and the hello rate per address.
//! - [`budget`]: rooms' tick times, and the share of the CPU each may take.
//! - [`listener`]: the accept loop; [`web`]: the web client's files.
//! - [`state`]: what every handler shares, and the operator's limits.
//! - [`store`]: results in SQLite; [`catalog`]: tracks and cars; [`metrics`]: `/metrics`.
//! - [`replays`]: every race's replay kept, listed, downloaded, uploaded and verified, and the
//!   leaderboard of verified laps.
//! - [`experiments`]: the experiment files offered, and headless runs of them.
//! - [`bot`]: autopilot clients over real sockets; [`discovery`]: LAN neighbours (mDNS).

pub mod bot;
pub mod budget;
pub mod catalog;
pub mod discovery;
pub mod experiments;
pub mod listener;
pub mod metrics;
pub mod replays;
pub mod room;
pub mod session;
pub mod sessions;
pub mod socket;
pub mod state;
pub mod store;
pub mod web;

pub use state::{AppState, Limits};

use axum::Router;
use axum::extract::{ConnectInfo, State, WebSocketUpgrade};
use axum::http::header;
use axum::response::{Html, IntoResponse, Json};
use axum::routing::get;

/// The whole HTTP surface.
pub fn app(state: AppState) -> Router {
    Router::new()
        .route("/", get(root))
        .route("/ws", get(ws))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics_text))
        .route("/api/tracks", get(tracks))
        .route("/api/cars", get(cars))
        .route("/api/rooms", get(rooms))
        .route("/api/results", get(results))
        .route("/api/servers", get(servers))
        .route("/tracks/{file}", get(track_file))
        .route("/cars/{file}", get(car_file))
        .merge(replays::api::routes())
        .merge(experiments::api::routes())
        .fallback(web::serve)
        .with_state(state)
}

/// `GET /tracks/NAME.glb`: a track's glTF file, for the browser's world and picture.
async fn track_file(
    State(state): State<AppState>,
    axum::extract::Path(file): axum::extract::Path<String>,
    headers: axum::http::HeaderMap,
) -> axum::response::Response {
    let files = &state.catalog.track_files;
    glb_file(&state, &headers, "tracks", &file, files, "no such track").await
}

/// `GET /cars/NAME.glb`: a car model's glTF file, for the browser's picture.
async fn car_file(
    State(state): State<AppState>,
    axum::extract::Path(file): axum::extract::Path<String>,
    headers: axum::http::HeaderMap,
) -> axum::response::Response {
    let files = &state.catalog.model_files;
    glb_file(&state, &headers, "cars", &file, files, "no such car model").await
}

/// `file` (`NAME.glb`) of `files`, served from `folder/` (gzipped where the browser
/// takes it), or 404 saying `missing`.
async fn glb_file(
    state: &AppState,
    headers: &axum::http::HeaderMap,
    folder: &str,
    file: &str,
    files: &std::collections::BTreeMap<String, bytes::Bytes>,
    missing: &'static str,
) -> axum::response::Response {
    match file.strip_suffix(".glb").and_then(|name| files.get(name)) {
        Some(b) => {
            web::file_response(
                &state.gzip,
                headers,
                &format!("{folder}/{file}"),
                // The catalog's files do not change while the server runs.
                0,
                "model/gltf-binary",
                b.clone(),
            )
            .await
        }
        None => (axum::http::StatusCode::NOT_FOUND, missing).into_response(),
    }
}

/// `/`: the web client's page, or, where this server has none (a build without it), a plain
/// page listing the open rooms.
async fn root(
    State(state): State<AppState>,
    headers: axum::http::HeaderMap,
) -> axum::response::Response {
    match state.web.get("index.html").await {
        Some((version, page)) => {
            web::file_response(
                &state.gzip,
                &headers,
                "index.html",
                version,
                "text/html; charset=utf-8",
                page,
            )
            .await
        }
        None => index(State(state)).await.into_response(),
    }
}

/// The plain page listing the open rooms, names escaped.
async fn index(State(state): State<AppState>) -> Html<String> {
    let rooms = state.rooms.summaries();
    let mut html =
        String::from("<!doctype html><meta charset=utf-8><title>Hempster</title><h1>Hempster</h1>");
    if rooms.is_empty() {
        html.push_str("<p>No rooms are open.</p>");
    } else {
        html.push_str("<ul>");
        for r in rooms {
            html.push_str(&format!(
                "<li>{} on {} ({}/{} players)</li>",
                escape(&r.code),
                escape(&r.track),
                r.players,
                r.max_players
            ));
        }
        html.push_str("</ul>");
    }
    Html(html)
}

/// Seconds since 1970 (UTC) now; 0 if the clock is before it.
pub fn unix_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// Minimal HTML escaping for text nodes.
pub fn escape(text: &str) -> String {
    text.chars()
        .map(|c| match c {
            '<' => "&lt;".to_string(),
            '>' => "&gt;".to_string(),
            '&' => "&amp;".to_string(),
            '"' => "&quot;".to_string(),
            '\'' => "&#39;".to_string(),
            c => c.to_string(),
        })
        .collect()
}

/// The WebSocket handshake. A frame whose header says it is larger than the protocol's
/// client limit is refused as soon as the header is read, before its payload.
async fn ws(
    State(state): State<AppState>,
    ConnectInfo(peer): ConnectInfo<std::net::SocketAddr>,
    upgrade: WebSocketUpgrade,
) -> impl IntoResponse {
    let limit = sim_core::protocol::MAX_CLIENT_FRAME;
    upgrade
        .max_frame_size(limit)
        .max_message_size(limit)
        // Client frames are small: a small read buffer keeps idle sockets cheap.
        .read_buffer_size(4 * 1024)
        .on_upgrade(move |socket| socket::serve(socket, state, peer))
}

/// `/healthz`: `ok`, or 503 with the reason while results cannot be stored.
async fn healthz(State(state): State<AppState>) -> axum::response::Response {
    match state.store.failure() {
        None => "ok".into_response(),
        Some(why) => (
            axum::http::StatusCode::SERVICE_UNAVAILABLE,
            format!("storing results fails: {why}"),
        )
            .into_response(),
    }
}

async fn metrics_text(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, crate::metrics::CONTENT_TYPE)],
        state.metrics.render(
            state.rooms.count(),
            state.gate.open(),
            state.store.failure().is_none(),
        ),
    )
}

async fn tracks(State(state): State<AppState>) -> Json<serde_json::Value> {
    Json(serde_json::to_value(&state.catalog.tracks).expect("plain data"))
}

async fn cars(State(state): State<AppState>) -> Json<serde_json::Value> {
    Json(serde_json::to_value(&state.catalog.cars).expect("plain data"))
}

/// The newest races with their results, and the best lap per track and car.
async fn results(State(state): State<AppState>) -> impl IntoResponse {
    let store = state.store.clone();
    let read = tokio::task::spawn_blocking(move || {
        Ok::<_, rusqlite::Error>((store.recent(20)?, store.best_laps()?))
    })
    .await;
    match read {
        Ok(Ok((races, best))) => {
            Json(serde_json::json!({ "races": races, "best_laps": best })).into_response()
        }
        Ok(Err(e)) => (
            axum::http::StatusCode::INTERNAL_SERVER_ERROR,
            format!("database: {e}"),
        )
            .into_response(),
        Err(e) => (axum::http::StatusCode::INTERNAL_SERVER_ERROR, e.to_string()).into_response(),
    }
}

/// The other servers this one hears on the LAN (empty when discovery is off).
async fn servers(State(state): State<AppState>) -> Json<serde_json::Value> {
    let peers = state
        .discovery
        .as_ref()
        .map(|d| d.peers())
        .unwrap_or_default();
    Json(serde_json::to_value(peers).expect("plain data"))
}

/// The open rooms, with their current (or last) race's tick times (p50 and p99 in ms, the
/// ticks they cover and how many overran the tick period) and the size of its input log.
async fn rooms(State(state): State<AppState>) -> Json<serde_json::Value> {
    let rooms: Vec<_> = state
        .rooms
        .handles()
        .into_iter()
        .map(|h| {
            let r = h.summary();
            let race = h.stats.lock().expect("the room's race stats").clone();
            let stats = &race.ticks;
            let ms = |q: f64| stats.quantile(q).map(|s| s * 1e3);
            serde_json::json!({
                "code": r.code, "track": r.track, "laps": r.laps,
                "players": r.players, "max_players": r.max_players, "racing": r.racing,
                "ticks": stats.ticks(), "tick_p50_ms": ms(0.5), "tick_p99_ms": ms(0.99),
                "tick_max_ms": stats.max() * 1e3, "tick_overruns": stats.overruns,
                "input_log_bytes": race.input_log_bytes,
            })
        })
        .collect();
    Json(serde_json::Value::Array(rooms))
}
