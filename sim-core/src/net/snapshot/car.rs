//! A car's state in a snapshot: quantized, and coded absolute or as the residual after
//! dead-reckoning the same car in a baseline.

use super::bits::{BitReader, BitWriter};
use super::quantization::*;
use super::*;
use crate::tick::{TICK_HZ, Tick};
use crate::world::CarState;
use crate::world_space::WorldPosition;
use glam::{IVec3, Quat, Vec3};

/// Exp-Golomb order per delta field: roughly log2 of a typical residual's size.
pub(super) const EG_VELOCITY: u32 = 1;
pub(super) const EG_ANGULAR: u32 = 0;
pub(super) const EG_POSITION: u32 = 0;
pub(super) const EG_ROTATION: u32 = 0;
pub(super) const EG_STEER: u32 = 0;
pub(super) const EG_RPM: u32 = 1;
pub(super) const EG_GEAR: u32 = 0;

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
    /// The driver is on the brake (past [`BRAKE_LIGHT_AT`]): its brake lights are lit.
    pub brake: bool,
}

/// The brake pedal's travel (0 to 1) past which a car's brake lights come on (and its
/// snapshots say it brakes). Raising it leaves a light touch of the brake unlit.
pub const BRAKE_LIGHT_AT: f32 = 0.05;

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
            brake: state.input.brake > BRAKE_LIGHT_AT,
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
        w.write(u32::from(self.brake), 1);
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
            brake: r.read(1)? == 1,
        })
    }
}

/// Where `base` would be `ticks` later if its velocities changed evenly to `linvel` and
/// `angvel`: the prediction both ends make before coding the residual.
pub(super) fn dead_reckon(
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
        && dg == 0
        && car.brake == base.brake;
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
    // One bit: the brake lights changed since the baseline.
    w.write(u32::from(car.brake != base.brake), 1);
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
    let brake = base.brake != (r.read(1)? == 1);
    Some(CarSnapshot {
        cell: base.cell,
        position,
        rotation,
        linvel,
        angvel,
        steer,
        rpm,
        gear,
        brake,
    })
}
