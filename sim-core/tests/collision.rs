//! Contacts of the chassis: cars against the track's walls and against each other, and a
//! car put back on its wheels by `World::reset_car`.

use glam::{DVec3, Quat, Vec3};
use rapier3d::parry::query::contact;
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::Pose;
use sim_core::blueprint::{Assembly, builtin_source, load_assembly};
use sim_core::input::DriverInput;
use sim_core::tick::TICK_HZ;
use sim_core::track::Track;
use sim_core::world::{Spawn, World};
use sim_core::world_space::WorldPosition;

fn car(path: &str) -> Assembly {
    load_assembly(&builtin_source(), path).unwrap().assembly
}

fn ring() -> Track {
    sim_core::track::builtin_track("ring").unwrap()
}

/// Horizontal distance from `p` to the closed drive line, m.
fn off_line(track: &Track, p: DVec3) -> f64 {
    let l = &track.drive_line;
    let p = p.truncate();
    (0..l.len())
        .map(|i| {
            let (a, b) = (l[i].truncate(), l[(i + 1) % l.len()].truncate());
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            p.distance(a + (b - a) * t)
        })
        .fold(f64::MAX, f64::min)
}

const FULL_THROTTLE: DriverInput = DriverInput {
    steering: 0.0,
    throttle: 1.0,
    brake: 0.0,
    handbrake: 0.0,
    shift: 0,
};

/// Runs the 917 from the first grid slot of the ring at `speed` m/s, turned `angle` rad
/// off the slot's heading (positive: toward the left wall), at full throttle for `seconds`.
/// Returns the largest distance of the car's centre from the drive line and its lowest
/// height relative to the slot.
fn into_the_ring_wall(speed: f32, angle: f32, seconds: f32) -> (f64, f64, f32) {
    let track = ring();
    let mut world = World::on_track(&track).unwrap();
    let slot = track.start_slots[0];
    let spawn = Spawn {
        heading: slot.heading + angle,
        ..Spawn::on_slot(&slot, speed)
    };
    let id = world.spawn(&car("CarAssembly1.xml"), spawn);
    world.set_input(id, FULL_THROTTLE);
    let (mut widest, mut lowest, mut fastest) = (0.0f64, f64::MAX, 0.0f32);
    for _ in 0..(seconds * TICK_HZ as f32) as u32 {
        world.step();
        let p = world.world_position(id).unwrap();
        widest = widest.max(off_line(&track, p));
        lowest = lowest.min(p.z - slot.position.z);
        fastest = fastest.max(world.body_frame(id).unwrap().linvel.length());
    }
    (widest, lowest, fastest)
}

/// Distance of the ring's walls from its centreline on the start straight, m: half the
/// 14 m road plus 12 m of grass (no kerbs on the straight).
const RING_WALL: f64 = 19.0;

#[test]
fn the_917_flat_out_into_the_ring_wall_stays_on_the_track() {
    // 0.5 rad to the left at 270 km/h is the hit that used to carry the car over the
    // single-sheet wall and out of the world; the rest sweep glancing to square-on hits
    // on both walls, at 270 and 300 km/h.
    for speed in [75.0, 83.3] {
        for angle in [
            0.5f32, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5, -0.3, -0.5, -1.0,
        ] {
            let (widest, lowest, fastest) = into_the_ring_wall(speed, angle, 3.0);
            let what = format!("{} km/h at {angle} rad", speed * 3.6);
            assert!(fastest * 3.6 > 250.0, "{what}: only {fastest} m/s");
            assert!(widest > RING_WALL - 2.5, "{what}: never reached the wall");
            // The centre stays a half car width inside the wall's face.
            assert!(widest < RING_WALL - 0.5, "{what}: {widest} m from the line");
            // The body's origin (0.3 m above the road at rest) never sinks below the
            // road: the car neither falls through nor tips over the wall.
            assert!(lowest > 0.0, "{what}: {lowest} m below the slot");
        }
    }
}

/// The pose of car `id`'s chassis box and the box.
fn chassis(world: &World, assembly: &Assembly, id: sim_core::ids::EntityId) -> (Pose, Cuboid) {
    let frame = world.body_frame(id).unwrap();
    let col = &assembly.car.collider;
    let pose = Pose::from_parts(frame.translation, frame.rotation)
        * Pose::from_translation(Vec3::from_array(col.offset));
    (pose, Cuboid::new(Vec3::from_array(col.half_extents)))
}

