//! Progress along a track's drive line, and lap counting.
//!
//! A car's position is projected onto the closed drive line, preferring the stretch near
//! its last projection so the projection moves continuously. The line is cut into sectors
//! of at least [`MIN_SECTOR`] metres; progress is credited only sector by sector, in order.
//! So reversing back over the line and crossing it again does not count twice, and cutting
//! across the infield (the projection jumps past whole sectors) earns nothing until the car
//! goes back and drives the sectors it skipped.

use glam::DVec3;
use std::sync::Arc;

/// Shortest sector, m. Longer than any corner cut a car can make while staying close to the
/// line; much shorter than a lap.
pub const MIN_SECTOR: f64 = 100.0;
/// Beyond this distance from the line near its last projection, a car is searched for
/// along the whole line, m.
const LOST: f64 = 30.0;
/// How far along the line either side of the last projection the local search looks, m.
const WINDOW: f64 = 60.0;

/// A closed polyline with arc length. Its clones share one copy of it: every car's autopilot
/// holds the line (a room of 16 held 16 copies of some 100 bytes a knot).
#[derive(Clone, Debug, PartialEq)]
pub struct DriveLine {
    knots: Arc<[DVec3]>,
    /// Arc length at each knot, from knot 0.
    start: Arc<[f64]>,
    /// Segment `i`, from knot `i` to the next, worked out once: every projection and every
    /// point looked up would otherwise compute the same values again, to the bit.
    segments: Arc<[Segment]>,
    length: f64,
}

#[derive(Clone, Debug, PartialEq)]
struct Segment {
    /// From its first knot to the next.
    ab: DVec3,
    length_squared: f64,
    length: f64,
    /// `ab` normalized (zero for a segment of no length).
    direction: DVec3,
}

/// The best segment so far of a search for the nearest point of the line.
struct Nearest {
    segment: usize,
    /// Where along the segment, 0 to 1.
    t: f64,
    squared: f64,
    distance: f64,
}

/// Where a point projects onto the line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Arc length from knot 0, m, in [0, length).
    pub s: f64,
    /// Segment index (from knot `segment` to the next).
    pub segment: usize,
    /// Distance from the line, m.
    pub distance: f64,
}

/// What [`DriveLine::project_near`] found for point `p` searching from segment `from`. The
/// search reads nothing else of the last projection, so whoever follows the same point from
/// the same segment finds the same: the race loop works out each car's once a tick and
/// hands it to the car's autopilot and to the race rules
/// ([`DriveLine::project_near_known`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearProjection {
    pub p: DVec3,
    pub from: usize,
    pub found: Projection,
}

impl DriveLine {
    /// `knots` of a closed line (at least 3, no two consecutive equal).
    pub fn new(knots: Vec<DVec3>) -> Self {
        assert!(knots.len() >= 3, "a closed drive line needs 3 knots");
        let mut start = Vec::with_capacity(knots.len());
        let mut segments = Vec::with_capacity(knots.len());
        let mut s = 0.0;
        for i in 0..knots.len() {
            let ab = knots[(i + 1) % knots.len()] - knots[i];
            let segment = Segment {
                ab,
                length_squared: ab.length_squared(),
                length: ab.length(),
                direction: ab.normalize_or_zero(),
            };
            start.push(s);
            s += segment.length;
            segments.push(segment);
        }
        DriveLine {
            knots: knots.into(),
            start: start.into(),
            segments: segments.into(),
            length: s,
        }
    }

    pub fn length(&self) -> f64 {
        self.length
    }

    pub fn knots(&self) -> &[DVec3] {
        &self.knots
    }

    /// Arc length of knot `i` from knot 0, m.
    pub fn knot_s(&self, i: usize) -> f64 {
        self.start[i]
    }

    /// The point at arc length `s` (taken modulo the length) and the unit direction of the
    /// segment it lies on.
    pub fn point_at(&self, s: f64) -> (DVec3, DVec3) {
        let s = s.rem_euclid(self.length);
        // The last knot whose arc length is at most s.
        let i = self.start.partition_point(|&k| k <= s).saturating_sub(1);
        let (a, b) = (self.knots[i], self.knots[(i + 1) % self.knots.len()]);
        let segment = &self.segments[i];
        let len = segment.length.max(1e-12);
        (
            a.lerp(b, ((s - self.start[i]) / len).clamp(0.0, 1.0)),
            segment.direction,
        )
    }

