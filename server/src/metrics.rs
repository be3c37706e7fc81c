//! Counters for `/metrics`, in Prometheus's text format.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

/// Cumulative histogram buckets in the Prometheus way: `bounds` are the `le` limits.
#[derive(Debug)]
pub struct Histogram {
    bounds: &'static [f64],
    /// One count per bound, and one for +Inf.
    counts: Vec<AtomicU64>,
    /// Sum of the observations, in millionths of the unit (atomic integers).
    sum_micro: AtomicU64,
}

impl Histogram {
    pub fn new(bounds: &'static [f64]) -> Self {
        Histogram {
            bounds,
            counts: (0..=bounds.len()).map(|_| AtomicU64::new(0)).collect(),
            sum_micro: AtomicU64::new(0),
        }
    }

    pub fn observe(&self, value: f64) {
        let k = self
            .bounds
            .iter()
            .position(|&b| value <= b)
            .unwrap_or(self.bounds.len());
        self.counts[k].fetch_add(1, Ordering::Relaxed);
        self.sum_micro
            .fetch_add((value * 1e6) as u64, Ordering::Relaxed);
    }

    fn render(&self, out: &mut String, name: &str, help: &str) {
        let _ = writeln!(out, "# HELP hempster_{name} {help}");
        let _ = writeln!(out, "# TYPE hempster_{name} histogram");
        let mut cumulative = 0;
        for (k, count) in self.counts.iter().enumerate() {
            cumulative += count.load(Ordering::Relaxed);
            let le = self
                .bounds
                .get(k)
                .map_or("+Inf".to_string(), |b| b.to_string());
            let _ = writeln!(out, "hempster_{name}_bucket{{le=\"{le}\"}} {cumulative}");
        }
        let sum = self.sum_micro.load(Ordering::Relaxed) as f64 / 1e6;
        let _ = writeln!(out, "hempster_{name}_sum {sum}");
        let _ = writeln!(out, "hempster_{name}_count {cumulative}");
    }
}

/// Tick durations, s: 50 µs to 10 ms (the target is 2 ms at p99 for 64 cars).
const TICK_BOUNDS: &[f64] = &[
    0.000_05, 0.000_1, 0.000_2, 0.000_5, 0.001, 0.002, 0.005, 0.01,
];
/// Snapshot sizes, bytes.
const SNAPSHOT_BOUNDS: &[f64] = &[64.0, 128.0, 256.0, 512.0, 1024.0, 4096.0, 16384.0];

#[derive(Debug)]
pub struct Metrics {
    /// One room tick: physics, race rules, and the snapshot when one is due.
    pub tick_seconds: Histogram,
    /// Snapshot frames as sent (header and the packed cars), bytes.
    pub snapshot_bytes: Histogram,
    pub connections: AtomicU64,
    pub clients: AtomicU64,
    pub frames_in: AtomicU64,
    pub frames_out: AtomicU64,
    pub bytes_in: AtomicU64,
    pub bytes_out: AtomicU64,
    pub protocol_errors: AtomicU64,
    /// TCP connections answered 503 by the connection caps.
    pub refused_connections: AtomicU64,
    /// Hellos refused by the per-address rate.
    pub refused_hellos: AtomicU64,
    /// Room ticks that took longer than the tick period.
    pub tick_overruns: AtomicU64,
    /// Ticks a room was held back because it took more than its share of the CPU.
    pub ticks_deferred: AtomicU64,
    /// Races whose results could not be stored.
    pub store_failures: AtomicU64,
    /// Every tick's duration, s, when recording (load benchmarks want exact percentiles, not
    /// buckets); `None` in a normal server.
    pub tick_log: Option<std::sync::Mutex<Vec<f32>>>,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics {
            tick_seconds: Histogram::new(TICK_BOUNDS),
            snapshot_bytes: Histogram::new(SNAPSHOT_BOUNDS),
            connections: AtomicU64::new(0),
            clients: AtomicU64::new(0),
            frames_in: AtomicU64::new(0),
            frames_out: AtomicU64::new(0),
            bytes_in: AtomicU64::new(0),
            bytes_out: AtomicU64::new(0),
            protocol_errors: AtomicU64::new(0),
            refused_connections: AtomicU64::new(0),
            refused_hellos: AtomicU64::new(0),
            tick_overruns: AtomicU64::new(0),
            ticks_deferred: AtomicU64::new(0),
            store_failures: AtomicU64::new(0),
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

    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    /// The text of `/metrics`; `storing` is false while the results database fails.
    pub fn render(&self, rooms: usize, connections: usize, storing: bool) -> String {
        let mut out = String::new();
        let mut put = |name: &str, kind: &str, help: &str, value: u64| {
            let _ = writeln!(out, "# HELP hempster_{name} {help}");
            let _ = writeln!(out, "# TYPE hempster_{name} {kind}");
            let _ = writeln!(out, "hempster_{name} {value}");
        };
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        put(
            "clients",
            "gauge",
            "Connected WebSocket clients.",
            get(&self.clients),
        );
        put("rooms", "gauge", "Open rooms.", rooms as u64);
        put(
            "connections_total",
            "counter",
            "WebSocket connections accepted.",
            get(&self.connections),
        );
        put(
            "frames_received_total",
            "counter",
            "Binary frames received.",
            get(&self.frames_in),
        );
        put(
            "frames_sent_total",
            "counter",
            "Binary frames sent.",
            get(&self.frames_out),
        );
        put(
            "bytes_received_total",
            "counter",
            "Bytes received in frames.",
            get(&self.bytes_in),
        );
        put(
            "bytes_sent_total",
            "counter",
            "Bytes sent in frames.",
            get(&self.bytes_out),
        );
        put(
            "protocol_errors_total",
            "counter",
            "Frames refused by the protocol checks.",
            get(&self.protocol_errors),
        );
        put(
            "tcp_connections",
            "gauge",
            "TCP connections open (HTTP and WebSocket).",
            connections as u64,
        );
        put(
            "connections_refused_total",
            "counter",
            "TCP connections refused by the connection caps.",
            get(&self.refused_connections),
        );
        put(
            "hellos_refused_total",
            "counter",
            "Hellos refused by the per-address rate.",
            get(&self.refused_hellos),
        );
        put(
            "tick_overruns_total",
            "counter",
            "Room ticks longer than the tick period.",
            get(&self.tick_overruns),
        );
        put(
            "ticks_deferred_total",
            "counter",
            "Ticks held back from rooms that took more than their share of the CPU.",
            get(&self.ticks_deferred),
        );
        put(
            "store_failures_total",
            "counter",
            "Races whose results could not be stored.",
            get(&self.store_failures),
        );
        put(
            "store_ok",
            "gauge",
            "1 while results are stored, 0 after the last attempt failed.",
            u64::from(storing),
        );
        self.tick_seconds.render(
            &mut out,
            "tick_seconds",
            "Room tick durations: physics, race rules and the snapshot when one is due.",
        );
        self.snapshot_bytes
            .render(&mut out, "snapshot_bytes", "Snapshot sizes as encoded.");
        out
    }
}
