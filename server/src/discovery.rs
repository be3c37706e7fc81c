//! LAN discovery, the seed's "Enum Servers": every server announces itself over mDNS/DNS-SD
//! as a [`SERVICE_TYPE`] service (its name, HTTP port and protocol version) and keeps a list
//! of the other servers it hears, which `/api/servers` serves to the web client.
//!
//! mDNS is link-local multicast, so it finds servers on the same network segment, which is
//! what a LAN party is. The daemon (mdns-sd, pure Rust) runs its own thread; announcing and
//! listening never touch the rooms.

use mdns_sd::{ServiceDaemon, ServiceEvent, ServiceInfo};
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};

/// The DNS-SD service type Hempster servers announce and browse.
pub const SERVICE_TYPE: &str = "_hempster._tcp.local.";
/// The standard mDNS port; tests use others so they do not meet real servers.
pub const MDNS_PORT: u16 = 5353;

/// Another server heard on the network.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Peer {
    /// What its operator called it (`hempster serve --name`).
    pub name: String,
    /// Its mDNS host name, e.g. `lanbox.local.`.
    pub host: String,
    pub addresses: Vec<IpAddr>,
    pub port: u16,
    /// The protocol version it speaks (a client of another version would be refused).
    pub version: Option<u16>,
    /// Where a browser opens it, one URL an address.
    pub urls: Vec<String>,
}

/// This server's announcement and what it has heard.
pub struct Discovery {
    daemon: ServiceDaemon,
    fullname: String,
    name: String,
    peers: Arc<Mutex<BTreeMap<String, Peer>>>,
}

impl Discovery {
    /// Announces this server as `name` (unique on the network; the host name and port make
    /// a good one) serving HTTP on `http_port`, and starts listening for the others, over
    /// mDNS on UDP port `mdns_port` ([`MDNS_PORT`] on a real network).
    pub fn start(name: &str, http_port: u16, mdns_port: u16) -> Result<Discovery, String> {
        let daemon = ServiceDaemon::new_with_port(mdns_port).map_err(|e| e.to_string())?;
        let host = format!("{}.local.", host_label());
        let version = sim_core::protocol::PROTOCOL_VERSION.to_string();
        let properties = [("version", version.as_str()), ("ws", "/ws")];
        let info = ServiceInfo::new(SERVICE_TYPE, name, &host, "", http_port, &properties[..])
            .map_err(|e| e.to_string())?
            .enable_addr_auto();
        let fullname = info.get_fullname().to_string();
        let events = daemon.browse(SERVICE_TYPE).map_err(|e| e.to_string())?;
        daemon.register(info).map_err(|e| e.to_string())?;
        let peers: Arc<Mutex<BTreeMap<String, Peer>>> = Arc::default();
        let heard = peers.clone();
        let own = fullname.clone();
        std::thread::Builder::new()
            .name("mdns-browse".into())
            .spawn(move || {
                // Ends when the daemon shuts down and drops its end of the channel.
                while let Ok(event) = events.recv() {
                    let mut peers = heard.lock().expect("the peer list");
                    match event {
                        ServiceEvent::ServiceResolved(s) if s.fullname != own => {
                            let mut addresses: Vec<IpAddr> =
                                s.addresses.iter().map(|a| a.to_ip_addr()).collect();
                            addresses.sort();
                            let urls = addresses
                                .iter()
                                .map(|a| match a {
                                    IpAddr::V6(v6) => format!("http://[{v6}]:{}/", s.port),
                                    v4 => format!("http://{v4}:{}/", s.port),
                                })
                                .collect();
                            let name = s
                                .fullname
                                .strip_suffix(SERVICE_TYPE)
                                .map(|n| n.trim_end_matches('.'))
                                .unwrap_or(&s.fullname)
                                .replace("\\.", ".")
                                .replace("\\ ", " ");
                            peers.insert(
                                s.fullname.clone(),
                                Peer {
                                    name,
                                    host: s.host.clone(),
                                    addresses,
                                    port: s.port,
                                    version: s
                                        .txt_properties
                                        .get_property_val_str("version")
                                        .and_then(|v| v.parse().ok()),
                                    urls,
                                },
                            );
                        }
                        ServiceEvent::ServiceRemoved(_, fullname) => {
                            peers.remove(&fullname);
                        }
                        _ => {}
                    }
                }
            })
            .map_err(|e| e.to_string())?;
        Ok(Discovery {
            daemon,
            fullname,
            name: name.to_string(),
            peers,
        })
    }

    /// The servers heard, by name.
    pub fn peers(&self) -> Vec<Peer> {
        let mut peers: Vec<Peer> = self
            .peers
            .lock()
            .expect("the peer list")
            .values()
            .cloned()
            .collect();
        peers.sort_by(|a, b| a.name.cmp(&b.name));
        peers
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

impl Drop for Discovery {
    /// Says goodbye, so the others drop this server at once rather than when its records
    /// expire.
    fn drop(&mut self) {
        if let Ok(done) = self.daemon.unregister(&self.fullname) {
            let _ = done.recv_timeout(std::time::Duration::from_secs(1));
        }
        let _ = self.daemon.shutdown();
    }
}

/// This machine's host name as one DNS label (letters, digits and hyphens).
pub fn host_label() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_default();
    let label: String = raw
        .trim()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let label = label.trim_matches('-');
    if label.is_empty() {
        "hempster".to_string()
    } else {
        label.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
        let deadline = Instant::now() + Duration::from_secs(15);
        while !done() {
            assert!(Instant::now() < deadline, "{what} within 15 s");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    #[test]
    fn a_server_that_stops_says_goodbye_and_leaves_the_list() {
        let port = 35_000 + (std::process::id() % 10_000) as u16;
        let a = Discovery::start("Goodbye A", 8081, port).unwrap();
        let b = Discovery::start("Goodbye B", 8082, port).unwrap();
        wait_until("B hears A", || {
            b.peers().iter().any(|p| p.name == "Goodbye A")
        });
        let heard = b.peers();
        let peer = heard.iter().find(|p| p.name == "Goodbye A").unwrap();
        assert_eq!(
            (peer.port, peer.version),
            (8081, Some(sim_core::protocol::PROTOCOL_VERSION))
        );
        assert!(!peer.urls.is_empty() && peer.urls.iter().all(|u| u.ends_with(":8081/")));
        drop(a);
        // Gone on the goodbye, long before its records' two-minute lifetime.
        wait_until("B forgets A", || b.peers().is_empty());
    }
}