    /// Unit direction of segment `i`.
    pub fn direction(&self, i: usize) -> DVec3 {
        self.segments[i].direction
    }

    /// Segment `i`'s point nearest `p`.
    fn nearest_on(&self, i: usize, p: DVec3) -> Nearest {
        let (t, q) = self.foot(i, p);
        Nearest {
            segment: i,
            t,
            squared: p.distance_squared(q),
            distance: p.distance(q),
        }
    }

    /// Where along segment `i` (0 to 1) the point nearest `p` lies, and that point.
    fn foot(&self, i: usize, p: DVec3) -> (f64, DVec3) {
        let (a, segment) = (self.knots[i], &self.segments[i]);
        let t = ((p - a).dot(segment.ab) / segment.length_squared.max(1e-12)).clamp(0.0, 1.0);
        (t, a + segment.ab * t)
    }

    /// Makes segment `i` the `best` when `closer(its distance, the best's)`. The square root
    /// is taken only when the squared distance is smaller: it rises with its argument, so a
    /// segment no nearer squared cannot be nearer.
    fn offer(&self, best: &mut Nearest, i: usize, p: DVec3, closer: impl Fn(f64, f64) -> bool) {
        let (t, q) = self.foot(i, p);
        let squared = p.distance_squared(q);
        if squared >= best.squared {
            return;
        }
        let distance = p.distance(q);
        if closer(distance, best.distance) {
            *best = Nearest {
                segment: i,
                t,
                squared,
                distance,
            };
        }
    }

    fn projection(&self, nearest: Nearest) -> Projection {
        let i = nearest.segment;
        Projection {
            s: (self.start[i] + nearest.t * self.segments[i].length) % self.length,
            segment: i,
            distance: nearest.distance,
        }
    }

    /// Nearest point of the whole line (the first segment of the nearest, in order).
    pub fn project(&self, p: DVec3) -> Projection {
        let mut best = self.nearest_on(0, p);
        for i in 1..self.knots.len() {
            self.offer(&mut best, i, p, |d, best| d.total_cmp(&best).is_lt());
        }
        self.projection(best)
    }

    /// Nearest point near `last`, falling back to the whole line when the car is far from
    /// that stretch. Reads only `last.segment`.
    pub fn project_near(&self, p: DVec3, last: Projection) -> Projection {
        let n = self.knots.len();
        let mut best = self.nearest_on(last.segment, p);
        // Walk both ways from the last segment until WINDOW metres are covered (always at
        // least the neighbours).
        for dir in [1isize, -1] {
            let mut covered = 0.0;
            for step in 1..n as isize {
                let k = (last.segment as isize + dir * step).rem_euclid(n as isize) as usize;
                self.offer(&mut best, k, p, |d, best| d < best);
                covered += self.segments[k].length;
                if covered > WINDOW {
                    break;
                }
            }
        }
        if best.distance <= LOST {
            self.projection(best)
        } else {
            self.project(p)
        }
    }

    /// [`DriveLine::project_near`] of `p` from `last`, taken from `known` when that is the
    /// same search: the same point, bit for bit, from the same segment.
    pub fn project_near_known(
        &self,
        p: DVec3,
        last: Projection,
        known: Option<&NearProjection>,
    ) -> Projection {
        match known {
            Some(k) if k.from == last.segment && same_point(k.p, p) => k.found,
            _ => self.project_near(p, last),
        }
    }

    /// [`DriveLine::project_near_known`], kept with the search it answers.
    pub fn near(
        &self,
        p: DVec3,
        last: Projection,
        known: Option<&NearProjection>,
    ) -> NearProjection {
        NearProjection {
            p,
            from: last.segment,
            found: self.project_near_known(p, last, known),
        }
    }
}

/// Equal to the bit (not `==`, which takes -0 for 0).
fn same_point(a: DVec3, b: DVec3) -> bool {
    a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)
}

