//! Session tokens and the hello rate per address.
//!
//! A token is 64 bits from the operating system's random source: whoever holds it is that
//! client (a reload, a reconnection), so it must not be guessable, and the rate of hellos
//! from one address is capped so that it cannot be searched for either (at 16 a second,
//! 2^64 tokens take longer than the universe has). A hello with a token whose client is
//! still connected takes the session over: the older connection is closed with the reason.
//! Tokens of clients gone for longer than [`FORGET_AFTER`] are forgotten.

use crate::room::Outbox;
use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A disconnected client's token is kept this long: past the parked car's grace
/// ([`crate::session::GRACE`], 30 s) nothing is left to come back to but the name.
pub const FORGET_AFTER: Duration = Duration::from_secs(120);

/// Most tokens kept; past it the longest-disconnected are forgotten first.
pub const MAX_SESSIONS: usize = 65_536;

/// Addresses whose hello rate is tracked; past it the table starts afresh (a flood of
/// addresses can only reset the buckets, never grow memory).
const MAX_ADDRESSES: usize = 16_384;

#[derive(Debug)]
struct Entry {
    client: u32,
    /// The connection holding the session now, by its outbox, and its number.
    holder: Option<(u64, Outbox)>,
    /// When the last holder left.
    left: Instant,
}

#[derive(Debug, Default)]
struct Table {
    by_token: HashMap<u64, Entry>,
    /// Per address: hellos left to spend, and when the bucket was last filled.
    buckets: HashMap<IpAddr, (f64, Instant)>,
}

/// What the connections share about sessions.
#[derive(Clone, Debug, Default)]
pub struct Sessions {
    table: Arc<Mutex<Table>>,
}

/// A session as a hello opened it.
#[derive(Debug)]
pub struct Opened {
    pub token: u64,
    pub client: u32,
    /// The connection this one took the session from, to be closed.
    pub replaced: Option<Outbox>,
}

impl Sessions {
    /// Spends one of `ip`'s hellos: false when it has sent more than `per_second` a second
    /// (after a burst of four seconds' worth).
    pub fn allow_hello(&self, ip: IpAddr, per_second: f64) -> bool {
        let mut table = self.table.lock().expect("the session table");
        if table.buckets.len() >= MAX_ADDRESSES && !table.buckets.contains_key(&ip) {
            table.buckets.clear();
        }
        let burst = (per_second * 4.0).max(1.0);
        let now = Instant::now();
        let (tokens, at) = table.buckets.entry(ip).or_insert((burst, now));
        *tokens = (*tokens + now.duration_since(*at).as_secs_f64() * per_second).min(burst);
        *at = now;
        if *tokens >= 1.0 {
            *tokens -= 1.0;
            true
        } else {
            false
        }
    }

    /// Opens the session for connection `connection` (whose outbox is `outbox`): the one
    /// `token` names when the server knows it, else a new one for `client`.
    pub fn open(
        &self,
        token: Option<u64>,
        client: u32,
        connection: u64,
        outbox: &Outbox,
    ) -> Opened {
        let mut table = self.table.lock().expect("the session table");
        let now = Instant::now();
        if let Some(token) = token
            && let Some(entry) = table.by_token.get_mut(&token)
        {
            let replaced = entry
                .holder
                .replace((connection, outbox.clone()))
                .map(|(_, o)| o);
            return Opened {
                token,
                client: entry.client,
                replaced,
            };
        }
        if table.by_token.len() >= MAX_SESSIONS {
            prune(&mut table.by_token, now);
        }
        let token = loop {
            let t = random_u64();
            if !table.by_token.contains_key(&t) {
                break t;
            }
        };
        table.by_token.insert(
            token,
            Entry {
                client,
                holder: Some((connection, outbox.clone())),
                left: now,
            },
        );
        Opened {
            token,
            client,
            replaced: None,
        }
    }

    /// Connection `connection` ended: the session waits for its client to come back.
    pub fn close(&self, token: u64, connection: u64) {
        let mut table = self.table.lock().expect("the session table");
        let now = Instant::now();
        if let Some(entry) = table.by_token.get_mut(&token)
            && entry.holder.as_ref().is_some_and(|(c, _)| *c == connection)
        {
            entry.holder = None;
            entry.left = now;
        }
        // Now and then, forget the long gone.
        if table.by_token.len().is_multiple_of(64) {
            prune(&mut table.by_token, now);
        }
    }

