//! What snapshots carry about each car, and how it is packed.
//!
//! A [`CarSnapshot`] is one car's state quantized to integers: its position (world-space
//! cell and 1/256 m steps from its centre), smallest-three rotation, linear and angular
//! velocity, the front wheels' steering angle, engine speed and gear. That is what a client
//! needs to draw a remote car, extrapolate it and play its engine, and what the local car is
//! reconciled with. Suspension travel and wheel spin are left out: a client derives them
//! from its own copy of the track (a ray cast per wheel, [`crate::world::World::wheel_lengths_at`],
//! as the browser's online client does) and the car's speed.
//!
//! The pose alone packs into 12 bytes ([`write_pose`]). A whole car goes out either
//! absolute ([`write_car`] without a baseline) or delta-coded against the same car in a
//! snapshot the client has acknowledged: velocities as differences, position and rotation
//! as the residual after dead-reckoning the baseline forward with the mean of the old and
//! new velocities, every residual as a zigzag Exp-Golomb code. Both ends compute the
//! prediction from the same integers (position exactly in integer arithmetic, rotation in
//! f32 with the same operations in the same order), so they cannot disagree. A car that
//! does not move costs two bits.

use crate::tick::{TICK_HZ, Tick};
use crate::world::CarState;
use crate::world_space::{CELL_SIZE, WorldPosition};
use glam::{IVec3, Quat, Vec3};
use std::collections::VecDeque;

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
/// Velocity quantum, m/s: 6 cm/s, 6 mm of dead reckoning over 100 ms. Finer steps cost a bit
/// per axis per doubling in every delta.
pub const VELOCITY_STEP: f32 = 1.0 / 16.0;
/// Bits of an absolute velocity component: ±256 m/s.
pub const VELOCITY_BITS: u32 = 13;
/// Angular velocity quantum, rad/s.
pub const ANGULAR_STEP: f32 = 1.0 / 32.0;
/// Bits of an absolute angular velocity component: ±32 rad/s.
pub const ANGULAR_BITS: u32 = 11;
/// Steering angle quantum, rad (0.45°).
pub const STEER_STEP: f32 = 1.0 / 128.0;
/// Bits of the steering angle: ±1 rad.
pub const STEER_BITS: u32 = 8;
/// Engine speed quantum, rpm.
pub const RPM_STEP: f32 = 25.0;
/// Bits of the engine speed: up to 25 575 rpm.
pub const RPM_BITS: u32 = 10;
/// Bits of the gear: -8 (reverse gears) to 7.
pub const GEAR_BITS: u32 = 4;
/// Most ticks between a baseline and the snapshot coded against it; older baselines are
/// not used (the car goes absolute).
pub const MAX_BASELINE_AGE: Tick = 240;
/// Snapshots the server keeps per room for delta coding: half a second at 60 Hz. A client
/// whose newest acknowledgement is older gets absolute cars.
pub const SERVER_HISTORY: usize = 32;
/// Snapshots a client keeps: more than the server, so every baseline the server may name
/// is still there.
pub const CLIENT_HISTORY: usize = 64;

