//! Quantized car poses for snapshots: what a client needs to draw a remote car, in at most
//! 12 bytes (the design's target for an absolute, not delta-coded, car).
//!
//! A pose is the car's position in world space and its rotation. The position is sent
//! relative to the centre of the snapshot's reference cell, quantized to 1/256 m (±2 mm),
//! 20 bits an axis: ±2048 m, which holds a whole circuit (the ring spans 1.3 km) with one
//! flag bit. A car farther out (the long road's far end) sends its own cell as three signed
//! bytes of offset and its position within it. The rotation is the smallest three components
//! of its unit quaternion, 11 bits each, plus 2 bits naming the dropped largest one (under
//! 0.1°: a millimetre or two at a car's nose). Near the reference: 1 + 60 + 35 = 96 bits,
//! 12 bytes.
//!
//! Delta coding against an acknowledged snapshot comes on top of this (the protocol issue's
//! next part); this is the absolute form it falls back to.

use crate::world_space::{CELL_SIZE, WorldPosition};
use glam::{IVec3, Quat, Vec3};

/// Position quantum, m.
pub const POSITION_STEP: f32 = 1.0 / 256.0;
/// Bits per position axis: ±2048 m in [`POSITION_STEP`]s.
pub const POSITION_BITS: u32 = 20;
/// Farthest a position may lie from the reference cell's centre without its own cell, m.
pub const NEAR_RANGE: f32 = 2048.0 - 2.0 * POSITION_STEP;
/// Bits per smallest-three quaternion component.
pub const ROTATION_BITS: u32 = 11;
/// Most bytes one pose takes (a car in a different cell from the reference).
pub const MAX_POSE_BYTES: usize = 15;

/// Writes bits into bytes, least significant first.
#[derive(Clone, Debug, Default)]
pub struct BitWriter {
    bytes: Vec<u8>,
    bits: u32,
}

impl BitWriter {
    /// Appends the low `n` bits of `value` (n ≤ 32).
    pub fn write(&mut self, value: u32, n: u32) {
        debug_assert!(n <= 32 && (n == 32 || value < (1 << n)));
        for k in 0..n {
            if self.bits.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if value >> k & 1 == 1 {
                *self.bytes.last_mut().expect("pushed") |= 1 << (self.bits % 8);
            }
            self.bits += 1;
        }
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads what a [`BitWriter`] wrote; reading past the end is an error, not a panic.
#[derive(Clone, Debug)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    bit: usize,
}

impl<'a> BitReader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        BitReader { bytes, bit: 0 }
    }

    pub fn read(&mut self, n: u32) -> Option<u32> {
        let mut value = 0;
        for k in 0..n {
            let byte = *self.bytes.get(self.bit / 8)?;
            value |= u32::from(byte >> (self.bit % 8) & 1) << k;
            self.bit += 1;
        }
        Some(value)
    }
}

/// A car's pose as the renderer needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: WorldPosition,
    pub rotation: Quat,
}

fn quantize(v: f32, step: f32, bits: u32) -> u32 {
    let half = (1i64 << (bits - 1)) as f32;
    let q = libm::roundf(v / step).clamp(-half, half - 1.0);
    (q as i64 + half as i64) as u32
}

fn dequantize(q: u32, step: f32, bits: u32) -> f32 {
    (i64::from(q) - (1i64 << (bits - 1))) as f32 * step
}

/// Largest |component| of a unit quaternion's other three: 1/√2.
const SMALLEST_RANGE: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// Appends `pose`, taken relative to snapshot reference cell `reference`.
pub fn write_pose(w: &mut BitWriter, reference: IVec3, pose: &Pose) {
    // Cell offsets beyond ±2 cells are far from f32 trouble: the sum is exact enough there.
    let offset = pose.position.cell - reference;
    let near = pose.position.local + (offset.as_vec3() * CELL_SIZE);
    let local = if offset.abs().max_element() <= 2 && near.abs().max_element() <= NEAR_RANGE {
        w.write(0, 1);
        near
    } else {
        // Its own cell, the nearest one, so the local part is within ±512 m.
        let p = WorldPosition::from_relative(pose.position.cell, pose.position.local);
        w.write(1, 1);
        for c in (p.cell - reference).to_array() {
            w.write(c.clamp(-128, 127) as i8 as u8 as u32, 8);
        }
        p.local
    };
    for c in local.to_array() {
        w.write(quantize(c, POSITION_STEP, POSITION_BITS), POSITION_BITS);
    }
    let q = pose.rotation.normalize();
    let comps = q.to_array();
    let largest = (0..4)
        .max_by(|&a, &b| comps[a].abs().total_cmp(&comps[b].abs()))
        .expect("four components");
    // q and -q are the same rotation: make the dropped one positive.
    let sign = if comps[largest] < 0.0 { -1.0 } else { 1.0 };
    w.write(largest as u32, 2);
    let step = 2.0 * SMALLEST_RANGE / ((1 << ROTATION_BITS) - 1) as f32;
    for (k, &c) in comps.iter().enumerate() {
        if k != largest {
            let v = (sign * c).clamp(-SMALLEST_RANGE, SMALLEST_RANGE) + SMALLEST_RANGE;
            w.write(
                (libm::roundf(v / step) as u32).min((1 << ROTATION_BITS) - 1),
                ROTATION_BITS,
            );
        }
    }
}

