//! A car's race cut into laps ([`LapSummarizer`]): each lap's time and sector times, top
//! speed, the slowest point of every corner, and the largest accelerations.

use super::sample::Telemetry;
use crate::tick::Tick;
use crate::world::GRAVITY;
use std::collections::VecDeque;

/// Equal stretches of the drive line that a lap's sector times are taken over.
pub const SECTORS: u32 = 3;

/// How far speed must fall to a slowest point and rise again after it for the point to
/// count as a corner, km/h. Raising it counts only the slower corners; lowering it counts a
/// lift on a straight.
pub const CORNER_DROP_KMH: f32 = 10.0;

/// Ticks the accelerations are averaged over before their largest is taken (0.1 s): a kerb
/// or a knock lasts a tick or two and is not what the tyres gave. Raising it lowers and
/// smooths the maxima.
pub const ACCEL_WINDOW: usize = 12;

/// A corner: where along the lap its slowest point was, and how slow.
#[derive(Clone, Debug, PartialEq)]
pub struct Corner {
    pub tick: Tick,
    /// Metres into the lap along the drive line.
    pub distance: f64,
    pub speed_kmh: f32,
}

/// One lap of one car.
#[derive(Clone, Debug, PartialEq)]
pub struct LapSummary {
    /// 1 for the first.
    pub lap: u32,
    /// The lap's first tick (the first lap's is Go).
    pub start: Tick,
    /// The lap's time; None for a lap the race ended during.
    pub ticks: Option<Tick>,
    /// The time of each of the [`SECTORS`] sectors completed, in order.
    pub sectors: Vec<Tick>,
    pub top_speed_kmh: f32,
    pub corners: Vec<Corner>,
    /// The largest sideways, braking and driving accelerations, g (see [`ACCEL_WINDOW`]).
    pub max_lateral_g: f32,
    pub max_braking_g: f32,
    pub max_accel_g: f32,
}

/// Cuts one car's samples into laps: feed it every tick in order ([`LapSummarizer::push`]),
/// then take the laps ([`LapSummarizer::finish`]).
#[derive(Clone, Debug)]
pub struct LapSummarizer {
    go: Tick,
    length: f64,
    laps: u32,
    done: Vec<LapSummary>,
    current: Option<LapSummary>,
    /// Where each sector ends, m into the lap.
    boundaries: Vec<f64>,
    /// The tick the lap's current sector started.
    sector_start: Tick,
    window: VecDeque<(f32, f32)>,
    sums: (f32, f32),
    /// The corner finder: the fastest since the last corner, and the slowest since speed
    /// fell [`CORNER_DROP_KMH`] below it.
    peak: f32,
    trough: Option<(Corner, u32)>,
}

impl LapSummarizer {
    /// A race that starts at `go`, of `laps` laps of a drive line `length` m long.
    pub fn new(go: Tick, laps: u32, length: f64) -> LapSummarizer {
        LapSummarizer {
            go,
            length,
            laps,
            done: Vec::new(),
            current: None,
            boundaries: (1..SECTORS)
                .map(|k| length * f64::from(k) / f64::from(SECTORS))
                .collect(),
            sector_start: go,
            window: VecDeque::with_capacity(ACCEL_WINDOW),
            sums: (0.0, 0.0),
            peak: 0.0,
            trough: None,
        }
    }

    /// The next tick of the car. Ticks before Go, outside a race or past its last lap are
    /// left out.
    pub fn push(&mut self, t: &Telemetry) {
        let Some(at) = t.lap else { return };
        if t.tick <= self.go {
            return;
        }
        if self.current.as_ref().is_some_and(|c| c.lap <= at.laps) {
            // The lap completed at this tick: its time runs to here.
            let mut lap = self.current.take().expect("checked");
            lap.ticks = Some(t.tick - lap.start);
            lap.sectors.push(t.tick - self.sector_start);
            self.sector_start = t.tick;
            self.done.push(lap);
        }
        if at.laps >= self.laps {
            return;
        }
        let lap = self.current.get_or_insert_with(|| LapSummary {
            lap: at.laps + 1,
            start: if at.laps == 0 { self.go } else { t.tick },
            ticks: None,
            sectors: Vec::new(),
            top_speed_kmh: 0.0,
            corners: Vec::new(),
            max_lateral_g: 0.0,
            max_braking_g: 0.0,
            max_accel_g: 0.0,
        });
        if let Some(&end) = self.boundaries.get(lap.sectors.len())
            && at.distance >= end
        {
            lap.sectors.push(t.tick - self.sector_start);
            self.sector_start = t.tick;
        }
        let kmh = t.speed() * 3.6;
        lap.top_speed_kmh = lap.top_speed_kmh.max(kmh);
        // The accelerations, averaged.
        if self.window.len() == ACCEL_WINDOW {
            let (a, b) = self.window.pop_front().expect("full");
            self.sums.0 -= a;
            self.sums.1 -= b;
        }
        self.window.push_back((t.accel_long, t.accel_lat));
        self.sums.0 += t.accel_long;
        self.sums.1 += t.accel_lat;
        if self.window.len() == ACCEL_WINDOW {
            let n = ACCEL_WINDOW as f32 * GRAVITY;
            let (long, lat) = (self.sums.0 / n, self.sums.1 / n);
            lap.max_lateral_g = lap.max_lateral_g.max(lat.abs());
            lap.max_braking_g = lap.max_braking_g.max(-long);
            lap.max_accel_g = lap.max_accel_g.max(long);
        }
        self.corner(t, kmh, at.distance, at.laps + 1);
    }

    fn corner(&mut self, t: &Telemetry, kmh: f32, distance: f64, lap: u32) {
        match &mut self.trough {
            None => {
                self.peak = self.peak.max(kmh);
                if self.peak - kmh >= CORNER_DROP_KMH {
                    self.trough = Some((
                        Corner {
                            tick: t.tick,
                            distance,
                            speed_kmh: kmh,
                        },
                        lap,
                    ));
                }
            }
            Some((slowest, on)) => {
                if kmh < slowest.speed_kmh {
                    *slowest = Corner {
                        tick: t.tick,
                        distance,
                        speed_kmh: kmh,
                    };
                    *on = lap;
                } else if kmh - slowest.speed_kmh >= CORNER_DROP_KMH {
                    let (corner, on) = self.trough.take().expect("matched");
                    self.peak = kmh;
                    // Its lap: the one in progress, or the one just completed.
                    if let Some(l) = self
                        .current
                        .iter_mut()
                        .chain(self.done.iter_mut().rev())
                        .find(|l| l.lap == on)
                    {
                        l.corners.push(corner);
                    }
                }
            }
        }
    }

    /// The laps: every one completed, then the one the race ended during (if it had begun).
    pub fn finish(mut self) -> Vec<LapSummary> {
        self.done.extend(self.current.take());
        self.done
    }

    /// The drive line's length, m.
    pub fn length(&self) -> f64 {
        self.length
    }
}
