//! The interpolation buffer a client draws remote cars from: poses by server tick, sampled
//! a little in the past so there are usually two snapshots around the moment drawn.
//!
//! Positions are interpolated in world space through [`WorldPosition`] differences (exact
//! across cell borders), rotations by slerp on the shorter arc. Past the newest pose the
//! buffer extrapolates along the last motion for at most [`MAX_EXTRAPOLATION`] ticks and
//! then holds, so a late packet makes a car coast briefly rather than jump or fly off.

use crate::snapshot::Pose;
use crate::tick::Tick;
use crate::world_space::WorldPosition;
use glam::DVec3;
use std::collections::VecDeque;

/// Poses kept per car: two seconds at 60 Hz.
pub const CAPACITY: usize = 120;
/// Longest extrapolation past the newest pose, ticks (100 ms).
pub const MAX_EXTRAPOLATION: f64 = 12.0;

/// One car's recent poses, oldest first.
#[derive(Clone, Debug, Default)]
pub struct InterpolationBuffer {
    poses: VecDeque<(Tick, Pose)>,
}

impl InterpolationBuffer {
    /// Adds the pose of server tick `tick`; older or repeated ticks (reordered packets) are
    /// ignored.
    pub fn push(&mut self, tick: Tick, pose: Pose) {
        if self.poses.back().is_some_and(|&(t, _)| t >= tick) {
            return;
        }
        if self.poses.len() == CAPACITY {
            self.poses.pop_front();
        }
        self.poses.push_back((tick, pose));
    }

    pub fn newest_tick(&self) -> Option<Tick> {
        self.poses.back().map(|&(t, _)| t)
    }

    /// The pose at fractional server tick `at`: interpolated between the two poses around
    /// it, the oldest pose before the buffer starts, extrapolated a little after it ends.
    pub fn sample(&self, at: f64) -> Option<Pose> {
        let (first_tick, first) = *self.poses.front()?;
        if at <= first_tick as f64 || self.poses.len() == 1 {
            return Some(first);
        }
        let k = self.poses.partition_point(|&(t, _)| (t as f64) <= at);
        let (a, b) = if k < self.poses.len() {
            (self.poses[k - 1], self.poses[k])
        } else {
            // Past the newest: continue the last segment's motion, briefly.
            let n = self.poses.len();
            (self.poses[n - 2], self.poses[n - 1])
        };
        let span = (b.0 - a.0) as f64;
        let mut f = (at - a.0 as f64) / span;
        if k >= self.poses.len() {
            f = f.min(1.0 + MAX_EXTRAPOLATION / span);
        }
        Some(blend(&a.1, &b.1, f))
    }
}

/// `a` moved a fraction `f` of the way to `b` (f may exceed 1 to extrapolate).
fn blend(a: &Pose, b: &Pose, f: f64) -> Pose {
    let pa = a.position.to_world();
    let delta: DVec3 = b.position.to_world() - pa;
    let position = WorldPosition::from_world(pa + delta * f);
    let rotation = if f <= 1.0 {
        a.rotation.slerp(b.rotation, f as f32)
    } else {
        // Extrapolate the rotation by repeating the last step's turn.
        let step = b.rotation * a.rotation.inverse();
        let (axis, angle) = step.to_axis_angle();
        glam::Quat::from_axis_angle(axis, angle * (f as f32 - 1.0)) * b.rotation
    };
    Pose { position, rotation }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn at(x: f64, yaw: f32) -> Pose {
        Pose {
            position: WorldPosition::from_world(DVec3::new(x, 0.0, 0.0)),
            rotation: Quat::from_rotation_z(yaw),
        }
    }

    fn x(p: Pose) -> f64 {
        p.position.to_world().x
    }

    #[test]
    fn between_two_snapshots_the_pose_is_interpolated() {
        let mut buf = InterpolationBuffer::default();
        buf.push(100, at(0.0, 0.0));
        buf.push(102, at(2.0, 0.2));
        let mid = buf.sample(101.0).unwrap();
        assert!((x(mid) - 1.0).abs() < 1e-9);
        assert!((mid.rotation.angle_between(Quat::from_rotation_z(0.1))) < 1e-5);
        // Before the buffer: the oldest pose.
        assert_eq!(x(buf.sample(50.0).unwrap()), 0.0);
    }

    #[test]
    fn across_a_cell_border_the_motion_stays_smooth() {
        // Cells are 1024 m: 511.9 and 512.1 lie in different cells.
        let mut buf = InterpolationBuffer::default();
        buf.push(0, at(511.9, 0.0));
        buf.push(2, at(512.1, 0.0));
        let mid = buf.sample(1.0).unwrap();
        assert!((x(mid) - 512.0).abs() < 1e-4, "{}", x(mid));
    }

    #[test]
    fn a_late_snapshot_means_a_short_coast_then_a_hold() {
        let mut buf = InterpolationBuffer::default();
        buf.push(0, at(0.0, 0.0));
        buf.push(2, at(1.0, 0.0)); // 0.5 m a tick
        // 4 ticks past the newest: extrapolated 2 m further.
        assert!((x(buf.sample(6.0).unwrap()) - 3.0).abs() < 1e-9);
        // Far past: held at MAX_EXTRAPOLATION ticks' worth (6 m further).
        assert!((x(buf.sample(100.0).unwrap()) - 7.0).abs() < 1e-9);
    }

    #[test]
    fn reordered_and_repeated_snapshots_are_ignored_and_old_ones_fall_out() {
        let mut buf = InterpolationBuffer::default();
        buf.push(10, at(10.0, 0.0));
        buf.push(8, at(999.0, 0.0));
        buf.push(10, at(999.0, 0.0));
        assert_eq!(buf.newest_tick(), Some(10));
        assert_eq!(x(buf.sample(10.0).unwrap()), 10.0);
        for t in 11..(11 + CAPACITY as u64) {
            buf.push(t, at(t as f64, 0.0));
        }
        // The first pose is gone: sampling before the buffer gives the oldest kept.
        assert_eq!(x(buf.sample(0.0).unwrap()), 11.0);
    }
}