#[test]
fn two_cars_driven_head_on_stop_against_each_other_without_interpenetrating() {
    let assembly = car("CarAssembly1.xml");
    let mut world = World::flat(WorldPosition::from_world(DVec3::ZERO));
    let at = |y: f64| WorldPosition::from_world(DVec3::new(0.0, y, 0.0));
    // 72 km/h each, a 40 m/s closing speed, at full throttle to the end.
    let a = world.spawn(
        &assembly,
        Spawn {
            position: at(0.0),
            heading: 0.0,
            speed: 20.0,
        },
    );
    let b = world.spawn(
        &assembly,
        Spawn {
            position: at(30.0),
            heading: std::f32::consts::PI,
            speed: 20.0,
        },
    );
    world.set_input(a, FULL_THROTTLE);
    world.set_input(b, FULL_THROTTLE);
    let mut deepest = 0.0f32;
    for _ in 0..3 * TICK_HZ {
        world.step();
        let ((pa, ca), (pb, cb)) = (chassis(&world, &assembly, a), chassis(&world, &assembly, b));
        if let Some(c) = contact(&pa, &ca, &pb, &cb, 0.0).unwrap() {
            deepest = deepest.max(-c.dist);
        }
    }
    let (fa, fb) = (world.body_frame(a).unwrap(), world.body_frame(b).unwrap());
    assert!(
        deepest < 0.05,
        "the chassis sank {deepest} m into each other"
    );
    // They met: neither is still doing anything like 72 km/h, and they are still in
    // front of each other, on their wheels.
    assert!(fb.translation.y > fa.translation.y, "they passed through");
    for f in [fa, fb] {
        assert!(f.linvel.length() < 5.0, "still moving at {}", f.linvel);
        assert!((f.rotation * Vec3::Z).z > 0.9, "knocked over");
    }
}

#[test]
fn a_car_rolled_onto_its_roof_is_put_back_on_its_wheels_by_reset_car() {
    let assembly = car("CarAssembly1.xml");
    let mut world = World::flat(WorldPosition::from_world(DVec3::ZERO));
    let spawn = Spawn {
        position: WorldPosition::from_world(DVec3::ZERO),
        heading: 0.3,
        speed: 0.0,
    };
    let id = world.spawn(&assembly, spawn);
    for _ in 0..TICK_HZ / 2 {
        world.step();
    }
    // Throw it up at 6 m/s, rolling about its length at the rate that turns it half over
    // in the 1.2 s it flies.
    let v = world.vehicle(id).unwrap();
    let (mass, roll_inertia) = (v.mass, v.inertia.y);
    let forward = Quat::from_rotation_z(spawn.heading) * Vec3::Y;
    world.apply_impulse(id, Vec3::Z * mass * 6.0, forward * roll_inertia * 2.6);
    for _ in 0..4 * TICK_HZ {
        world.step();
    }
    let up = |world: &World| world.body_frame(id).unwrap().rotation * Vec3::Z;
    assert!(up(&world).z < -0.9, "not on its roof: up is {}", up(&world));

    assert!(world.reset_car(id, spawn));
    for _ in 0..TICK_HZ {
        world.step();
    }
    let frame = world.body_frame(id).unwrap();
    assert!(up(&world).z > 0.999, "not upright: up is {}", up(&world));
    assert!(
        frame.linvel.length() < 0.05,
        "still moving: {}",
        frame.linvel
    );
    let p = world.world_position(id).unwrap();
    assert!(p.truncate().length() < 0.05, "not where it was put: {p}");
}

