//! Time gaps between cars, as a standings tower shows them: each car's tick every
//! [`STEP_M`] of the distance it has covered, so that a car's gap to another ahead is how
//! long ago the other was where this one is now (the interval timing a race's timing
//! loops give, at every step of the lap rather than at a few loops).

use crate::tick::{TICK_HZ, Tick};
use std::collections::BTreeMap;

/// Distance between the marks kept of each car, m: raising it saves memory and makes the
/// gaps coarser (a gap is interpolated between marks).
pub const STEP_M: f64 = 10.0;

/// Sectors a lap is timed in: equal lengths of the drive line from the start line.
pub const SECTORS: usize = 3;

/// The marks of every car: by car id, the tick it first covered each multiple of
/// [`STEP_M`].
#[derive(Clone, Debug, Default)]
pub struct Gaps {
    marks: BTreeMap<u32, Vec<Tick>>,
}

/// Where a car stands against one ahead of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gap {
    /// Seconds behind it.
    Behind(f64),
    /// Whole laps down on it.
    Laps(u32),
}

impl Gaps {
    /// Car `car` has covered `distance` m (since it first crossed the line) at `tick`.
    /// A distance that goes back (a reset) keeps the marks already made.
    pub fn record(&mut self, car: u32, distance: f64, tick: Tick) {
        let marks = self.marks.entry(car).or_default();
        let reached = (distance.max(0.0) / STEP_M).floor() as usize + 1;
        // A car first seen mid-race (a late snapshot) has its marks up to there at `tick`.
        while marks.len() < reached {
            marks.push(tick);
        }
    }

    /// When `car` was at `distance` m: between the marks either side, in proportion, or
    /// between the last mark and `now` when the car (at `car_distance` now) has not reached
    /// the next mark yet.
    fn tick_at(&self, car: u32, distance: f64, car_distance: f64, now: Tick) -> Option<f64> {
        let marks = self.marks.get(&car)?;
        let k = distance.max(0.0) / STEP_M;
        let i = k.floor() as usize;
        let a = *marks.get(i)? as f64;
        let (b, span) = match marks.get(i + 1) {
            Some(&b) => (b as f64, STEP_M),
            None if car_distance > i as f64 * STEP_M => {
                (now as f64, car_distance - i as f64 * STEP_M)
            }
            None => return None,
        };
        let along = (distance.max(0.0) - i as f64 * STEP_M).min(span);
        Some(a + (b - a) * along / span)
    }

    /// How a car at `distance` m now (`now`) stands against `ahead`, at `ahead_distance` m
    /// on a lap of `lap_m` m: whole laps down once that far behind, else the seconds since
    /// `ahead` was where the car is. None when `ahead` has no marks there (it is behind, or
    /// came late).
    pub fn gap(
        &self,
        distance: f64,
        ahead: u32,
        ahead_distance: f64,
        lap_m: f64,
        now: Tick,
    ) -> Option<Gap> {
        if lap_m > 0.0 && ahead_distance - distance >= lap_m {
            return Some(Gap::Laps(
                ((ahead_distance - distance) / lap_m).floor() as u32
            ));
        }
        let then = self.tick_at(ahead, distance, ahead_distance, now)?;
        Some(Gap::Behind(
            (now as f64 - then).max(0.0) / f64::from(TICK_HZ),
        ))
    }

    /// Car `car`'s sector times, s, at `car_distance` m now (`now`) on a lap of `lap_m` m:
    /// one list per lap begun (the last the lap in progress), each of the [`SECTORS`] it has
    /// finished. Lap 1 is timed from where the car first crossed the line, so its first
    /// sector lacks the run from the grid that its lap time has.
    pub fn sectors(&self, car: u32, lap_m: f64, car_distance: f64, now: Tick) -> Vec<Vec<f64>> {
        let mut laps = vec![Vec::new()];
        if lap_m <= 0.0 {
            return laps;
        }
        let sector_m = lap_m / SECTORS as f64;
        let Some(mut from) = self.tick_at(car, 0.0, car_distance, now) else {
            return laps;
        };
        let passed = (car_distance.max(0.0) / sector_m).floor() as usize;
        for k in 1..=passed {
            let Some(at) = self.tick_at(car, k as f64 * sector_m, car_distance, now) else {
                break;
            };
            if let Some(lap) = laps.last_mut() {
                lap.push((at - from) / f64::from(TICK_HZ));
            }
            if k % SECTORS == 0 {
                laps.push(Vec::new());
            }
            from = at;
        }
        laps
    }