    /// Tokens known.
    pub fn len(&self) -> usize {
        self.table.lock().expect("the session table").by_token.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forgets every token whose client has been gone longer than `age` (tests age the
    /// table without waiting).
    pub fn forget_older_than(&self, age: Duration) {
        let mut table = self.table.lock().expect("the session table");
        let now = Instant::now();
        table
            .by_token
            .retain(|_, e| e.holder.is_some() || now.duration_since(e.left) < age);
    }
}

/// Drops the sessions gone longer than [`FORGET_AFTER`]; when the table is still full, the
/// longest gone half of the disconnected ones.
fn prune(by_token: &mut HashMap<u64, Entry>, now: Instant) {
    by_token.retain(|_, e| e.holder.is_some() || now.duration_since(e.left) < FORGET_AFTER);
    if by_token.len() >= MAX_SESSIONS {
        let mut gone: Vec<(Instant, u64)> = by_token
            .iter()
            .filter(|(_, e)| e.holder.is_none())
            .map(|(t, e)| (e.left, *t))
            .collect();
        gone.sort();
        for (_, t) in gone.iter().take(gone.len().div_ceil(2)) {
            by_token.remove(t);
        }
    }
}

/// 64 bits from the operating system's random source.
pub fn random_u64() -> u64 {
    let mut bytes = [0u8; 8];
    // The OS's source failing is the machine failing: nothing sensible is left to do.
    getrandom::fill(&mut bytes).expect("the operating system's random source");
    u64::from_le_bytes(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hellos_past_the_burst_wait_for_the_rate() {
        let s = Sessions::default();
        let ip: IpAddr = [192, 168, 1, 9].into();
        // 2 a second: a burst of 8, then refused.
        let allowed = (0..20).filter(|_| s.allow_hello(ip, 2.0)).count();
        assert_eq!(allowed, 8);
        // Another address has its own bucket.
        assert!(s.allow_hello([192, 168, 1, 10].into(), 2.0));
    }

    #[test]
    fn a_token_names_its_client_and_takes_over_its_connection() {
        let s = Sessions::default();
        let (a, _ra, _ka) = Outbox::new(4);
        let (b, _rb, _kb) = Outbox::new(4);
        let first = s.open(None, 7, 1, &a);
        assert_eq!((first.client, first.replaced.is_none()), (7, true));
        let again = s.open(Some(first.token), 99, 2, &b);
        assert_eq!(again.client, 7);
        assert!(again.replaced.is_some_and(|o| o.same(&a)));
        // The replaced connection's end does not end the session of the new one.
        s.close(first.token, 1);
        let third = s.open(Some(first.token), 5, 3, &a);
        assert!(third.replaced.is_some_and(|o| o.same(&b)));
        // An unknown token opens a new session with a new token.
        let other = s.open(Some(12345), 8, 4, &a);
        assert_ne!(other.token, 12345);
        assert_eq!(other.client, 8);
    }

    #[test]
    fn tokens_of_clients_long_gone_are_forgotten() {
        let s = Sessions::default();
        let (a, _ra, _ka) = Outbox::new(4);
        let gone = s.open(None, 1, 1, &a);
        let here = s.open(None, 2, 2, &a);
        s.close(gone.token, 1);
        s.forget_older_than(Duration::ZERO);
        assert_eq!(s.len(), 1);
        assert_eq!(s.open(Some(here.token), 9, 3, &a).client, 2);
    }

    #[test]
    fn tokens_are_not_a_function_of_the_client() {
        let s = Sessions::default();
        let (a, _ra, _ka) = Outbox::new(4);
        let tokens: std::collections::BTreeSet<u64> =
            (0..1000).map(|k| s.open(None, 1, k, &a).token).collect();
        assert_eq!(tokens.len(), 1000);
        // Random bits: about half of the 64 set on average over many.
        let ones: u32 = tokens.iter().map(|t| t.count_ones()).sum();
        let mean = f64::from(ones) / 1000.0;
        assert!((30.0..34.0).contains(&mean), "{mean}");
    }
}
