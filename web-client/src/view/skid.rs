//! Skid marks: where a tyre on the ground slides, a dark strip is laid behind it, a segment
//! a frame, that fades away over [`FADE_S`]; at most [`MAX_SEGMENTS`] are kept (the oldest
//! go first), so the memory is bounded however long the race. The renderer's skid pass
//! (`render/skid.rs`) draws them over the road.

use crate::mesh::WheelPose;
use glam::{DVec3, Quat, Vec3};
use sim_core::vehicle::Vehicle;
use std::collections::{BTreeMap, VecDeque};

/// A tyre slides enough to mark the road past this much of the HUD's slip measure (a slip
/// ratio or angle of 0.3 is 1): 0.5 is 0.15, a locked or spinning wheel or a car well
/// sideways. Raising it leaves marks only for harder slides.
pub const SKID_AT: f32 = 0.5;
/// Marks fade out over this long, s. Raising it keeps them longer (up to the cap).
pub const FADE_S: f64 = 25.0;
/// Most segments kept: at 10 a second a wheel, four wheels of eight cars sliding at once
/// fill it in 25 s. Raising it costs 96 bytes a segment of vertices each frame.
pub const MAX_SEGMENTS: usize = 2000;
/// A mark's width, m (a tyre's tread).
pub const MARK_WIDTH_M: f32 = 0.22;
/// Marks stand this far above the road, m, so the road never shows through them.
pub const MARK_LIFT_M: f64 = 0.015;
/// A wheel that moved farther than this in a frame (a reset, a jump) starts a new mark, m.
const MAX_STEP_M: f64 = 6.0;

/// A wheel on grass or gravel rolling faster than this raises dust, m/s.
pub const DUST_FROM_MS: f32 = 4.0;

/// One wheel sliding this frame, or raising dust off the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slide {
    /// Its car and wheel.
    pub key: (u32, usize),
    /// Where its tyre meets the road, world m.
    pub at: DVec3,
    /// Along its axle, world (unit).
    pub across: Vec3,
    /// How hard it slides, 0 (not past [`SKID_AT`]: no mark) to 1: how dark its mark is.
    pub strength: f32,
    /// On the road (asphalt, kerbs), not grass or gravel.
    pub on_road: bool,
    /// How fast its tyre's tread runs, m/s.
    pub speed: f32,
}

/// The wheels of `vehicle` (car `id`, its body at `position` turned by `rotation`, its
/// wheels at `wheels`) that slide on the ground now, or roll off the road past
/// [`DUST_FROM_MS`].
pub fn slides(
    id: u32,
    vehicle: &Vehicle,
    wheels: &[WheelPose],
    position: DVec3,
    rotation: Quat,
) -> Vec<Slide> {
    vehicle
        .state
        .wheels
        .iter()
        .zip(wheels)
        .zip(&vehicle.wheels)
        .enumerate()
        .filter_map(|(k, ((state, pose), wheel))| {
            let slip =
                (state.tyre.slip_ratio.abs().max(state.tyre.slip_angle.abs()) / 0.3).min(1.0);
            let speed = state.omega.abs() * wheel.tyre.radius;
            let dusty = !state.on_road && speed > DUST_FROM_MS;
            if !state.contact || (slip <= SKID_AT && !dusty) {
                return None;
            }
            let contact = pose.hub - Vec3::Z * wheel.tyre.radius;
            Some(Slide {
                key: (id, k),
                at: position + (rotation * contact).as_dvec3(),
                across: rotation * (Quat::from_rotation_z(pose.steer) * Vec3::X),
                strength: ((slip - SKID_AT) / (1.0 - SKID_AT)).max(0.0),
                on_road: state.on_road,
                speed,
            })
        })
        .collect()
}

/// A strip of mark between two places of a wheel: each end's left and right edges, world
/// m, its darkness, and when it was laid (s).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    corners: [DVec3; 4],
    strength: f32,
    laid: f64,
}

/// A vertex of the skid pass: camera-relative m, and its opacity.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkVertex {
    pub position: [f32; 3],
    pub alpha: f32,
}

/// The marks laid so far.
#[derive(Clone, Debug, Default)]
pub struct SkidMarks {
    segments: VecDeque<Segment>,
    /// Each sliding wheel's last place: its edges and darkness.
    last: BTreeMap<(u32, usize), ([DVec3; 2], f32)>,
}