/// One car's progress.
#[derive(Clone, Debug, PartialEq)]
pub struct LapCounter {
    sectors: u32,
    sector_length: f64,
    last: Projection,
    /// The sector the car must enter next to be credited.
    next: u32,
    /// Sectors credited so far (in order); laps = credited / sectors.
    credited: u32,
    started: bool,
}

impl LapCounter {
    /// A counter for a car standing at `p` on the grid (behind the line's first knot).
    pub fn new(line: &DriveLine, p: DVec3) -> Self {
        let sectors = ((line.length() / MIN_SECTOR).floor() as u32).max(2);
        LapCounter {
            sectors,
            sector_length: line.length() / sectors as f64,
            last: line.project(p),
            next: 0,
            credited: 0,
            started: false,
        }
    }

    fn sector_of(&self, s: f64) -> u32 {
        ((s / self.sector_length) as u32).min(self.sectors - 1)
    }

    /// Feeds the car's position; returns true when this completed a lap.
    pub fn update(&mut self, line: &DriveLine, p: DVec3) -> bool {
        self.update_known(line, p, None)
    }

    /// [`LapCounter::update`], taking the projection from `known` when it answers the same
    /// search ([`DriveLine::project_near_known`]).
    pub fn update_known(
        &mut self,
        line: &DriveLine,
        p: DVec3,
        known: Option<&NearProjection>,
    ) -> bool {
        self.last = line.project_near_known(p, self.last, known);
        let sector = self.sector_of(self.last.s);
        if sector != self.next {
            return false;
        }
        // Crossing into sector 0 from the grid starts the race; any later in-order entry
        // credits the sector just finished.
        if self.started {
            self.credited += 1;
        }
        self.started = true;
        self.next = (self.next + 1) % self.sectors;
        self.started
            && sector == 0
            && self.credited > 0
            && self.credited.is_multiple_of(self.sectors)
    }

    /// Whether the car has crossed the start line since this counter first saw it.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Completed laps.
    pub fn laps(&self) -> u32 {
        self.credited / self.sectors
    }

    /// Credited distance since the start line was first crossed, m: what positions rank by.
    pub fn distance(&self) -> f64 {
        if !self.started {
            return 0.0;
        }
        let current = (self.next + self.sectors - 1) % self.sectors;
        let into =
            (self.last.s - current as f64 * self.sector_length).clamp(0.0, self.sector_length);
        let into = if self.sector_of(self.last.s) == current {
            into
        } else {
            self.sector_length
        };
        self.credited as f64 * self.sector_length + into
    }

    /// The last projection onto the line.
    pub fn projection(&self) -> Projection {
        self.last
    }

    /// Length of one sector, m: progress is credited in steps of this.
    pub fn sector_length(&self) -> f64 {
        self.sector_length
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 400 m by 200 m rectangle driven counter-clockwise: 1200 m, 12 sectors of 100 m.
    fn rectangle() -> DriveLine {
        DriveLine::new(vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(400.0, 0.0, 0.0),
            DVec3::new(400.0, 200.0, 0.0),
            DVec3::new(0.0, 200.0, 0.0),
        ])
    }

    /// Points every metre along the rectangle from arc length `from` to `to` (may exceed a lap).
    fn drive(line: &DriveLine, lap: &mut LapCounter, from: f64, to: f64, offset: f64) -> u32 {
        let mut laps = 0;
        let step = if to >= from { 1.0 } else { -1.0 };
        let mut s = from;
        while (to - s) * step > 0.0 {
            let p = point_at(s.rem_euclid(line.length()));
            if lap.update(line, p + DVec3::new(0.0, offset, 0.0)) {
                laps += 1;
            }
            s += step;
        }
        laps
    }

    fn point_at(s: f64) -> DVec3 {
        match s {
            s if s < 400.0 => DVec3::new(s, 0.0, 0.0),
            s if s < 600.0 => DVec3::new(400.0, s - 400.0, 0.0),
            s if s < 1000.0 => DVec3::new(1000.0 - s, 200.0, 0.0),
            s => DVec3::new(0.0, 1200.0 - s, 0.0),
        }
    }

