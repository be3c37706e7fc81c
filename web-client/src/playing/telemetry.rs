//! The telemetry panel's data ([`Trace`]): one car's samples tick by tick, as the panel
//! plots them ([`CHANNELS`]) and as the CSV rows `hempster replay csv` writes, with the
//! lap delta against the car's best lap so far (or a ghost's lap).
//!
//! A local race and a replay sample every tick from the simulation; online, the player's own
//! car is sampled from its prediction and any other car from its snapshots, once a frame,
//! with only what a snapshot carries (the rest of its channels are empty).

use sim_core::ids::EntityId;
use sim_core::race::Grid;
use sim_core::replay::{GhostFrame, on_lap};
use sim_core::telemetry::{Sampler, Telemetry};
use sim_core::tick::{TICK_HZ, Tick};
use std::collections::VecDeque;

/// What the panel plots of each sample, in order: (name, unit). `wheel` channels are of
/// the first four wheels (front left, front right, rear left, rear right on the shipped
/// cars).
pub const CHANNELS: &[(&str, &str)] = &[
    ("time", "s"),
    ("speed", "km/h"),
    ("throttle", "%"),
    ("brake", "%"),
    ("steering", "%"),
    ("rpm", "rpm"),
    ("gear", ""),
    ("slip_angle_fl", "°"),
    ("slip_angle_fr", "°"),
    ("slip_angle_rl", "°"),
    ("slip_angle_rr", "°"),
    ("slip_ratio_fl", ""),
    ("slip_ratio_fr", ""),
    ("slip_ratio_rl", ""),
    ("slip_ratio_rr", ""),
    ("load_fl", "kN"),
    ("load_fr", "kN"),
    ("load_rl", "kN"),
    ("load_rr", "kN"),
    ("accel_long", "g"),
    ("accel_lat", "g"),
    ("yaw_rate", "°/s"),
    ("lap", ""),
    ("distance", "m"),
    ("delta", "s"),
    ("x", "m"),
    ("y", "m"),
];

/// Samples kept, ticks (20 minutes): the oldest go first. About 230 bytes each.
pub const MAX_TRACE_TICKS: usize = 20 * 60 * TICK_HZ as usize;

/// Rows handed over at most by one [`Trace::rows`] (a minute of samples).
pub const MAX_ROWS: usize = 60 * TICK_HZ as usize;

/// A lap to compare against: per tick from its start, how far into the lap the car was
/// (m) and its speed (km/h).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reference {
    /// Who drove it (a ghost's driver; empty for the followed car's own best lap).
    pub name: String,
    pub ticks: Tick,
    pub profile: Vec<(f64, f32)>,
}

impl Reference {
    /// `ghost`'s lap, by `name`.
    pub fn of_ghost(name: &str, frames: &[GhostFrame]) -> Reference {
        let profile = frames
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let next = frames.get(k + 1).unwrap_or(f);
                let step = if k + 1 < frames.len() {
                    next.position - f.position
                } else if k > 0 {
                    f.position - frames[k - 1].position
                } else {
                    glam::DVec3::ZERO
                };
                let kmh = step.truncate().length() * f64::from(TICK_HZ) * 3.6;
                (f.distance, kmh as f32)
            })
            .collect();
        Reference {
            name: name.to_string(),
            ticks: frames.len().saturating_sub(1) as Tick,
            profile,
        }
    }

    /// The first tick into the lap at which it was `distance` m in (None: not past the
    /// line, or never that far).
    fn tick_at(&self, distance: f64) -> Option<Tick> {
        if distance <= 0.0 {
            return None;
        }
        let k = self.profile.partition_point(|p| p.0 < distance);
        (k < self.profile.len()).then_some(k as Tick)
    }
}

/// The lap in progress.
#[derive(Clone, Debug)]
struct Lap {
    number: u32,
    start: Tick,
    profile: Vec<(f64, f32)>,
}

/// One car's samples.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    car: Option<EntityId>,
    /// Each with its lap delta, s (NaN: none).
    samples: VecDeque<(Telemetry, f32)>,
    /// Samples dropped off the front: the sequence number of the first kept.
    dropped: u64,
    sampler: Sampler,
    go: Tick,
    lap: Option<Lap>,
    reference: Option<Reference>,
    /// The reference is a ghost's, kept whatever the car does.
    fixed: bool,
}