impl SkidMarks {
    /// This frame's `slides` at time `now` (s): each wheel still sliding lays the segment
    /// from its last place; a wheel no longer sliding ends its mark.
    pub fn lay(&mut self, slides: &[Slide], now: f64) {
        let mut last = BTreeMap::new();
        for s in slides.iter().filter(|s| s.strength > 0.0) {
            let half = s.across.as_dvec3() * f64::from(MARK_WIDTH_M / 2.0);
            let at = s.at + DVec3::Z * MARK_LIFT_M;
            let edges = [at - half, at + half];
            if let Some((before, strength)) = self.last.get(&s.key)
                && before[0].distance(edges[0]) < MAX_STEP_M
                && before[0].distance(edges[0]) > 0.01
            {
                if self.segments.len() >= MAX_SEGMENTS {
                    self.segments.pop_front();
                }
                self.segments.push_back(Segment {
                    corners: [before[0], before[1], edges[1], edges[0]],
                    strength: (strength + s.strength) / 2.0,
                    laid: now,
                });
            }
            last.insert(s.key, (edges, s.strength));
        }
        self.last = last;
        // Marks faded out are gone.
        while self
            .segments
            .front()
            .is_some_and(|g| now - g.laid >= FADE_S)
        {
            self.segments.pop_front();
        }
    }

    /// The darkest segment at least `away` m from `from` (world; the newest of equals):
    /// its middle and the direction across it (a test looks there for the mark in the
    /// picture).
    pub fn darkest_away_from(&self, from: DVec3, away: f64) -> Option<(DVec3, DVec3)> {
        self.segments
            .iter()
            .rev()
            .map(|g| (g, g.corners.iter().copied().sum::<DVec3>() / 4.0))
            .filter(|(_, centre)| centre.distance(from) >= away)
            .reduce(|best, next| {
                if next.0.strength > best.0.strength {
                    next
                } else {
                    best
                }
            })
            .map(|(g, centre)| (centre, (g.corners[1] - g.corners[0]).normalize_or_zero()))
    }

    /// How many segments are kept.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Two triangles a segment, relative to `eye` (world m), each vertex as opaque as its
    /// segment's darkness and age leave it at `now`.
    pub fn vertices(&self, eye: DVec3, now: f64) -> Vec<MarkVertex> {
        let mut out = Vec::with_capacity(self.segments.len() * 6);
        for g in &self.segments {
            let alpha = g.strength * (1.0 - ((now - g.laid) / FADE_S).clamp(0.0, 1.0)) as f32;
            let v = |k: usize| MarkVertex {
                position: (g.corners[k] - eye).as_vec3().to_array(),
                alpha,
            };
            out.extend([v(0), v(1), v(2), v(0), v(2), v(3)]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slide(y: f64, strength: f32) -> Slide {
        Slide {
            key: (1, 0),
            at: DVec3::new(0.0, y, 0.0),
            across: Vec3::X,
            strength,
            on_road: true,
            speed: 10.0,
        }
    }

    #[test]
    fn a_sliding_wheel_lays_a_strip_its_tread_wide_behind_it_that_fades() {
        let mut marks = SkidMarks::default();
        for k in 0..5 {
            marks.lay(&[slide(k as f64 * 0.5, 1.0)], k as f64 * 0.1);
        }
        // Five places, four segments between them.
        assert_eq!(marks.len(), 4);
        let v = marks.vertices(DVec3::ZERO, 0.4);
        assert_eq!(v.len(), 24);
        let xs: Vec<f32> = v.iter().map(|v| v.position[0]).collect();
        assert!(
            xs.iter()
                .all(|x| (x.abs() - MARK_WIDTH_M / 2.0).abs() < 1e-6),
            "{xs:?}"
        );
        assert!(
            v.iter()
                .all(|v| (v.position[2] as f64 - MARK_LIFT_M).abs() < 1e-6)
        );
        // Half faded half-way through its time, gone after it.
        let half = marks.vertices(DVec3::ZERO, 0.1 + FADE_S / 2.0);
        assert!((half[0].alpha - 0.5).abs() < 1e-3, "{}", half[0].alpha);
        marks.lay(&[], 0.4 + FADE_S);
        assert!(marks.is_empty());
    }

    #[test]
    fn a_wheel_that_stops_sliding_ends_its_mark_and_a_jump_starts_a_new_one() {
        let mut marks = SkidMarks::default();
        marks.lay(&[slide(0.0, 1.0)], 0.0);
        marks.lay(&[slide(0.5, 1.0)], 0.1);
        marks.lay(&[], 0.2);
        // Sliding again farther on: no strip across the gap.
        marks.lay(&[slide(3.0, 1.0)], 0.3);
        marks.lay(&[slide(3.5, 1.0)], 0.4);
        assert_eq!(marks.len(), 2);
        // A reset 50 m on: no strip to it.
        marks.lay(&[slide(53.5, 1.0)], 0.5);
        assert_eq!(marks.len(), 2);
    }

    #[test]
    fn the_memory_is_bounded_the_oldest_going_first() {
        let mut marks = SkidMarks::default();
        for k in 0..MAX_SEGMENTS + 500 {
            marks.lay(&[slide(k as f64 * 0.3, 0.5)], k as f64 * 1e-3);
        }
        assert_eq!(marks.len(), MAX_SEGMENTS);
        let first = marks.vertices(DVec3::ZERO, 1.0)[0].position[1];
        // 2499 segments laid, the first 499 dropped: the oldest kept starts at place 499.
        assert!((first - 499.0 * 0.3).abs() < 1e-3, "{first}");
    }
}
