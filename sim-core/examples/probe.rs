use glam::DVec3;
use sim_core::blueprint::*;
use sim_core::input::DriverInput;
use sim_core::world::{Spawn, World};
use sim_core::world_space::WorldPosition;

fn prismatic(name: &str, x: f32, y: f32, rz: f32, front: bool) -> PrismaticBlueprint {
    PrismaticBlueprint {
        name: name.into(),
        joint_mount: [x, y, 0.25],
        joint_axis: [0.0, 0.0, -1.0],
        roll_point: [0.0, y, rz],
        roll_axis: [0.0, 1.0, 0.0],
        default_rotation: if x < 0.0 { 3.14159 } else { 0.0 },
        max_steering_rotation: if front { 0.2 } else { 0.0 },
        drive: if front { 0.0 } else { 1.0 },
        brake: if front { 1.0 } else { 0.8 },
        hand_brake: if front { 0.0 } else { 1.0 },
        brake_torque: 1500.0,
        inertia: 1.0,
        mass: 30.0,
        spring_length: 0.3,
        spring_stiffness: 50000.0,
        damping_bump: 3000.0,
        damping_rebound: 5000.0,
        min_length: 0.075,
        max_length: 0.3,
        toe: 0.0,
    }
}

fn wheel(r: f32) -> WheelBlueprint {
    let cl = if r > 0.31 { 6.0e4 } else { 3.5e4 };
    WheelBlueprint {
        id: "w".into(),
        name: "w".into(),
        width: 0.2,
        hub_offset: 0.0,
        radius: r,
        tyre: TyreBlueprint {
            name: "t".into(),
            radius: r,
            lateral_stiffness: 2.3e5,
            vertical_stiffness: 2.0e5,
            torsional_stiffness: 3.0e4,
            my_lat: 1.4,
            my_long: 1.5,
            my_slide: 1.2,
            slip_peak_lat: 0.2,
            slip_slide_lat: 0.5,
            stiffness_lat: cl,
            slip_peak_long: 0.15,
            slip_slide_long: 0.5,
            stiffness_long: 8.0e4,
            lateral_damping: 0.03 * 2.3e5,
            vertical_damping: 0.0015 * 2.0e5,
            torsional_damping: 0.005 * 3.0e4,
            rolling_resistance: 0.012,
        },
    }
}

fn main() {
    let sus = vec![
        prismatic("Left Front", -0.78, 1.22, 0.3, true),
        prismatic("Right Front", 0.78, 1.22, 0.3, true),
        prismatic("Left Rear", -0.80, -1.08, 0.25, false),
        prismatic("Right Rear", 0.80, -1.08, 0.25, false),
    ];
    let car = CarBlueprint {
        id: "p917".into(),
        name: "917".into(),
        rigid_body: RigidBodyBlueprint {
            mass: 1000.0,
            inertia: [900.0, 300.0, 1000.0],
            centre_of_mass: [0.0; 3],
        },
        engine: EngineBlueprint {
            torque: 700.0,
            max_speed: 700.0,
            idle_speed: 84.0,
            inertia: 0.2,
            full_throttle: default_full_curve(700.0, 700.0),
            zero_throttle: default_zero_curve(700.0, 700.0),
        },
        gearbox: GearboxBlueprint {
            auto: true,
            ratios: DEFAULT_GEAR_RATIOS.to_vec(),
            reverse: 3.2,
            final_drive: 3.2,
            shift_time: 0.12,
            upshift_speed: 644.0,
            downshift_speed: 350.0,
        },
        clutch: ClutchBlueprint {
            max_torque: 1050.0,
            engage_speed: 84.0 + 0.3 * 616.0,
        },
        differential: DifferentialBlueprint::Open,
        aero: None,
        collider: ColliderBlueprint {
            half_extents: [0.9, 1.8, 0.35],
            offset: [0.0, 0.0, 0.15],
            friction: 0.5,
            restitution: 0.1,
        },
        suspensions: sus.clone(),
    };
    let wheels = sus
        .iter()
        .enumerate()
        .map(|(i, s)| WheelAssembly {
            name: format!("W{i}"),
            suspension: s.clone(),
            wheel: wheel(if i < 2 { 0.3 } else { 0.33 }),
        })
        .collect();
    let asm = Assembly {
        name: "a".into(),
        car,
        wheels,
    };
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(|s| s.as_str()).unwrap_or("idle");
    let speed: f32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let pos = WorldPosition::from_world(DVec3::ZERO);
    let mut w = World::flat(pos);
    let id = w.spawn(
        &asm,
        Spawn {
            position: pos,
            heading: 0.0,
            speed,
        },
    );
    let start = w.world_position(id).unwrap();
    for t in 0..(120 * 12) {
        let input = match mode {
            "accel" => DriverInput {
                throttle: 1.0,
                ..Default::default()
            },
            "brake" => DriverInput {
                brake: 1.0,
                ..Default::default()
            },
            "turn" => DriverInput {
                throttle: 0.3,
                steering: 0.5,
                ..Default::default()
            },
            _ => DriverInput::default(),
        };
        w.set_input(id, input);
        w.step();
        if t % 60 == 0 {
            let f = w.body_frame(id).unwrap();
            let v = w.vehicle(id).unwrap();
            let p = w.world_position(id).unwrap();
            let ws = &v.state.wheels;
            println!(
                "t={:.2} pos=({:.3},{:.3},{:.4}) v={:.2}km/h gear={} rpm={:.0} len=[{:.4} {:.4}] om=[{:.1} {:.1}] fz=[{:.0} {:.0}] fx=[{:.0} {:.0}] fy=[{:.0} {:.0}] yaw={:.3}",
                t as f32 / 120.0,
                p.x,
                p.y,
                p.z,
                f.linvel.length() * 3.6,
                v.state.gearbox.gear,
                v.rpm(),
                ws[0].length,
                ws[2].length,
                ws[0].omega,
                ws[2].omega,
                ws[0].tyre.fz,
                ws[2].tyre.fz,
                ws[0].tyre.fx,
                ws[2].tyre.fx,
                ws[0].tyre.fy,
                ws[2].tyre.fy,
                f.angvel.z
            );
        }
    }
    let end = w.world_position(id).unwrap();
    println!("moved {:?}", end - start);
}