/// Reads a pose [`write_pose`] wrote; `None` when the bytes run out.
pub fn read_pose(r: &mut BitReader, reference: IVec3) -> Option<Pose> {
    let cell = if r.read(1)? == 0 {
        reference
    } else {
        let mut offset = [0i32; 3];
        for c in &mut offset {
            *c = i32::from(r.read(8)? as u8 as i8);
        }
        reference + IVec3::from_array(offset)
    };
    let mut local = [0.0f32; 3];
    for c in &mut local {
        *c = dequantize(r.read(POSITION_BITS)?, POSITION_STEP, POSITION_BITS);
    }
    // Near the reference the position may lie in a neighbouring cell: say which.
    let p = WorldPosition::from_relative(cell, Vec3::from_array(local));
    let largest = r.read(2)? as usize;
    let step = 2.0 * SMALLEST_RANGE / ((1 << ROTATION_BITS) - 1) as f32;
    let mut comps = [0.0f32; 4];
    let mut sum = 0.0;
    for (k, c) in comps.iter_mut().enumerate() {
        if k != largest {
            *c = r.read(ROTATION_BITS)? as f32 * step - SMALLEST_RANGE;
            sum += *c * *c;
        }
    }
    comps[largest] = libm::sqrtf((1.0 - sum).max(0.0));
    Some(Pose {
        position: p,
        rotation: Quat::from_array(comps).normalize(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn pose(p: DVec3, yaw: f32, pitch: f32, roll: f32) -> Pose {
        Pose {
            position: WorldPosition::from_world(p),
            rotation: Quat::from_euler(glam::EulerRot::ZXY, yaw, pitch, roll),
        }
    }

    fn round_trip(reference: IVec3, p: &Pose) -> Pose {
        let mut w = BitWriter::default();
        write_pose(&mut w, reference, p);
        let bytes = w.into_bytes();
        read_pose(&mut BitReader::new(&bytes), reference).expect("a whole pose")
    }

    #[test]
    fn a_pose_within_two_kilometres_takes_12_bytes() {
        let p = pose(DVec3::new(-300.5, 411.25, 12.0), 1.0, 0.1, -0.05);
        assert_eq!(pose_bytes(IVec3::ZERO, &p), 12);
        // The ring's far corner is in another cell but near enough.
        let corner = pose(DVec3::new(-800.0, 1000.0, 15.0), 0.0, 0.0, 0.0);
        assert_ne!(corner.position.cell, IVec3::ZERO);
        assert_eq!(pose_bytes(IVec3::ZERO, &corner), 12);
        // Another cell costs three bytes more, still within the limit.
        let far = pose(DVec3::new(12_300.0, -2_500.0, 30.0), 0.0, 0.0, 0.0);
        assert_eq!(pose_bytes(IVec3::ZERO, &far), MAX_POSE_BYTES);
    }

    #[test]
    fn positions_come_back_within_two_millimetres_anywhere_in_the_world() {
        for p in [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(511.9, -511.9, 3.3),
            DVec3::new(-1234.567, 8901.234, -55.5),
            DVec3::new(1.0e6, -2.0e4, 300.0),
        ] {
            let reference = WorldPosition::from_world(p).cell + IVec3::new(1, 0, 0);
            let got = round_trip(reference, &pose(p, 0.3, 0.0, 0.0));
            let err = (got.position.to_world() - p).abs().max_element();
            assert!(err <= 0.5 * POSITION_STEP as f64 + 1e-4, "{p}: {err} m");
        }
    }

    #[test]
    fn rotations_come_back_within_a_tenth_of_a_degree() {
        // Each kept component is within half a step, 2^-0.5 / 2047 = 3.5e-4; the angle is
        // about twice the quaternion's error: 2 x √3 x 3.5e-4 rad = 0.07°, plus the rebuilt
        // fourth component's share.
        let mut worst = 0.0f32;
        for k in 0..2000 {
            let a = k as f32 * 0.7919;
            let p = pose(DVec3::ZERO, a, 0.5 * (a * 1.3).sin(), 0.4 * (a * 0.7).cos());
            let got = round_trip(IVec3::ZERO, &p);
            worst = worst.max(got.rotation.angle_between(p.rotation));
        }
        assert!(worst.to_degrees() < 0.1, "{}°", worst.to_degrees());
    }

    #[test]
    fn truncated_bytes_are_none_not_a_panic() {
        let mut w = BitWriter::default();
        write_pose(
            &mut w,
            IVec3::ZERO,
            &pose(DVec3::new(5.0, 6.0, 7.0), 1.0, 0.0, 0.0),
        );
        let bytes = w.into_bytes();
        for n in 0..bytes.len() - 1 {
            assert!(
                read_pose(&mut BitReader::new(&bytes[..n]), IVec3::ZERO).is_none(),
                "{n}"
            );
        }
    }

    #[test]
    fn sixteen_cars_pack_back_to_back() {
        let poses: Vec<Pose> = (0..16)
            .map(|k| {
                pose(
                    DVec3::new(k as f64 * 30.0, 100.0 - k as f64, 2.0),
                    k as f32,
                    0.0,
                    0.0,
                )
            })
            .collect();
        let mut w = BitWriter::default();
        for p in &poses {
            write_pose(&mut w, IVec3::ZERO, p);
        }
        let bytes = w.into_bytes();
        // 16 x 96 bits = 192 bytes: 12 bytes a car.
        assert_eq!(bytes.len(), 192);
        let mut r = BitReader::new(&bytes);
        for p in &poses {
            let got = read_pose(&mut r, IVec3::ZERO).unwrap();
            assert!((got.position.to_world() - p.position.to_world()).length() < 0.004);
        }
    }
}