/// Exp-Golomb order per delta field: roughly log2 of a typical residual's size.
const EG_VELOCITY: u32 = 1;
const EG_ANGULAR: u32 = 0;
const EG_POSITION: u32 = 0;
const EG_ROTATION: u32 = 0;
const EG_STEER: u32 = 0;
const EG_RPM: u32 = 1;
const EG_GEAR: u32 = 0;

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

    /// Appends `value` as an Exp-Golomb code of order `k`: small values in few bits, any
    /// value in at most 2·(32 − k) + k + 1 bits.
    pub fn write_golomb(&mut self, value: u32, k: u32) {
        let m = (u64::from(value) >> k) + 1;
        let p = 63 - m.leading_zeros();
        self.write(0, p);
        self.write(1, 1);
        self.write((m & ((1 << p) - 1)) as u32, p);
        self.write(value & ((1u64 << k) - 1) as u32, k);
    }

    /// A signed value as a zigzag Exp-Golomb code (0, -1, 1, -2, ... in increasing length).
    pub fn write_signed(&mut self, value: i32, k: u32) {
        self.write_golomb(((value << 1) ^ (value >> 31)) as u32, k);
    }

    /// Bits written so far.
    pub fn bits(&self) -> u32 {
        self.bits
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

    /// Reads a [`BitWriter::write_golomb`] code; `None` past the end or for a code no
    /// 32-bit value has.
    pub fn read_golomb(&mut self, k: u32) -> Option<u32> {
        let mut p = 0;
        while self.read(1)? == 0 {
            p += 1;
            if p > 32 - k {
                return None;
            }
        }
        let m = (1u64 << p) | u64::from(self.read(p)?);
        let value = ((m - 1) << k) | u64::from(self.read(k)?);
        u32::try_from(value).ok()
    }

    pub fn read_signed(&mut self, k: u32) -> Option<i32> {
        let z = self.read_golomb(k)?;
        Some((z >> 1) as i32 ^ -((z & 1) as i32))
    }
}

/// A car's pose as the renderer needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: WorldPosition,
    pub rotation: Quat,
}

/// Rounds `v / step` to the nearest integer of a signed `bits`-bit range.
fn quantize(v: f32, step: f32, bits: u32) -> i32 {
    let half = (1i64 << (bits - 1)) as f32;
    libm::roundf(v / step).clamp(-half, half - 1.0) as i32
}

fn bias(q: i32, bits: u32) -> u32 {
    (i64::from(q) + (1i64 << (bits - 1))) as u32
}

fn unbias(u: u32, bits: u32) -> i32 {
    (i64::from(u) - (1i64 << (bits - 1))) as i32
}