#[test]
fn a_car_reset_to_a_slot_runs_exactly_as_a_car_spawned_there() {
    let track = ring();
    let slot = track.start_slots[0];
    let assembly = car("CarAssembly1.xml");
    let spawn = Spawn::on_slot(&slot, 20.0);
    let driving = DriverInput {
        steering: 0.05,
        ..FULL_THROTTLE
    };
    // One car drives 3 s, turning out onto the grass, then is reset to the slot.
    let mut reset = World::on_track(&track).unwrap();
    let id = reset.spawn(&assembly, Spawn::on_slot(&slot, 0.0));
    reset.set_input(
        id,
        DriverInput {
            steering: 0.4,
            ..FULL_THROTTLE
        },
    );
    for _ in 0..3 * TICK_HZ {
        reset.step();
    }
    assert!(reset.vehicle(id).unwrap().state.gearbox != Default::default());
    assert!(reset.reset_car(id, spawn));
    reset.set_input(id, driving);
    // The other world idles as long, then spawns its car at the slot: same tick, same id.
    let mut fresh = World::on_track(&track).unwrap();
    for _ in 0..3 * TICK_HZ {
        fresh.step();
    }
    let other = fresh.spawn(&assembly, spawn);
    assert_eq!(other, id);
    fresh.set_input(other, driving);
    let mut worst = 0.0f64;
    for _ in 0..2 * TICK_HZ {
        reset.step();
        fresh.step();
        let (p, q) = (
            reset.world_position(id).unwrap(),
            fresh.world_position(id).unwrap(),
        );
        worst = worst.max(p.distance(q));
    }
    assert!(worst < 1e-4, "the trajectories part by {worst} m");
    assert_eq!(
        reset.vehicle(id).unwrap().state,
        fresh.vehicle(id).unwrap().state
    );
    assert_eq!(reset.state_digest(), fresh.state_digest(), "bit for bit");
}

#[test]
fn a_917_with_a_convex_hull_body_also_stays_inside_the_ring_wall() {
    // A wedge as long and wide as the default box: low nose, full-height tail.
    let mut source = builtin_source();
    let file = "Cars/Blueprints/p917.xml";
    let text = source.files[file].replacen(
        "<Suspension>",
        r#"<Collider points="-0.9 1.82 -0.2, 0.9 1.82 -0.2, -0.9 -1.82 -0.2, 0.9 -1.82 -0.2,
            -0.9 1.82 0.1, 0.9 1.82 0.1, -0.8 -1.82 0.5, 0.8 -1.82 0.5"/>
      <Suspension>"#,
        1,
    );
    source.insert(file, text);
    let wedge = load_assembly(&source, "CarAssembly1.xml").unwrap().assembly;
    assert_eq!(wedge.car.collider.hull.as_ref().map(Vec::len), Some(8));
    let track = ring();
    let mut world = World::on_track(&track).unwrap();
    let slot = track.start_slots[0];
    let spawn = Spawn {
        heading: slot.heading + 0.5,
        ..Spawn::on_slot(&slot, 75.0)
    };
    let id = world.spawn(&wedge, spawn);
    world.set_input(id, FULL_THROTTLE);
    let mut widest = 0.0f64;
    for _ in 0..3 * TICK_HZ {
        world.step();
        widest = widest.max(off_line(&track, world.world_position(id).unwrap()));
    }
    let p = world.world_position(id).unwrap();
    assert!(
        widest > RING_WALL - 2.5,
        "never reached the wall: {widest} m"
    );
    assert!(widest < RING_WALL - 0.5, "{widest} m from the line");
    assert!(p.z > slot.position.z, "fell to {p}");
}

#[test]
fn a_removed_car_leaves_the_others_driving_as_if_it_had_never_been() {
    use sim_core::blueprint::{builtin_source, load_assembly};
    use sim_core::input::DriverInput;
    use sim_core::world::{Spawn, World};
    use sim_core::world_space::WorldPosition;
    let hatch = load_assembly(&builtin_source(), "Hatch.xml")
        .unwrap()
        .assembly;
    let at = |x: f64| Spawn {
        position: WorldPosition::from_world(glam::DVec3::new(x, 0.0, 0.0)),
        heading: 0.0,
        speed: 10.0,
    };
    let run = |with_other: bool| {
        let mut world = World::flat(WorldPosition::from_world(glam::DVec3::ZERO));
        let other = with_other.then(|| world.spawn(&hatch, at(-50.0)));
        let id = world.spawn(&hatch, at(0.0));
        if let Some(other) = other {
            assert!(world.remove_car(other));
            assert!(!world.remove_car(other), "gone already");
            assert!(world.vehicle(other).is_none());
        }
        world.set_input(
            id,
            DriverInput {
                throttle: 0.5,
                ..Default::default()
            },
        );
        for _ in 0..240 {
            world.step();
        }
        world.world_position(id).unwrap()
    };
    // Far apart, never touching: the survivor's path is the lone car's to the bit.
    assert_eq!(run(true), run(false));
}
