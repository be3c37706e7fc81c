//! The Hempster server: an axum app that serves the web client, the HTTP API and a WebSocket
//! hub where clients speak [`sim_core::protocol`]. One task per room owns the room: its
//! lobby, and while it races its world ([`session::Session`]), stepped at 120 Hz with
//! snapshots to every member at 60 Hz; each socket task talks to its room through channels
//! and never locks it. Results go to SQLite ([`store`]); bots ([`bot`]) drive over real
//! sockets; the server finds its LAN neighbours over mDNS ([`discovery`]).
//!
//! [`app`] builds the router from an [`AppState`], apart from `main`, so tests run the same
//! server in-process on port 0.

pub mod bot;
pub mod catalog;
pub mod discovery;
pub mod metrics;
pub mod room;
pub mod session;
pub mod socket;
pub mod store;
pub mod web;

use axum::Router;
use axum::extract::{State, WebSocketUpgrade};
use axum::http::header;
use axum::response::{Html, IntoResponse, Json};
use axum::routing::get;
use catalog::Catalog;
use metrics::Metrics;
use room::Rooms;
use std::sync::Arc;
use std::time::Instant;
use store::Store;

/// Limits an operator sets on the command line.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Rooms open at once.
    pub max_rooms: usize,
    /// Players per room, whatever a host asks for.
    pub max_players: u8,
    /// Room clocks run this many times faster than real time: 1 in play; tests race whole
    /// laps in seconds with more.
    pub time_scale: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_rooms: 32,
            max_players: sim_core::protocol::MAX_PLAYERS,
            time_scale: 1.0,
        }
    }
}

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    pub catalog: Arc<Catalog>,
    pub rooms: Rooms,
    pub metrics: Arc<Metrics>,
    pub limits: Limits,
    pub store: Store,
    /// Session tokens handed out, to the client id they stand for: a client that reconnects
    /// with its token is that client again (and gets its parked car back).
    pub sessions: Arc<std::sync::Mutex<std::collections::BTreeMap<u64, u32>>>,
    /// The server's clock starts here: ticks since start are what `Pong` reports.
    pub started: Instant,
    /// LAN discovery, when it runs (`hempster serve` starts it unless `--no-mdns`).
    pub discovery: Option<Arc<discovery::Discovery>>,
    /// The web client's files, and their gzipped copies.
    pub web: web::WebFiles,
    pub gzip: web::GzipCache,
}

impl AppState {
    pub fn new(catalog: Catalog, limits: Limits, store: Store) -> Self {
        AppState {
            catalog: Arc::new(catalog),
            rooms: Rooms::default(),
            metrics: Arc::new(Metrics::default()),
            limits,
            store,
            sessions: Arc::default(),
            started: Instant::now(),
            discovery: None,
            web: web::WebFiles::new(None),
            gzip: web::GzipCache::default(),
        }
    }

    /// 120 Hz ticks since the server started.
    pub fn tick(&self) -> u64 {
        (self.started.elapsed().as_secs_f64() * sim_core::tick::TICK_HZ as f64) as u64
    }
}

/// The whole HTTP surface.
pub fn app(state: AppState) -> Router {
    Router::new()
        .route("/", get(root))
        .route("/ws", get(ws))
        .route("/healthz", get(|| async { "ok" }))
        .route("/metrics", get(metrics_text))
        .route("/api/tracks", get(tracks))
        .route("/api/cars", get(cars))
        .route("/api/rooms", get(rooms))
        .route("/api/results", get(results))
        .route("/api/servers", get(servers))
        .route("/tracks/{file}", get(track_file))
        .fallback(web::serve)
        .with_state(state)
}

/// `GET /tracks/NAME.glb`: a track's glTF file, for the browser's world and picture.
async fn track_file(
    State(state): State<AppState>,
    axum::extract::Path(file): axum::extract::Path<String>,
    headers: axum::http::HeaderMap,
) -> axum::response::Response {
    let bytes = file
        .strip_suffix(".glb")
        .and_then(|name| state.catalog.track_files.get(name));
    match bytes {
        Some(b) => web::file_response(
            &state.gzip,
            &headers,
            &format!("tracks/{file}"),
            // The catalog's tracks do not change while the server runs.
            0,
            "model/gltf-binary",
            b,
        ),
        None => (axum::http::StatusCode::NOT_FOUND, "no such track").into_response(),
    }
}

/// `/`: the web client's page, or, where this server has none (a build without it), a plain
/// page listing the open rooms.
async fn root(
    State(state): State<AppState>,
    headers: axum::http::HeaderMap,
) -> axum::response::Response {
    match state.web.get("index.html") {
        Some(page) => web::file_response(
            &state.gzip,
            &headers,
            "index.html",
            state.web.version("index.html"),
            "text/html; charset=utf-8",
            &page,
        ),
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

async fn ws(State(state): State<AppState>, upgrade: WebSocketUpgrade) -> impl IntoResponse {
    upgrade
        .max_message_size(sim_core::protocol::MAX_CLIENT_FRAME)
        .on_upgrade(move |socket| socket::serve(socket, state))
}

async fn metrics_text(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        state.metrics.render(state.rooms.count()),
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

async fn rooms(State(state): State<AppState>) -> Json<serde_json::Value> {
    let rooms: Vec<_> = state
        .rooms
        .summaries()
        .into_iter()
        .map(|r| {
            serde_json::json!({
                "code": r.code, "track": r.track, "laps": r.laps,
                "players": r.players, "max_players": r.max_players, "racing": r.racing,
            })
        })
        .collect();
    Json(serde_json::Value::Array(rooms))
}
