//! What `/metrics` tells: the server's counters, gauges and histograms in a
//! `prometheus-client` registry, encoded as OpenMetrics text (which Prometheus scrapes).
//! Every name has the prefix `hempster_`; counters end in `_total`.

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// Tick durations, s: 50 µs to 10 ms (the target is 2 ms at p99 for 64 cars).
const TICK_BOUNDS: [f64; 8] = [
    0.000_05, 0.000_1, 0.000_2, 0.000_5, 0.001, 0.002, 0.005, 0.01,
];
/// Snapshot sizes, bytes.
const SNAPSHOT_BOUNDS: [f64; 7] = [64.0, 128.0, 256.0, 512.0, 1024.0, 4096.0, 16384.0];

/// The server's metrics. The handles share their values with the registry, so a socket or a
/// room counts on its own handle and `/metrics` reads them all.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    /// One room tick: physics, race rules, and the snapshot when one is due, s.
    pub tick_seconds: Histogram,
    /// Snapshot frames as sent (header and the packed cars), bytes.
    pub snapshot_bytes: Histogram,
    /// WebSocket connections accepted.
    pub connections: Counter,
    /// WebSocket clients connected now.
    pub clients: Gauge,
    pub frames_in: Counter,
    pub frames_out: Counter,
    pub bytes_in: Counter,
    pub bytes_out: Counter,
    /// Frames refused by the protocol checks.
    pub protocol_errors: Counter,
    /// TCP connections answered 503 by the connection caps.
    pub refused_connections: Counter,
    /// Hellos refused by the per-address rate.
    pub refused_hellos: Counter,
    /// Room ticks that took longer than the tick period.
    pub tick_overruns: Counter,
    /// Ticks a room was held back because it took more than its share of the CPU.
    pub ticks_deferred: Counter,
    /// Races whose results could not be stored.
    pub store_failures: Counter,
    /// Read when `/metrics` is asked for: open rooms, open TCP connections, and whether
    /// results are being stored.
    rooms: Gauge,
    tcp_connections: Gauge,
    store_ok: Gauge,
    /// Every tick's duration, s, when recording (load benchmarks want exact percentiles, not
    /// buckets); `None` in a normal server.
    pub tick_log: Option<std::sync::Mutex<Vec<f32>>>,
}

impl Default for Metrics {
    fn default() -> Self {
        let mut registry = Registry::with_prefix("hempster");
        let mut histogram = |name: &str, help: &str, bounds: &[f64]| {
            let h = Histogram::new(bounds.iter().copied());
            registry.register(name, help, h.clone());
            h
        };
        let tick_seconds = histogram(
            "tick_seconds",
            "Room tick durations: physics, race rules and the snapshot when one is due.",
            &TICK_BOUNDS,
        );
        let snapshot_bytes = histogram(
            "snapshot_bytes",
            "Snapshot sizes as encoded.",
            &SNAPSHOT_BOUNDS,
        );
        let mut counter = |name: &str, help: &str| {
            let c = Counter::default();
            registry.register(name, help, c.clone());
            c
        };
        let connections = counter("connections", "WebSocket connections accepted.");
        let frames_in = counter("frames_received", "Binary frames received.");
        let frames_out = counter("frames_sent", "Binary frames sent.");
        let bytes_in = counter("bytes_received", "Bytes received in frames.");
        let bytes_out = counter("bytes_sent", "Bytes sent in frames.");
        let protocol_errors = counter("protocol_errors", "Frames refused by the protocol checks.");
        let refused_connections = counter(
            "connections_refused",
            "TCP connections refused by the connection caps.",
        );
        let refused_hellos = counter("hellos_refused", "Hellos refused by the per-address rate.");
        let tick_overruns = counter("tick_overruns", "Room ticks longer than the tick period.");
        let ticks_deferred = counter(
            "ticks_deferred",
            "Ticks held back from rooms that took more than their share of the CPU.",
        );
        let store_failures = counter("store_failures", "Races whose results could not be stored.");
        let mut gauge = |name: &str, help: &str| {
            let g = Gauge::default();
            registry.register(name, help, g.clone());
            g
        };
        let clients = gauge("clients", "Connected WebSocket clients.");
        let rooms = gauge("rooms", "Open rooms.");
        let tcp_connections = gauge(
            "tcp_connections",
            "TCP connections open (HTTP and WebSocket).",
        );
        let store_ok = gauge(
            "store_ok",
            "1 while results are stored, 0 after the last attempt failed.",
        );
        Metrics {
            registry,
            tick_seconds,
            snapshot_bytes,
            connections,
            clients,
            frames_in,
            frames_out,
            bytes_in,
            bytes_out,
            protocol_errors,
            refused_connections,
            refused_hellos,
            tick_overruns,
            ticks_deferred,
            store_failures,
            rooms,
            tcp_connections,
            store_ok,
            tick_log: None,
        }
    }
}

impl Metrics {
    /// Metrics that also keep every tick's duration ([`Metrics::tick_log`]).
    pub fn recording() -> Self {
        Metrics {
            tick_log: Some(std::sync::Mutex::new(Vec::new())),
            ..Metrics::default()
        }
    }

    /// One room tick took `seconds`.
    pub fn tick(&self, seconds: f64) {
        self.tick_seconds.observe(seconds);
        if let Some(log) = &self.tick_log {
            log.lock().expect("the tick log").push(seconds as f32);
        }
    }

    /// The text of `/metrics`; `storing` is false while the results database fails.
    pub fn render(&self, rooms: usize, connections: usize, storing: bool) -> String {
        self.rooms.set(rooms as i64);
        self.tcp_connections.set(connections as i64);
        self.store_ok.set(i64::from(storing));
        let mut out = String::new();
        encode(&mut out, &self.registry).expect("writing to a String cannot fail");
        out
    }
}

/// The media type of [`Metrics::render`]'s text.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_gauges_and_histograms_read_back_as_openmetrics_text() {
        let m = Metrics::default();
        m.refused_hellos.inc_by(3);
        m.clients.inc();
        m.tick(0.0015);
        m.tick(0.02);
        let text = m.render(2, 5, false);
        for line in [
            "# TYPE hempster_hellos_refused counter",
            "hempster_hellos_refused_total 3",
            "hempster_clients 1",
            "hempster_rooms 2",
            "hempster_tcp_connections 5",
            "hempster_store_ok 0",
            // 1.5 ms falls in the 2 ms bucket; 20 ms only in +Inf.
            "hempster_tick_seconds_bucket{le=\"0.001\"} 0",
            "hempster_tick_seconds_bucket{le=\"0.002\"} 1",
            "hempster_tick_seconds_bucket{le=\"+Inf\"} 2",
            "hempster_tick_seconds_count 2",
            "# EOF",
        ] {
            assert!(text.lines().any(|l| l == line), "no `{line}` in:\n{text}");
        }
    }
}
