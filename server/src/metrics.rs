//! Counters for `/metrics`, in Prometheus's text format.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug, Default)]
pub struct Metrics {
    pub connections: AtomicU64,
    pub clients: AtomicU64,
    pub frames_in: AtomicU64,
    pub frames_out: AtomicU64,
    pub bytes_in: AtomicU64,
    pub bytes_out: AtomicU64,
    pub protocol_errors: AtomicU64,
}

impl Metrics {
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    pub fn render(&self, rooms: usize) -> String {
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
        out
    }
}
