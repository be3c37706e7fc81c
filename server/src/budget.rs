//! Rooms' tick times, and the share of the CPU each may take.
//!
//! Every racing room tells the [`Budget`] what it asks for: its recent cost of a tick times
//! the ticks a second its clock wants (CPU-seconds a second). While the rooms together ask
//! for no more than the budget, every room runs at full speed. Past it the budget is shared
//! max-min fairly: a room asking for less than an equal share gets all it asks, and the rooms
//! asking for more split what is left, so a 64-car room runs slow rather than slowing a
//! 2-car room beside it. A racing room's [`Pace`] keeps its clock at the share it is given
//! and its cost estimate; its [`TickStats`] keep its tick durations for `/api/rooms`.

use sim_core::tick::Tick;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Ticks at the start of a race left out of its cost (the world's first steps build its
/// acceleration structures).
const WARM_UP_TICKS: u32 = 10;

/// Weight of the newest tick in a room's cost estimate: raising it follows changes in the
/// race faster, and lets single slow ticks (a collision pile-up) swing the room's share.
const COST_SMOOTHING: f64 = 0.1;

/// How often a room logs that it overruns its ticks or its share of the CPU.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// Width of a [`TickStats`] bucket, s.
const BUCKET: f64 = 10e-6;
/// Buckets: up to 20 ms; longer ticks share the last.
const BUCKETS: usize = 2000;

/// A room's tick durations since its race started: a histogram with 10 µs buckets.
#[derive(Clone, Debug)]
pub struct TickStats {
    counts: Vec<u32>,
    ticks: u64,
    /// The longest tick, s.
    max: f64,
    /// Ticks longer than their period.
    pub overruns: u64,
}

impl Default for TickStats {
    fn default() -> Self {
        TickStats {
            counts: vec![0; BUCKETS],
            ticks: 0,
            max: 0.0,
            overruns: 0,
        }
    }
}

impl TickStats {
    pub fn record(&mut self, seconds: f64) {
        let k = ((seconds / BUCKET) as usize).min(BUCKETS - 1);
        self.counts[k] += 1;
        self.ticks += 1;
        self.max = self.max.max(seconds);
    }

    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The `p`th quantile (0..=1), s: the upper edge of its bucket (`None` before a tick).
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if self.ticks == 0 {
            return None;
        }
        let rank = ((p * self.ticks as f64).ceil() as u64).clamp(1, self.ticks);
        let mut seen = 0u64;
        for (k, &c) in self.counts.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                if k == BUCKETS - 1 {
                    return Some(self.max);
                }
                return Some(((k + 1) as f64 * BUCKET).min(self.max.max(BUCKET)));
            }
        }
        Some(self.max)
    }

    pub fn max(&self) -> f64 {
        self.max
    }
}

/// The CPU the rooms' ticks may take together, and what each asks for.
#[derive(Clone, Debug)]
pub struct Budget {
    /// CPU-seconds a second for all rooms' ticks.
    capacity: f64,
    asks: Arc<Mutex<HashMap<String, f64>>>,
}

impl Budget {
    /// A budget of `capacity` CPU-seconds a second (e.g. 0.75 of the cores: the rest is
    /// for the sockets, snapshots' encoding and the web files).
    pub fn new(capacity: f64) -> Self {
        Budget {
            capacity: capacity.max(1e-6),
            asks: Arc::default(),
        }
    }

    /// Three quarters of this machine's cores.
    pub fn of_this_machine() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Budget::new(cores as f64 * 0.75)
    }

    pub fn capacity(&self) -> f64 {
        self.capacity
    }

    /// Room `code` asks for `cpu` CPU-seconds a second; the answer is the fraction of its
    /// ticks it may run (1 when the budget holds everyone).
    pub fn ask(&self, code: &str, cpu: f64) -> f64 {
        let mut asks = self.asks.lock().expect("the tick budget");
        asks.insert(code.to_string(), cpu.max(0.0));
        allowance(self.capacity, &asks, code)
    }

    /// Room `code` no longer races.
    pub fn leave(&self, code: &str) {
        self.asks.lock().expect("the tick budget").remove(code);
    }

    /// What the racing rooms ask for together, CPU-seconds a second.
    pub fn asked(&self) -> f64 {
        self.asks.lock().expect("the tick budget").values().sum()
    }
}

/// A racing room's clock as the budget lets it run: the tick its race should have reached,
/// a tick's recent cost (what it asks of the [`Budget`]), the ticks held back, and when it
/// last said it runs slow.
#[derive(Clone, Debug)]
pub struct Pace {
    /// The tick the clock has reached (fractional).
    clock: f64,
    /// When the clock was last advanced.
    woke: Instant,
    /// A tick's recent cost, s (a moving average).
    cost: f64,
    /// Ticks stepped in this race.
    stepped: u32,
    /// Ticks held back by the budget, not yet counted.
    deferred: f64,
    /// When an overrun or a slowdown was last logged.
    logged: Option<Instant>,
}

impl Pace {
    /// A clock at `tick` from `now`.
    pub fn new(tick: Tick, now: Instant) -> Self {
        Pace {
            clock: tick as f64,
            woke: now,
            cost: 0.0,
            stepped: 0,
            deferred: 0.0,
            logged: None,
        }
    }

    /// What the room asks of the budget at `rate` ticks a second, CPU-seconds a second.
    pub fn asks(&self, rate: f64) -> f64 {
        self.cost * rate
    }