/// Largest |component| of a unit quaternion's other three: 1/√2.
const SMALLEST_RANGE: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// Quantized components run 0..=2·HALF, zero at HALF (exactly representable, so a level
/// car stays level).
const ROTATION_HALF: u32 = (1 << (ROTATION_BITS - 1)) - 1;
const ROTATION_MAX: u32 = 2 * ROTATION_HALF;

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

    fn write(&self, w: &mut BitWriter) {
        w.write(u32::from(self.largest), 2);
        for &c in &self.small {
            w.write(u32::from(c), ROTATION_BITS);
        }
    }

    fn read(r: &mut BitReader) -> Option<Self> {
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
fn quantize_position(reference: IVec3, p: WorldPosition) -> (IVec3, [i32; 3]) {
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

fn write_position(w: &mut BitWriter, reference: IVec3, cell: IVec3, position: &[i32; 3]) {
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

fn read_position(r: &mut BitReader, reference: IVec3) -> Option<(IVec3, [i32; 3])> {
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

fn position_of(cell: IVec3, position: &[i32; 3]) -> WorldPosition {
    // Near the reference the position may lie in a neighbouring cell: say which.
    WorldPosition::from_relative(
        cell,
        Vec3::from_array(position.map(|c| c as f32 * POSITION_STEP)),
    )
}

/// Appends `pose`, taken relative to snapshot reference cell `reference`: 12 bytes within
/// 2 km of it, [`MAX_POSE_BYTES`] beyond.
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

/// One car's state in a snapshot, quantized (see the module's introduction). Equal
/// snapshots are equal integers, so a client can test its prediction against the server's
/// state exactly.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CarSnapshot {
    /// The cell `position` counts from: the snapshot's reference cell, or the car's own when
    /// it is more than 2 km from the reference.
    pub cell: IVec3,
    /// From the centre of `cell`, [`POSITION_STEP`]s.
    pub position: [i32; 3],
    pub rotation: QuantRotation,
    /// World axes, [`VELOCITY_STEP`]s.
    pub linvel: [i32; 3],
    /// World axes, [`ANGULAR_STEP`]s.
    pub angvel: [i32; 3],
    /// The front wheels' steering angle (the larger one), [`STEER_STEP`]s, positive left.
    pub steer: i32,
    /// Engine speed, [`RPM_STEP`]s.
    pub rpm: i32,
    /// Gear (0 neutral, negative reverse).
    pub gear: i32,
}

impl CarSnapshot {
    /// Quantizes a car's state for a snapshot against cell `reference`.
    pub fn of(reference: IVec3, state: &CarState) -> Self {
        let (cell, position) = quantize_position(reference, state.position);
        let steer = state
            .vehicle
            .wheels
            .iter()
            .map(|w| w.steer)
            .max_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(0.0);
        let rpm = state.vehicle.engine_speed * 60.0 / std::f32::consts::TAU;
        CarSnapshot {
            cell,
            position,
            rotation: QuantRotation::of(state.rotation),
            linvel: state
                .linvel
                .to_array()
                .map(|v| quantize(v, VELOCITY_STEP, VELOCITY_BITS)),
            angvel: state
                .angvel
                .to_array()
                .map(|v| quantize(v, ANGULAR_STEP, ANGULAR_BITS)),
            steer: quantize(steer, STEER_STEP, STEER_BITS),
            rpm: libm::roundf(rpm / RPM_STEP).clamp(0.0, ((1 << RPM_BITS) - 1) as f32) as i32,
            gear: i32::from(state.vehicle.gearbox.gear).clamp(-8, 7),
        }
    }

    pub fn position(&self) -> WorldPosition {
        position_of(self.cell, &self.position)
    }

    pub fn rotation(&self) -> Quat {
        self.rotation.to_quat()
    }

    pub fn pose(&self) -> Pose {
        Pose {
            position: self.position(),
            rotation: self.rotation(),
        }
    }

    /// m/s, world axes.
    pub fn linvel(&self) -> Vec3 {
        Vec3::from_array(self.linvel.map(|v| v as f32 * VELOCITY_STEP))
    }

    /// rad/s, world axes.
    pub fn angvel(&self) -> Vec3 {
        Vec3::from_array(self.angvel.map(|v| v as f32 * ANGULAR_STEP))
    }

    /// rad, positive left.
    pub fn steer(&self) -> f32 {
        self.steer as f32 * STEER_STEP
    }

    pub fn rpm(&self) -> f32 {
        self.rpm as f32 * RPM_STEP
    }

    /// Puts what this snapshot knows into `state` (a client's own state of the car at the
    /// same tick): the body's pose and velocities, the engine speed and the gear. The rest
    /// (wheel spin, suspension, tyres, shift timing) stays as the client predicted it.
    pub fn apply_to(&self, state: &mut CarState) {
        state.position = self.position();
        state.rotation = self.rotation();
        state.linvel = self.linvel();
        state.angvel = self.angvel();
        state.vehicle.engine_speed = self.rpm() * std::f32::consts::TAU / 60.0;
        state.vehicle.gearbox.gear = self.gear as i8;
    }

    /// The largest difference from `other`, in quanta, over position, rotation and
    /// velocities (infinite in different cells or with a different dropped component).
    pub fn distance(&self, other: &CarSnapshot) -> u32 {
        if self.cell != other.cell || self.rotation.largest != other.rotation.largest {
            return u32::MAX;
        }
        let pairs = self
            .position
            .iter()
            .zip(&other.position)
            .chain(self.linvel.iter().zip(&other.linvel))
            .chain(self.angvel.iter().zip(&other.angvel));
        let rotation = self
            .rotation
            .small
            .iter()
            .zip(&other.rotation.small)
            .map(|(&a, &b)| u32::from(a.abs_diff(b)));
        pairs
            .map(|(a, b)| a.abs_diff(*b))
            .chain(rotation)
            .max()
            .unwrap_or(0)
    }

    fn write_absolute(&self, w: &mut BitWriter, reference: IVec3) {
        write_position(w, reference, self.cell, &self.position);
        self.rotation.write(w);
        for &v in &self.linvel {
            w.write(bias(v, VELOCITY_BITS), VELOCITY_BITS);
        }
        for &v in &self.angvel {
            w.write(bias(v, ANGULAR_BITS), ANGULAR_BITS);
        }
        w.write(bias(self.steer, STEER_BITS), STEER_BITS);
        w.write(self.rpm as u32, RPM_BITS);
        w.write(bias(self.gear, GEAR_BITS), GEAR_BITS);
    }

    fn read_absolute(r: &mut BitReader, reference: IVec3) -> Option<Self> {
        let (cell, position) = read_position(r, reference)?;
        let rotation = QuantRotation::read(r)?;
        let mut linvel = [0; 3];
        for v in &mut linvel {
            *v = unbias(r.read(VELOCITY_BITS)?, VELOCITY_BITS);
        }
        let mut angvel = [0; 3];
        for v in &mut angvel {
            *v = unbias(r.read(ANGULAR_BITS)?, ANGULAR_BITS);
        }
        Some(CarSnapshot {
            cell,
            position,
            rotation,
            linvel,
            angvel,
            steer: unbias(r.read(STEER_BITS)?, STEER_BITS),
            rpm: r.read(RPM_BITS)? as i32,
            gear: unbias(r.read(GEAR_BITS)?, GEAR_BITS),
        })
    }
}

/// Where `base` would be `ticks` later if its velocities changed evenly to `linvel` and
/// `angvel`: the prediction both ends make before coding the residual.
fn dead_reckon(
    base: &CarSnapshot,
    ticks: Tick,
    linvel: &[i32; 3],
    angvel: &[i32; 3],
) -> ([i32; 3], QuantRotation) {
    // Δp = (v0 + v1)/2 · VELOCITY_STEP · ticks/TICK_HZ in POSITION_STEPs: n · ratio / den,
    // rounded, in integers (the steps are powers of two, so `ratio` is exact).
    let ratio = libm::roundf(VELOCITY_STEP / POSITION_STEP) as i64;
    let den = 2 * i64::from(TICK_HZ);
    let mut position = base.position;
    for k in 0..3 {
        let n = (i64::from(base.linvel[k]) + i64::from(linvel[k])) * ticks as i64 * ratio;
        let step = (2 * n + den).div_euclid(2 * den);
        position[k] =
            position[k].saturating_add(step.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32);
    }
    let mean = Vec3::from_array(std::array::from_fn(|k| {
        // In i64: a corrupt frame's values may sum past i32 (valid ones never do, and give
        // the same float either way).
        (i64::from(base.angvel[k]) + i64::from(angvel[k])) as f32 * (0.5 * ANGULAR_STEP)
    }));
    let turn = Quat::from_scaled_axis(mean * (ticks as f32 / TICK_HZ as f32));
    (position, QuantRotation::of(turn * base.rotation.to_quat()))
}

/// Appends `car`: delta-coded when `base` (the same car in a baseline snapshot `ticks`
/// earlier) is given and in the same cell, absolute otherwise. One header bit says which.
pub fn write_car(
    w: &mut BitWriter,
    reference: IVec3,
    base: Option<(&CarSnapshot, Tick)>,
    car: &CarSnapshot,
) {
    let Some((base, ticks)) =
        base.filter(|(b, t)| b.cell == car.cell && (1..=MAX_BASELINE_AGE).contains(t))
    else {
        w.write(1, 1);
        car.write_absolute(w, reference);
        return;
    };
    w.write(0, 1);
    let (position, rotation) = dead_reckon(base, ticks, &car.linvel, &car.angvel);
    let d = |a: &[i32; 3], b: &[i32; 3]| std::array::from_fn::<i32, 3, _>(|k| a[k] - b[k]);
    let dv = d(&car.linvel, &base.linvel);
    let dw = d(&car.angvel, &base.angvel);
    let dp = d(&car.position, &position);
    let same_axis = rotation.largest == car.rotation.largest;
    let dq: [i32; 3] =
        std::array::from_fn(|k| i32::from(car.rotation.small[k]) - i32::from(rotation.small[k]));
    let (ds, dr, dg) = (
        car.steer - base.steer,
        car.rpm - base.rpm,
        car.gear - base.gear,
    );
    let still = same_axis
        && [dv, dw, dp, dq].iter().flatten().all(|&x| x == 0)
        && ds == 0
        && dr == 0
        && dg == 0;
    w.write(u32::from(still), 1);
    if still {
        return;
    }
    for x in dv {
        w.write_signed(x, EG_VELOCITY);
    }
    for x in dw {
        w.write_signed(x, EG_ANGULAR);
    }
    for x in dp {
        w.write_signed(x, EG_POSITION);
    }
    if same_axis {
        w.write(0, 1);
        for x in dq {
            w.write_signed(x, EG_ROTATION);
        }
    } else {
        w.write(1, 1);
        car.rotation.write(w);
    }
    w.write_signed(ds, EG_STEER);
    w.write_signed(dr, EG_RPM);
    w.write_signed(dg, EG_GEAR);
}

/// Reads a car [`write_car`] wrote with the same `reference` and `base`; `None` when the
/// bytes run out, a delta has no baseline, or a value is out of its range.
pub fn read_car(
    r: &mut BitReader,
    reference: IVec3,
    base: Option<(&CarSnapshot, Tick)>,
) -> Option<CarSnapshot> {
    if r.read(1)? == 1 {
        return CarSnapshot::read_absolute(r, reference);
    }
    let (base, ticks) = base.filter(|(_, t)| (1..=MAX_BASELINE_AGE).contains(t))?;
    if r.read(1)? == 1 {
        let (position, rotation) = dead_reckon(base, ticks, &base.linvel, &base.angvel);
        return Some(CarSnapshot {
            position,
            rotation,
            ..*base
        });
    }
    let mut read3 = |k: u32, from: &[i32; 3]| -> Option<[i32; 3]> {
        let mut out = [0; 3];
        for (o, &f) in out.iter_mut().zip(from) {
            *o = f.checked_add(r.read_signed(k)?)?;
        }
        Some(out)
    };
    let linvel = read3(EG_VELOCITY, &base.linvel)?;
    let angvel = read3(EG_ANGULAR, &base.angvel)?;
    let (predicted, predicted_rotation) = dead_reckon(base, ticks, &linvel, &angvel);
    let position = read3(EG_POSITION, &predicted)?;
    let rotation = if r.read(1)? == 0 {
        let mut small = [0u16; 3];
        for (s, &p) in small.iter_mut().zip(&predicted_rotation.small) {
            let v = i32::from(p).checked_add(r.read_signed(EG_ROTATION)?)?;
            *s = u16::try_from(v)
                .ok()
                .filter(|&v| u32::from(v) <= ROTATION_MAX)?;
        }
        QuantRotation {
            largest: predicted_rotation.largest,
            small,
        }
    } else {
        QuantRotation::read(r)?
    };
    let steer = base.steer.checked_add(r.read_signed(EG_STEER)?)?;
    let rpm = base.rpm.checked_add(r.read_signed(EG_RPM)?)?;
    let gear = base.gear.checked_add(r.read_signed(EG_GEAR)?)?;
    Some(CarSnapshot {
        cell: base.cell,
        position,
        rotation,
        linvel,
        angvel,
        steer,
        rpm,
        gear,
    })
}

/// The cars of one snapshot as both ends keep them: after tick `tick`, each car's id and
/// state in grid order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SnapshotCars {
    pub tick: Tick,
    pub cars: Vec<(u32, CarSnapshot)>,
}

impl SnapshotCars {
    pub fn get(&self, id: u32) -> Option<&CarSnapshot> {
        self.cars.iter().find(|(c, _)| *c == id).map(|(_, s)| s)
    }

    /// Packs the cars, each against itself in `baseline` where it is there.
    pub fn encode(&self, reference: IVec3, baseline: Option<&SnapshotCars>) -> Vec<u8> {
        let mut w = BitWriter::default();
        for (id, car) in &self.cars {
            let base = baseline.and_then(|b| Some((b.get(*id)?, self.tick.checked_sub(b.tick)?)));
            write_car(&mut w, reference, base, car);
        }
        w.into_bytes()
    }

    /// Unpacks what [`SnapshotCars::encode`] packed for cars `ids` (the grid the client
    /// knows); `None` for bytes that do not decode.
    pub fn decode(
        bytes: &[u8],
        reference: IVec3,
        baseline: Option<&SnapshotCars>,
        tick: Tick,
        ids: &[u32],
    ) -> Option<SnapshotCars> {
        let mut r = BitReader::new(bytes);
        let mut cars = Vec::with_capacity(ids.len());
        for &id in ids {
            let base = baseline.and_then(|b| Some((b.get(id)?, tick.checked_sub(b.tick)?)));
            cars.push((id, read_car(&mut r, reference, base)?));
        }
        Some(SnapshotCars { tick, cars })
    }
}

/// Snapshots kept for delta coding, by sequence number: the server keeps what it sent, a
/// client what it received.
#[derive(Clone, Debug)]
pub struct SnapshotHistory {
    capacity: usize,
    entries: VecDeque<(u32, SnapshotCars)>,
}

impl SnapshotHistory {
    pub fn new(capacity: usize) -> Self {
        SnapshotHistory {
            capacity: capacity.max(1),
            entries: VecDeque::new(),
        }
    }

    pub fn push(&mut self, seq: u32, cars: SnapshotCars) {
        if self.entries.len() == self.capacity {
            self.entries.pop_front();
        }
        self.entries.push_back((seq, cars));
    }

    pub fn get(&self, seq: u32) -> Option<&SnapshotCars> {
        self.entries
            .iter()
            .rev()
            .find(|(s, _)| *s == seq)
            .map(|(_, c)| c)
    }

    pub fn newest(&self) -> Option<(u32, &SnapshotCars)> {
        self.entries.back().map(|(s, c)| (*s, c))
    }

    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// A client's side: decodes snapshot `seq` of tick `tick` against the baseline it names
    /// (which must be here), keeps it and returns it. `None` when the baseline is gone or
    /// the bytes do not decode; the client then acknowledges nothing, and the server falls
    /// back to an older baseline or to absolute cars.
    pub fn receive(
        &mut self,
        seq: u32,
        tick: Tick,
        baseline: Option<u32>,
        reference: IVec3,
        bytes: &[u8],
        ids: &[u32],
    ) -> Option<&SnapshotCars> {
        let base = match baseline {
            Some(b) => Some(self.get(b)?),
            None => None,
        };
        let cars = SnapshotCars::decode(bytes, reference, base, tick, ids)?;
        self.push(seq, cars);
        self.entries.back().map(|(_, c)| c)
    }
}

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

    #[test]
    fn golomb_codes_round_trip_every_size_and_reject_garbage() {
        let values = [
            0u32,
            1,
            2,
            3,
            7,
            8,
            100,
            65_535,
            1 << 20,
            u32::MAX - 1,
            u32::MAX,
        ];
        for k in [0, 1, 3] {
            let mut w = BitWriter::default();
            for &v in &values {
                w.write_golomb(v, k);
                w.write_signed(v as i32, k);
            }
            let bytes = w.into_bytes();
            let mut r = BitReader::new(&bytes);
            for &v in &values {
                assert_eq!(r.read_golomb(k), Some(v), "k {k}");
                assert_eq!(r.read_signed(k), Some(v as i32), "k {k}");
            }
        }
        // Zero costs one bit at order 0, ±1 three.
        let mut w = BitWriter::default();
        w.write_signed(0, 0);
        assert_eq!(w.bits(), 1);
        w.write_signed(-1, 0);
        assert_eq!(w.bits(), 4);
        // A run of zeros longer than any code is an error, not a loop or a panic.
        assert_eq!(BitReader::new(&[0; 8]).read_golomb(0), None);
        assert_eq!(BitReader::new(&[]).read_golomb(0), None);
    }

    fn moving_car(t: f32) -> CarState {
        // A car on a 60 m circle at 30 m/s, bobbing: every field changes every tick.
        let a = t * 0.5;
        let position = WorldPosition::from_world(DVec3::new(
            60.0 * f64::from(libm::cosf(a)),
            60.0 * f64::from(libm::sinf(a)),
            0.3 + 0.01 * f64::from(libm::sinf(t * 9.0)),
        ));
        let mut vehicle = crate::vehicle::VehicleState {
            engine_speed: 600.0 + 50.0 * libm::sinf(t),
            ..Default::default()
        };
        vehicle.gearbox.gear = 3;
        vehicle.wheels = vec![
            crate::vehicle::WheelState {
                steer: 0.08,
                ..Default::default()
            };
            4
        ];
        CarState {
            position,
            rotation: Quat::from_rotation_z(a + std::f32::consts::PI)
                * Quat::from_rotation_y(0.02 * libm::sinf(t * 3.0)),
            linvel: Vec3::new(
                -30.0 * libm::sinf(a),
                30.0 * libm::cosf(a),
                0.09 * libm::cosf(t * 9.0),
            ),
            angvel: Vec3::new(0.0, 0.06 * libm::cosf(t * 3.0), 0.5),
            vehicle,
            input: Default::default(),
        }
    }

    #[test]
    fn a_delta_decodes_to_exactly_the_cars_the_server_quantized() {
        let reference = IVec3::ZERO;
        let snap = |tick: Tick| SnapshotCars {
            tick,
            cars: (0..4)
                .map(|k| {
                    (
                        k,
                        CarSnapshot::of(reference, &moving_car(tick as f32 / 120.0 + k as f32)),
                    )
                })
                .collect(),
        };
        let base = snap(100);
        for age in [2, 6, 24, MAX_BASELINE_AGE] {
            let now = snap(100 + age);
            let bytes = now.encode(reference, Some(&base));
            let ids = [0, 1, 2, 3];
            let got = SnapshotCars::decode(&bytes, reference, Some(&base), now.tick, &ids);
            assert_eq!(got.as_ref(), Some(&now), "age {age}");
            // Absolute, no baseline.
            let abs = now.encode(reference, None);
            assert_eq!(
                SnapshotCars::decode(&abs, reference, None, now.tick, &ids).as_ref(),
                Some(&now)
            );
            let per_car = bytes.len() as f32 / 4.0;
            println!(
                "age {age}: {per_car} B/car delta, {} absolute",
                abs.len() / 4
            );
            if age == 2 {
                assert!(per_car <= 6.0, "{per_car} B a car");
            }
            // Truncations fail cleanly.
            for n in 0..bytes.len() {
                assert!(
                    SnapshotCars::decode(&bytes[..n], reference, Some(&base), now.tick, &ids)
                        .is_none()
                        || n + 1 == bytes.len()
                );
            }
        }
    }

    #[test]
    fn a_car_at_rest_costs_two_bits_and_a_new_car_goes_absolute() {
        let reference = IVec3::ZERO;
        let mut state = moving_car(0.0);
        state.linvel = Vec3::ZERO;
        state.angvel = Vec3::ZERO;
        let car = CarSnapshot::of(reference, &state);
        let mut w = BitWriter::default();
        write_car(&mut w, reference, Some((&car, 2)), &car);
        assert_eq!(w.bits(), 2);
        // Car 9 is not in the baseline: it is sent whole, and the others still as deltas.
        let base = SnapshotCars {
            tick: 10,
            cars: vec![(1, car)],
        };
        let now = SnapshotCars {
            tick: 12,
            cars: vec![(1, car), (9, car)],
        };
        let bytes = now.encode(reference, Some(&base));
        assert_eq!(
            SnapshotCars::decode(&bytes, reference, Some(&base), 12, &[1, 9]),
            Some(now.clone())
        );
        // A delta without its baseline cannot be read.
        assert_eq!(
            SnapshotCars::decode(&bytes, reference, None, 12, &[1, 9]),
            None
        );
    }

    #[test]
    fn a_car_far_out_on_the_long_road_keeps_its_cell_and_deltas() {
        let reference = IVec3::ZERO;
        let mut state = moving_car(1.0);
        state.position = WorldPosition::from_world(DVec3::new(12_345.6, -2_500.25, 31.0));
        let car = CarSnapshot::of(reference, &state);
        assert_ne!(car.cell, reference);
        assert!((car.position().to_world() - state.position.to_world()).length() < 0.004);
        let base = SnapshotCars {
            tick: 0,
            cars: vec![(3, car)],
        };
        let mut moved = state.clone();
        moved.position =
            WorldPosition::from_world(state.position.to_world() + DVec3::new(0.5, 0.0, 0.0));
        let now = SnapshotCars {
            tick: 2,
            cars: vec![(3, CarSnapshot::of(reference, &moved))],
        };
        let bytes = now.encode(reference, Some(&base));
        assert_eq!(
            SnapshotCars::decode(&bytes, reference, Some(&base), 2, &[3]),
            Some(now)
        );
    }

    #[test]
    fn quantized_fields_come_back_within_half_a_step() {
        let state = moving_car(2.0);
        let car = CarSnapshot::of(IVec3::ZERO, &state);
        assert!((car.linvel() - state.linvel).abs().max_element() <= VELOCITY_STEP / 2.0);
        assert!((car.angvel() - state.angvel).abs().max_element() <= ANGULAR_STEP / 2.0);
        assert!((car.steer() - 0.08).abs() <= STEER_STEP / 2.0);
        let rpm = state.vehicle.engine_speed * 60.0 / std::f32::consts::TAU;
        assert!((car.rpm() - rpm).abs() <= RPM_STEP / 2.0);
        assert_eq!(car.gear, 3);
        // A level car stays exactly level: zero is a quantization level.
        let level = QuantRotation::of(Quat::IDENTITY).to_quat();
        assert_eq!(level, Quat::IDENTITY);
    }

    #[test]
    fn the_history_forgets_the_oldest_and_a_client_decodes_against_what_it_kept() {
        let reference = IVec3::ZERO;
        let mut server = SnapshotHistory::new(4);
        let mut client = SnapshotHistory::new(8);
        for seq in 0..10u32 {
            let tick = u64::from(seq) * 2;
            let now = SnapshotCars {
                tick,
                cars: vec![(
                    0,
                    CarSnapshot::of(reference, &moving_car(tick as f32 / 120.0)),
                )],
            };
            // The client acknowledged the one before.
            let baseline = seq.checked_sub(1).filter(|b| server.get(*b).is_some());
            let bytes = now.encode(reference, baseline.and_then(|b| server.get(b)));
            let got = client
                .receive(seq, tick, baseline, reference, &bytes, &[0])
                .cloned();
            assert_eq!(got, Some(now.clone()));
            server.push(seq, now);
        }
        assert!(server.get(5).is_none() && server.get(6).is_some());
        assert_eq!(server.newest().map(|(s, _)| s), Some(9));
        // A baseline the client no longer has: nothing decoded, nothing kept.
        assert!(
            client
                .receive(10, 20, Some(0), reference, &[0], &[0])
                .is_none()
        );
    }
}
