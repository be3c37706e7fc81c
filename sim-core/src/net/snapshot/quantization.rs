//! A pose as integers: a position as its world cell and [`POSITION_STEP`]s from the cell's
//! centre (the reference cell's while near it), a rotation as its smallest three quaternion
//! components.

use super::bits::{BitReader, BitWriter};
use super::{NEAR_RANGE, POSITION_BITS, POSITION_STEP, ROTATION_BITS};
use crate::world_space::{CELL_SIZE, WorldPosition};
use glam::{IVec3, Quat, Vec3};

/// A car's pose as the renderer needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: WorldPosition,
    pub rotation: Quat,
}

/// Rounds `v / step` to the nearest integer of a signed `bits`-bit range.
pub(super) fn quantize(v: f32, step: f32, bits: u32) -> i32 {
    let half = (1i64 << (bits - 1)) as f32;
    libm::roundf(v / step).clamp(-half, half - 1.0) as i32
}

pub(super) fn bias(q: i32, bits: u32) -> u32 {
    (i64::from(q) + (1i64 << (bits - 1))) as u32
}

pub(super) fn unbias(u: u32, bits: u32) -> i32 {
    (i64::from(u) - (1i64 << (bits - 1))) as i32
}

/// Largest |component| of a unit quaternion's other three: 1/√2.
pub(super) const SMALLEST_RANGE: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// Quantized components run 0..=2·HALF, zero at HALF (exactly representable, so a level
/// car stays level).
pub(super) const ROTATION_HALF: u32 = (1 << (ROTATION_BITS - 1)) - 1;
pub(super) const ROTATION_MAX: u32 = 2 * ROTATION_HALF;

/// A rotation as its smallest three quaternion components, quantized, and which one was
/// dropped (the largest, made positive: q and -q are the same rotation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QuantRotation {
    pub largest: u8,
    pub small: [u16; 3],
}

impl QuantRotation {
    pub fn of(q: Quat) -> Self {
        let comps = q.normalize().to_array();
        let largest = (0..4)
            .max_by(|&a, &b| comps[a].abs().total_cmp(&comps[b].abs()))
            .expect("four components");
        let sign = if comps[largest] < 0.0 { -1.0 } else { 1.0 };
        let step = SMALLEST_RANGE / ROTATION_HALF as f32;
        let mut small = [0u16; 3];
        for (slot, (_, &c)) in small
            .iter_mut()
            .zip(comps.iter().enumerate().filter(|&(k, _)| k != largest))
        {
            let q = libm::roundf(sign * c / step) as i32 + ROTATION_HALF as i32;
            *slot = q.clamp(0, ROTATION_MAX as i32) as u16;
        }
        QuantRotation {
            largest: largest as u8,
            small,
        }
    }

    pub fn to_quat(self) -> Quat {
        let step = SMALLEST_RANGE / ROTATION_HALF as f32;
        let mut comps = [0.0f32; 4];
        let mut sum = 0.0;
        let mut small = self.small.iter();
        for (k, c) in comps.iter_mut().enumerate() {
            if k != usize::from(self.largest) {
                let q = i32::from(*small.next().expect("three")) - ROTATION_HALF as i32;
                *c = q as f32 * step;
                sum += *c * *c;
            }
        }
        comps[usize::from(self.largest)] = libm::sqrtf((1.0 - sum).max(0.0));
        Quat::from_array(comps).normalize()
    }

    pub(super) fn write(&self, w: &mut BitWriter) {
        w.write(u32::from(self.largest), 2);
        for &c in &self.small {
            w.write(u32::from(c), ROTATION_BITS);
        }
    }

    pub(super) fn read(r: &mut BitReader) -> Option<Self> {
        let largest = r.read(2)? as u8;
        let mut small = [0u16; 3];
        for c in &mut small {
            *c = r.read(ROTATION_BITS)? as u16;
        }
        Some(QuantRotation { largest, small })
    }
}

/// Chooses the cell a position is sent against and quantizes it there: the reference cell
/// while within [`NEAR_RANGE`] of it, else the position's own cell.
pub(super) fn quantize_position(reference: IVec3, p: WorldPosition) -> (IVec3, [i32; 3]) {
    // Cell offsets beyond ±2 cells are far from f32 trouble: the sum is exact enough there.
    let offset = p.cell - reference;
    let near = p.local + (offset.as_vec3() * CELL_SIZE);
    let (cell, local) = if offset.abs().max_element() <= 2 && near.abs().max_element() <= NEAR_RANGE
    {
        (reference, near)
    } else {
        // Its own cell, the nearest one, so the local part is within ±512 m; a cell more
        // than 127 cells from the reference is clamped (a car 130 km out: not a track).
        let p = WorldPosition::from_relative(p.cell, p.local);
        let c = reference + (p.cell - reference).clamp(IVec3::splat(-128), IVec3::splat(127));
        (c, p.local)
    };
    (
        cell,
        local
            .to_array()
            .map(|c| quantize(c, POSITION_STEP, POSITION_BITS)),
    )
}

pub(super) fn write_position(
    w: &mut BitWriter,
    reference: IVec3,
    cell: IVec3,
    position: &[i32; 3],
) {
    if cell == reference {
        w.write(0, 1);
    } else {
        w.write(1, 1);
        for c in (cell - reference).to_array() {
            w.write(c as i8 as u8 as u32, 8);
        }
    }
    for &c in position {
        w.write(bias(c, POSITION_BITS), POSITION_BITS);
    }
}

pub(super) fn read_position(r: &mut BitReader, reference: IVec3) -> Option<(IVec3, [i32; 3])> {
    let cell = if r.read(1)? == 0 {
        reference
    } else {
        let mut offset = [0i32; 3];
        for c in &mut offset {
            *c = i32::from(r.read(8)? as u8 as i8);
        }
        // Saturating: a corrupt reference near the edge of the world must not overflow.
        reference.saturating_add(IVec3::from_array(offset))
    };
    let mut position = [0i32; 3];
    for c in &mut position {
        *c = unbias(r.read(POSITION_BITS)?, POSITION_BITS);
    }
    Some((cell, position))
}

pub(super) fn position_of(cell: IVec3, position: &[i32; 3]) -> WorldPosition {
    // Near the reference the position may lie in a neighbouring cell: say which.
    WorldPosition::from_relative(
        cell,
        Vec3::from_array(position.map(|c| c as f32 * POSITION_STEP)),
    )
}

/// Appends `pose`, taken relative to snapshot reference cell `reference`: 12 bytes within
/// 2 km of it, [`super::MAX_POSE_BYTES`] beyond.
pub fn write_pose(w: &mut BitWriter, reference: IVec3, pose: &Pose) {
    let (cell, position) = quantize_position(reference, pose.position);
    write_position(w, reference, cell, &position);
    QuantRotation::of(pose.rotation).write(w);
}

/// Reads a pose [`write_pose`] wrote; `None` when the bytes run out.
pub fn read_pose(r: &mut BitReader, reference: IVec3) -> Option<Pose> {
    let (cell, position) = read_position(r, reference)?;
    Some(Pose {
        position: position_of(cell, &position),
        rotation: QuantRotation::read(r)?.to_quat(),
    })
}

/// Bytes a pose takes on its own (the bit stream rounds up to whole bytes).
pub fn pose_bytes(reference: IVec3, pose: &Pose) -> usize {
    let mut w = BitWriter::default();
    write_pose(&mut w, reference, pose);
    w.into_bytes().len()
}

/// Half a cell: the most a local coordinate can be after re-expression, m.
pub const HALF_CELL: f32 = CELL_SIZE / 2.0;