impl Trace {
    /// Samples car `car` of a race that starts at `go` (counting from a clean slate when
    /// it is another car than before).
    pub fn follow(&mut self, car: Option<EntityId>, go: Tick) {
        if car != self.car || go != self.go {
            let (reference, fixed) = (self.reference.take(), self.fixed);
            *self = Trace {
                car,
                go,
                ..Trace::default()
            };
            if fixed {
                self.reference = reference;
                self.fixed = true;
            }
        }
    }

    pub fn car(&self) -> Option<EntityId> {
        self.car
    }

    /// Compares every lap with `reference` (a ghost's) instead of the car's best.
    pub fn set_reference(&mut self, reference: Reference) {
        self.reference = Some(reference);
        self.fixed = true;
    }

    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }

    /// Samples the followed car after `grid`'s last step (nothing when it is not racing).
    pub fn sample(&mut self, grid: &Grid) {
        if let Some(id) = self.car
            && let Some(t) = self.sampler.grid(grid, id)
        {
            self.push(t);
        }
    }

    /// Adds sample `t` of car `car` made elsewhere (online), its body turned by `rotation`,
    /// with its accelerations from the velocity at the car's last sample.
    pub fn observe(&mut self, car: EntityId, mut t: Telemetry, rotation: glam::Quat) {
        self.sampler.accelerate(car, &mut t, rotation);
        self.push(t);
    }

    /// Adds a sample (its tick after the last).
    pub fn push(&mut self, t: Telemetry) {
        let delta = self.lap_delta(&t);
        if self.samples.len() == MAX_TRACE_TICKS {
            self.samples.pop_front();
            self.dropped += 1;
        }
        self.samples.push_back((t, delta));
    }

    /// Keeps the lap in progress, and its time against the reference's at the same
    /// distance, s.
    fn lap_delta(&mut self, t: &Telemetry) -> f32 {
        let Some(at) = t.lap.filter(|_| t.tick > self.go) else {
            return f32::NAN;
        };
        let number = at.laps + 1;
        if self.lap.as_ref().is_none_or(|l| l.number != number) {
            if let Some(done) = self.lap.take()
                && done.number + 1 == number
                && !self.fixed
                && self
                    .reference
                    .as_ref()
                    .is_none_or(|r| t.tick - done.start < r.ticks)
            {
                self.reference = Some(Reference {
                    name: String::new(),
                    ticks: t.tick - done.start,
                    profile: done.profile,
                });
            }
            let start = if at.laps == 0 { self.go } else { t.tick };
            self.lap = Some(Lap {
                number,
                start,
                profile: Vec::new(),
            });
        }
        let lap = self.lap.as_mut().expect("just set");
        let elapsed = t.tick - lap.start;
        let kmh = t.speed() * 3.6;
        // One entry a tick from the lap's start (a gap, as online, repeats the last); the
        // furthest so far, so that a car rolling back a little does not unsort it.
        let distance = lap
            .profile
            .last()
            .map_or(at.distance, |p| p.0.max(at.distance));
        while (lap.profile.len() as Tick) <= elapsed {
            lap.profile.push((distance, kmh));
        }
        match self.reference.as_ref().and_then(|r| r.tick_at(at.distance)) {
            Some(then) => (elapsed as f64 - then as f64) as f32 / TICK_HZ as f32,
            None => f32::NAN,
        }
    }

    /// Sequence number of the first sample kept, and of the next to come.
    pub fn span(&self) -> (u64, u64) {
        (self.dropped, self.dropped + self.samples.len() as u64)
    }

    pub fn latest(&self) -> Option<&Telemetry> {
        self.samples.back().map(|(t, _)| t)
    }

    /// The [`CHANNELS`] of the samples from sequence number `from` on (at most
    /// [`MAX_ROWS`] of them), one row after another.
    pub fn rows(&self, from: u64) -> Vec<f32> {
        let skip = from.saturating_sub(self.dropped) as usize;
        let mut out = Vec::new();
        for (t, delta) in self.samples.iter().skip(skip).take(MAX_ROWS) {
            channels(t, *delta, &mut out);
        }
        out
    }

    /// The samples as CSV (the columns of `hempster replay csv`): all of them, or only lap
    /// `lap` (1 for the first).
    pub fn csv(&self, lap: Option<u32>) -> String {
        let wheels = self.latest().map_or(0, |t| t.wheels.len());
        let mut out = Telemetry::csv_header(wheels);
        out.push('\n');
        for (t, _) in &self.samples {
            if lap.is_none_or(|n| on_lap(t, self.go, n)) {
                out.push_str(&t.csv_row());
                out.push('\n');
            }
        }
        out
    }
}