    #[test]
    fn clones_of_a_drive_line_share_one_copy_of_it() {
        // Regression: every car's autopilot held its own copy; a server room of 16 people
        // held 16, about 1.4 MiB a room on the ring.
        let line = rectangle();
        let copy = line.clone();
        assert!(std::ptr::eq(line.knots(), copy.knots()));
        assert!(Arc::ptr_eq(&line.segments, &copy.segments));
        assert_eq!(copy.length(), 1200.0);
    }

    #[test]
    fn three_laps_from_the_grid_count_exactly_three() {
        let line = rectangle();
        let mut lap = LapCounter::new(&line, point_at(1190.0));
        // The grid is 10 m behind the line: the first crossing starts lap 1, the fourth
        // ends lap 3. The 10 m from the grid are not counted.
        assert_eq!(drive(&line, &mut lap, 1190.0, 4.0 * 1200.0 + 5.0, 2.0), 3);
        assert_eq!(lap.laps(), 3);
        assert!((lap.distance() - 3605.0).abs() < 1.5, "{}", lap.distance());
    }

    #[test]
    fn reversing_over_the_line_does_not_count_twice() {
        let line = rectangle();
        let mut lap = LapCounter::new(&line, point_at(1190.0));

        assert_eq!(
            drive(&line, &mut lap, 1190.0, 2450.0, 0.0),
            1,
            "one lap, 50 m into the next"
        );
        // Back over the line, 100 m behind it, then forward again across it.
        assert_eq!(drive(&line, &mut lap, 2450.0, 2300.0, 0.0), 0);
        assert_eq!(
            drive(&line, &mut lap, 2300.0, 2460.0, 0.0),
            0,
            "the same crossing again"
        );
        assert_eq!(lap.laps(), 1);
        // Driving on, the next lap is counted once.
        assert_eq!(drive(&line, &mut lap, 2460.0, 3610.0, 0.0), 1);
        assert_eq!(lap.laps(), 2);
    }

    #[test]
    fn cutting_across_the_infield_earns_nothing() {
        let line = rectangle();
        let mut lap = LapCounter::new(&line, point_at(1190.0));
        drive(&line, &mut lap, 1190.0, 1250.0, 0.0);
        let before = lap.distance();
        // From (50, 0) straight across the infield to (50, 200), which is 950 m along the
        // line, then on along the line and over the start line.
        for k in 1..=200 {
            lap.update(&line, DVec3::new(50.0, k as f64, 0.0));
        }
        let laps = drive(&line, &mut lap, 950.0, 1260.0, 0.0);
        assert_eq!(
            (laps, lap.laps()),
            (0, 0),
            "the skipped sectors were never driven"
        );
        assert!(
            lap.distance() <= before + 100.0,
            "{} after {before}",
            lap.distance()
        );
        // Going back to where it cut and driving the lap properly counts it.
        let laps = drive(&line, &mut lap, 50.0, 1210.0, 0.0);
        assert_eq!((laps, lap.laps()), (1, 1));
    }

    #[test]
    fn point_at_walks_the_line_by_arc_length() {
        let line = rectangle();
        let (p, d) = line.point_at(450.0);
        assert_eq!((p, d), (DVec3::new(400.0, 50.0, 0.0), DVec3::Y));
        // Wraps both ways.
        assert_eq!(line.point_at(1200.0 + 10.0).0, DVec3::new(10.0, 0.0, 0.0));
        assert!(line.point_at(-10.0).0.distance(DVec3::new(0.0, 10.0, 0.0)) < 1e-9);
        assert_eq!(line.point_at(-10.0).1, -DVec3::Y);
    }

    #[test]
    fn projection_follows_the_nearest_stretch() {
        let line = rectangle();
        assert_eq!(line.length(), 1200.0);
        let p = line.project(DVec3::new(410.0, 100.0, 0.0));
        assert!((p.s - 500.0).abs() < 1e-9 && (p.distance - 10.0).abs() < 1e-9);
        // Near the last projection on the bottom edge, a point by the left edge is still
        // found on the line when it is close (a corner).
        let near = line.project_near(
            DVec3::new(2.0, 5.0, 0.0),
            line.project(DVec3::new(5.0, 0.0, 0.0)),
        );
        assert!(near.distance <= 2.0 + 1e-9);
    }
}