    /// Forgets every car (a new race).
    pub fn clear(&mut self) {
        self.marks.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tick::seconds;

    #[test]
    fn a_car_a_second_behind_at_the_same_speed_is_a_second_behind_everywhere() {
        let mut gaps = Gaps::default();
        // Both at 50 m/s, car 2 starting 50 m back: it is 1 s behind.
        for tick in 0..20 * TICK_HZ as Tick {
            let t = seconds(tick);
            gaps.record(1, 50.0 * t, tick);
            gaps.record(2, (50.0 * t - 50.0).max(0.0), tick);
        }
        let now = 20 * TICK_HZ as Tick;
        let (d1, d2) = (50.0 * 20.0, 50.0 * 20.0 - 50.0);
        match gaps.gap(d2, 1, d1, 3700.0, now) {
            Some(Gap::Behind(s)) => assert!((s - 1.0).abs() < 0.02, "{s}"),
            other => panic!("{other:?}"),
        }
        // The leader against the car behind it: no marks of the other there yet.
        assert_eq!(gaps.gap(d1, 2, d2, 3700.0, now), None);
    }

    #[test]
    fn a_car_close_behind_within_one_step_has_its_gap() {
        let mut gaps = Gaps::default();
        // The leader at 10 m/s reaches 104 m at tick 1248; the other is 3 m behind it, in
        // the same 10 m step: the leader was there 0.3 s ago.
        for tick in 0..=1248 {
            gaps.record(1, 10.0 * seconds(tick), tick);
        }
        match gaps.gap(101.0, 1, 104.0, 3700.0, 1248) {
            Some(Gap::Behind(s)) => assert!((s - 0.3).abs() < 0.01, "{s}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn sectors_are_timed_at_each_third_of_the_lap_as_the_car_passes_it() {
        // A 900 m lap: 20 m/s through the first two laps' first sector (300 m, 15 s), 30 m/s
        // elsewhere (10 s); now 2.5 laps on.
        let mut gaps = Gaps::default();
        let (mut d, mut tick) = (0.0f64, 0 as Tick);
        while d < 2250.0 {
            gaps.record(1, d, tick);
            let in_first = d % 900.0 < 300.0 && d < 1800.0;
            d += if in_first { 20.0 } else { 30.0 } / f64::from(TICK_HZ);
            tick += 1;
        }
        let laps = gaps.sectors(1, 900.0, d, tick);
        assert_eq!(laps.len(), 3, "{laps:?}");
        let want = [vec![15.0, 10.0, 10.0], vec![15.0, 10.0, 10.0], vec![10.0]];
        for (lap, want) in laps.iter().zip(&want) {
            assert_eq!(lap.len(), want.len(), "{laps:?}");
            for (s, w) in lap.iter().zip(want) {
                assert!((s - w).abs() < 0.02, "{laps:?}");
            }
        }
        // Nothing recorded, or no lap length: the lap in progress, no sector done.
        assert_eq!(gaps.sectors(7, 900.0, 100.0, tick), vec![Vec::<f64>::new()]);
        assert_eq!(gaps.sectors(1, 0.0, d, tick), vec![Vec::<f64>::new()]);
    }

    #[test]
    fn a_car_a_lap_and_more_behind_is_laps_down() {
        let gaps = Gaps::default();
        assert_eq!(
            gaps.gap(100.0, 1, 100.0 + 3700.0 * 2.5, 3700.0, 0),
            Some(Gap::Laps(2))
        );
    }
}
