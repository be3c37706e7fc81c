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
//!
//! - `bits`: the bit stream and its Exp-Golomb codes.
//! - `quantization`: poses as integers: positions by cell, rotations as their smallest three.
//! - `car`: a car's quantized state, coded absolute or as a delta against a baseline.
//! - `history`: the cars of a snapshot, and the snapshots each end keeps as baselines.

mod bits;
mod car;
mod history;
mod quantization;

pub use bits::{BitReader, BitWriter};
pub use car::{BRAKE_LIGHT_AT, CarSnapshot, read_car, write_car};
pub use history::{SnapshotCars, SnapshotHistory};
pub use quantization::{HALF_CELL, Pose, QuantRotation, pose_bytes, read_pose, write_pose};

use crate::tick::Tick;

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

#[cfg(test)]
mod tests {
    use super::car::*;
    use super::quantization::*;
    use super::*;
    use crate::world::CarState;
    use crate::world_space::WorldPosition;
    use glam::DVec3;
    use glam::{IVec3, Quat, Vec3};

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
    fn the_brake_lights_travel_whole_and_as_a_delta_and_a_still_car_braking_costs_its_bits() {
        let reference = IVec3::ZERO;
        let mut state = moving_car(0.5);
        let off = CarSnapshot::of(reference, &state);
        state.input.brake = 0.8;
        let on = CarSnapshot::of(reference, &state);
        assert!(on.brake && !off.brake);
        for (base, car) in [(off, on), (on, off), (on, on)] {
            let before = SnapshotCars {
                tick: 10,
                cars: vec![(1, base)],
            };
            let now = SnapshotCars {
                tick: 12,
                cars: vec![(1, car)],
            };
            for baseline in [None, Some(&before)] {
                let bytes = now.encode(reference, baseline);
                let got = SnapshotCars::decode(&bytes, reference, baseline, 12, &[1]).unwrap();
                assert_eq!(got.cars[0].1.brake, car.brake);
            }
        }
        // A car at rest that starts braking is no longer "still": the change is sent.
        state.linvel = Vec3::ZERO;
        state.angvel = Vec3::ZERO;
        let rest = CarSnapshot::of(reference, &state);
        let rest_off = CarSnapshot {
            brake: false,
            ..rest
        };
        let mut w = BitWriter::default();
        write_car(&mut w, reference, Some((&rest_off, 2)), &rest);
        assert!(w.bits() > 2);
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