/// Sample `t`'s [`CHANNELS`], its lap delta being `delta` s, onto `out`. What it lacks is
/// NaN.
pub fn channels(t: &Telemetry, delta: f32, out: &mut Vec<f32>) {
    let wheel = |k: usize, f: fn(&sim_core::telemetry::WheelTelemetry) -> f32| {
        t.wheels.get(k).map_or(f32::NAN, f)
    };
    let (laps, distance) = t.lap.map_or((f32::NAN, f32::NAN), |l| {
        (l.laps as f32 + 1.0, l.distance as f32)
    });
    out.extend([
        (t.tick as f64 / f64::from(TICK_HZ)) as f32,
        t.speed() * 3.6,
        t.input.throttle * 100.0,
        t.input.brake * 100.0,
        t.input.steering * 100.0,
        t.rpm,
        f32::from(t.gear),
    ]);
    for k in 0..4 {
        out.push(wheel(k, |w| w.slip_angle.to_degrees()));
    }
    for k in 0..4 {
        out.push(wheel(k, |w| w.slip_ratio));
    }
    for k in 0..4 {
        out.push(wheel(k, |w| w.fz / 1000.0));
    }
    let g = sim_core::world::GRAVITY;
    out.extend([
        t.accel_long / g,
        t.accel_lat / g,
        t.yaw_rate.to_degrees(),
        laps,
        distance,
        delta,
        t.position.x as f32,
        t.position.y as f32,
    ]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::blueprint::builtin_car;
    use sim_core::race::{Driver, Phase};

    #[test]
    fn a_row_has_every_channel_and_the_time_first() {
        let track = sim_core::track::builtin_track("ring").unwrap();
        let car = builtin_car("hatch").unwrap();
        let mut grid = Grid::new(&track, 1, &[(&car, Driver::Autopilot)]).unwrap();
        let mut trace = Trace::default();
        trace.follow(Some(grid.cars()[0].id), grid.race().go());
        for _ in 0..600 {
            grid.step();
            trace.sample(&grid);
        }
        assert_eq!(trace.span(), (0, 600));
        let rows = trace.rows(590);
        assert_eq!(rows.len(), 10 * CHANNELS.len());
        let last = &rows[9 * CHANNELS.len()..];
        assert_eq!(last[0], 600.0 / 120.0);
        let t = trace.latest().unwrap();
        assert_eq!(last[1], t.speed() * 3.6);
        assert_eq!(last[22], 1.0, "the first lap");
        // The CSV: a header and a row a sample.
        assert_eq!(trace.csv(None).lines().count(), 601);
        assert_eq!(trace.csv(Some(1)).lines().count(), 1 + 600 - 360);
    }

    #[test]
    fn the_lap_delta_is_against_the_best_lap_so_far() {
        // Two laps of the ring by the autopilot: none on the first; on the second, against
        // the first, which from a standing start was slower: ahead (negative) by the end.
        let track = sim_core::track::builtin_track("ring").unwrap();
        let car = builtin_car("p917").unwrap();
        let mut grid = Grid::new(&track, 2, &[(&car, Driver::Autopilot)]).unwrap();
        let mut trace = Trace::default();
        trace.follow(Some(grid.cars()[0].id), grid.race().go());
        let mut deltas = Vec::new();
        while grid.race().phase() != Phase::Over {
            grid.step();
            trace.sample(&grid);
            let row = trace.rows(trace.span().1 - 1);
            deltas.push((row[22], row[24]));
        }
        assert!(deltas.iter().filter(|d| d.0 == 1.0).all(|d| d.1.is_nan()));
        let second: Vec<f32> = deltas
            .iter()
            .filter(|d| d.0 == 2.0 && !d.1.is_nan())
            .map(|d| d.1)
            .collect();
        let laps = grid.race().results()[0].lap_times.clone();
        let gained = (laps[0] as f32 - laps[1] as f32) / 120.0;
        let end = *second.last().unwrap();
        assert!(
            (end + gained).abs() < 0.05,
            "ahead by {end} s at the end of a lap {gained} s quicker"
        );
        // Past the flag the quicker second lap is the one to beat.
        assert_eq!(trace.reference().unwrap().ticks, laps[1]);
    }
}