    /// Moves the clock on to `now` at `rate` ticks a second, `share` of them run and the rest
    /// held back. Returns the tick now due and the whole ticks held back since last asked.
    pub fn advance(&mut self, now: Instant, rate: f64, share: f64) -> (Tick, u64) {
        let wanted = now.duration_since(self.woke).as_secs_f64() * rate;
        self.woke = now;
        self.clock += wanted * share;
        self.deferred += wanted * (1.0 - share);
        let whole = self.deferred.floor();
        self.deferred -= whole;
        (self.clock as Tick, whole as u64)
    }

    /// A tick took `seconds`: into the cost estimate, once the warm-up is over.
    pub fn stepped(&mut self, seconds: f64) {
        self.stepped += 1;
        if self.stepped > WARM_UP_TICKS {
            self.cost = if self.cost == 0.0 {
                seconds
            } else {
                (1.0 - COST_SMOOTHING) * self.cost + COST_SMOOTHING * seconds
            };
        }
    }

    /// Whether a warning that the room runs slow may go out at `now` (one every
    /// [`LOG_EVERY`]); when it may, it counts as said.
    pub fn may_warn(&mut self, now: Instant) -> bool {
        let may = self
            .logged
            .is_none_or(|t| now.duration_since(t) > LOG_EVERY);
        if may {
            self.logged = Some(now);
        }
        may
    }
}

/// Max-min fair share of `capacity` for `code` among `asks`, as a fraction of its ask.
fn allowance(capacity: f64, asks: &HashMap<String, f64>, code: &str) -> f64 {
    let mine = asks.get(code).copied().unwrap_or(0.0);
    if mine <= 0.0 || asks.values().sum::<f64>() <= capacity {
        return 1.0;
    }
    let mut sorted: Vec<f64> = asks.values().copied().collect();
    sorted.sort_by(f64::total_cmp);
    let mut left = capacity;
    for (k, &ask) in sorted.iter().enumerate() {
        let fair = left / (sorted.len() - k) as f64;
        if ask > fair {
            // Everyone from here on asks more than an equal share of what is left: each
            // gets that share.
            return (fair / mine).min(1.0);
        }
        left -= ask;
    }
    1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_within_the_budget_all_run_at_full_speed() {
        let b = Budget::new(1.0);
        assert_eq!(b.ask("A", 0.3), 1.0);
        assert_eq!(b.ask("B", 0.6), 1.0);
    }

    #[test]
    fn past_the_budget_the_heavy_room_runs_slow_and_the_light_one_does_not() {
        let b = Budget::new(1.0);
        b.ask("light", 0.1);
        b.ask("heavy1", 2.0);
        // Light gets its 0.1; the two heavy rooms split the 0.9 left.
        assert!((b.ask("heavy2", 2.0) - 0.225).abs() < 1e-12);
        assert_eq!(b.ask("light", 0.1), 1.0);
        assert!((b.ask("heavy1", 2.0) - 0.225).abs() < 1e-12);
        b.leave("heavy2");
        // 0.9 for the one heavy room left.
        assert!((b.ask("heavy1", 2.0) - 0.45).abs() < 1e-12);
    }

    #[test]
    fn a_room_given_a_quarter_share_runs_a_quarter_of_its_ticks_and_counts_the_rest() {
        let start = Instant::now();
        let mut pace = Pace::new(1000, start);
        // One second at 120 ticks a second, a quarter of them run: 30 due, 90 held back.
        assert_eq!(
            pace.advance(start + Duration::from_secs(1), 120.0, 0.25),
            (1030, 90)
        );
        // Half a second more at full speed: 60 more, none held back.
        assert_eq!(
            pace.advance(start + Duration::from_millis(1500), 120.0, 1.0),
            (1090, 0)
        );
    }

    #[test]
    fn a_rooms_cost_leaves_out_the_warm_up_and_follows_its_ticks() {
        let mut pace = Pace::new(0, Instant::now());
        // The world's first ticks build its structures: slow, and left out.
        for _ in 0..WARM_UP_TICKS {
            pace.stepped(0.1);
        }
        assert_eq!(pace.asks(120.0), 0.0);
        pace.stepped(0.001);
        assert!((pace.asks(120.0) - 0.12).abs() < 1e-12);
        // A tick twice as long moves the estimate a tenth of the way.
        pace.stepped(0.002);
        assert!((pace.asks(120.0) - 120.0 * 0.0011).abs() < 1e-12);
    }

    #[test]
    fn a_slow_room_warns_once_every_ten_seconds() {
        let start = Instant::now();
        let mut pace = Pace::new(0, start);
        assert!(pace.may_warn(start));
        assert!(!pace.may_warn(start + Duration::from_secs(9)));
        assert!(pace.may_warn(start + Duration::from_secs(11)));
    }

    #[test]
    fn tick_quantiles_come_from_the_recorded_durations() {
        let mut s = TickStats::default();
        for k in 0..100 {
            // 0.1 ms ... 9.9 ms, and one long 50 ms tick.
            s.record(f64::from(k) * 1e-4 + 5e-6);
        }
        s.record(0.05);
        assert_eq!(s.ticks(), 101);
        let p50 = s.quantile(0.5).unwrap();
        assert!((p50 - 0.00501).abs() < 2e-5, "{p50}");
        let p99 = s.quantile(0.99).unwrap();
        assert!((p99 - 0.00991).abs() < 2e-5, "{p99}");
        assert_eq!(s.quantile(1.0), Some(0.05));
        assert_eq!(TickStats::default().quantile(0.5), None);
    }
}
