//! What every handler shares ([`AppState`]) and the limits an operator sets ([`Limits`]).

use crate::catalog::Catalog;
use crate::metrics::Metrics;
use crate::room::Rooms;
use crate::store::Store;
use crate::{discovery, listener, sessions, web};
use std::sync::Arc;
use std::time::Instant;

/// Limits an operator sets on the command line. Each caps what one client, one address or
/// the whole server may hold, so that no client can take the server from the others.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Rooms open at once.
    pub max_rooms: usize,
    /// Players per room, whatever a host asks for.
    pub max_players: u8,
    /// Room clocks run this many times faster than real time: 1 in play; tests race whole
    /// laps in seconds with more.
    pub time_scale: f64,
    /// Rooms one client may have open at once (a room counts against the client that
    /// created it until it closes, parked cars' grace included).
    pub rooms_per_client: usize,
    /// Rooms the clients of one IP address may have open at once.
    pub rooms_per_address: usize,
    /// Spectators one room admits.
    pub max_spectators: usize,
    /// TCP connections open at once, all addresses together; past it a connection is
    /// answered 503 and closed.
    pub max_connections: usize,
    /// TCP connections open at once from one IP address.
    pub connections_per_address: usize,
    /// Hellos one address may send a second, sustained (a burst of four times as many is
    /// taken): raising it lets more clients of one address connect at once, and lets a
    /// token guesser try faster.
    pub hellos_per_second: f64,
    /// A request's headers must arrive within this, from its first byte (slow clients hold
    /// a connection for nothing).
    pub header_timeout: std::time::Duration,
    /// A connection that sends nothing for this long is closed (a WebSocket answers the
    /// server's pings, so only a dead or stuck one falls silent).
    pub idle_timeout: std::time::Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_rooms: 32,
            max_players: sim_core::protocol::MAX_PLAYERS,
            time_scale: 1.0,
            rooms_per_client: 2,
            rooms_per_address: 4,
            max_spectators: 16,
            max_connections: 1024,
            connections_per_address: 256,
            hellos_per_second: 16.0,
            header_timeout: std::time::Duration::from_secs(10),
            idle_timeout: std::time::Duration::from_secs(60),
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
    /// Every race's replay, indexed in the store (none kept unless [`AppState::keep_replays`]).
    pub archive: crate::replays::Archive,
    /// Session tokens handed out, and the hellos each address sent: a client that
    /// reconnects with its token is that client again (and gets its parked car back).
    pub sessions: sessions::Sessions,
    /// TCP connections open, by address (the accept loop's caps).
    pub gate: listener::Gate,
    /// The server's clock starts here: ticks since start are what `Pong` reports.
    pub started: Instant,
    /// LAN discovery, when it runs (`hempster serve` starts it unless `--no-mdns`).
    pub discovery: Option<Arc<discovery::Discovery>>,
    /// The experiments folder (`*.toml`, read when asked for: a researcher may edit one
    /// while the server runs).
    pub experiments: std::path::PathBuf,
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
            archive: crate::replays::Archive::none(store.clone()),
            store,
            sessions: sessions::Sessions::default(),
            gate: listener::Gate::default(),
            started: Instant::now(),
            discovery: None,
            experiments: std::path::PathBuf::from("experiments"),
            web: web::WebFiles::new(None),
            gzip: web::GzipCache::default(),
        }
    }

    /// Keeps every race's replay in `dir` (see [`crate::replays::Archive`]).
    pub fn keep_replays(
        &mut self,
        dir: std::path::PathBuf,
        retention: crate::replays::Retention,
    ) -> anyhow::Result<()> {
        self.archive = crate::replays::Archive::open(dir, self.store.clone(), retention)?;
        Ok(())
    }

    /// 120 Hz ticks since the server started.
    pub fn tick(&self) -> u64 {
        (self.started.elapsed().as_secs_f64() * sim_core::tick::TICK_HZ as f64) as u64
    }
}
