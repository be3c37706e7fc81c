//! End-to-end tests of the loader: the shipped blueprints, each kind of error with its
//! position, and robustness against broken input.

use super::car::roll_lever;
use super::*;
use std::path::PathBuf;

const EPS: f32 = 1e-4;

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= EPS * b.abs().max(1.0)
}

fn assert_close(a: f32, b: f32, what: &str) {
    assert!(close(a, b), "{what}: {a} != {b}");
}

fn assert_curve(a: &[(f32, f32)], b: &[(f32, f32)], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for (p, q) in a.iter().zip(b) {
        assert!(close(p.0, q.0) && close(p.1, q.1), "{what}: {a:?} vs {b:?}");
    }
}

fn load_builtin(path: &str) -> Loaded {
    load_assembly(&builtin_source(), path).unwrap_or_else(|diags| {
        panic!("{path} fails to load:\n{}", render(&diags));
    })
}

fn render(diags: &[Diagnostic]) -> String {
    diags.iter().map(|d| format!("  {d}\n")).collect::<String>()
}

fn errors(diags: &[Diagnostic]) -> Vec<&Diagnostic> {
    diags.iter().filter(|d| d.is_error()).collect()
}

/// The built-in files with `from` replaced by `to` (once, or everywhere with `all`) in `file`.
fn builtin_with(file: &str, from: &str, to: &str, all: bool) -> MemorySource {
    let mut source = builtin_source();
    let text = source.files.get(file).expect("a built-in file").clone();
    assert!(text.contains(from), "`{from}` is not in {file}");
    let changed = if all {
        text.replace(from, to)
    } else {
        text.replacen(from, to, 1)
    };
    source.insert(file, changed);
    source
}

/// 1-based (line, column) just after the first occurrence of `prefix` in `text`.
fn after(text: &str, prefix: &str) -> (u32, u32) {
    let at = text.find(prefix).expect("prefix in text") + prefix.len();
    let before = &text[..at];
    let line = before.matches('\n').count() as u32 + 1;
    let column = before.rsplit('\n').next().unwrap().chars().count() as u32 + 1;
    (line, column)
}

/// The only error among `diags` whose message contains `needle`.
fn the_error(diags: &[Diagnostic], needle: &str) -> Diagnostic {
    let found: Vec<&Diagnostic> = errors(diags)
        .into_iter()
        .filter(|d| d.message.contains(needle))
        .collect();
    assert_eq!(
        found.len(),
        1,
        "expected one error containing `{needle}`, got:\n{}",
        render(diags)
    );
    found[0].clone()
}

fn at(d: &Diagnostic) -> (&str, u32, u32) {
    (d.file.as_str(), d.line, d.column)
}

/// The repository's `blueprints/` folder, when the tests run from a checkout.
fn blueprints_dir() -> Option<PathBuf> {
    let from_manifest = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../blueprints"));
    if from_manifest.is_dir() {
        return Some(from_manifest);
    }
    // Compiled from elsewhere (a scratch crate naming this module by path): `file!()` is then
    // this file's absolute path.
    let here = PathBuf::from(file!());
    let dir = here
        .parent()?
        .parent()?
        .parent()?
        .parent()?
        .join("blueprints");
    dir.is_dir().then_some(dir)
}

const P917: &str = include_str!("../../../blueprints/Cars/Blueprints/p917.xml");

/// A small car written for exact positions: line 4 is the <RigidBody>, line 8 the <Prismatic>.
const MINI: &str = r#"<HH>
<Blueprint id="mini">
<MyFirstCar>
<RigidBody mass="500" inertia="1 1 1"/>
<Engine torque="100" maxspeed="600"/>
<Gearbox autogears="0"/>
<Suspension>
<Prismatic name="A" vJointMount_VRF="-0.5 1 0" vJointAxis_VRF="0 0 -1" vRollPoint_VRF="0 1 0" vRollAxis_VRF="0 1 0" DefaultRotation="0" MaxSteeringRotation="0.3" Drive="1" Brake="1" HandBrake="0" BrakeTorque="500" Inertia="1" Mass="20" SpringLength="0.3" SpringStiffness="20000" DampingBump="1000" DampingRebound="1500"/>
</Suspension>
</MyFirstCar>
</Blueprint>
</HH>
"#;

fn mini_with(from: &str, to: &str) -> String {
    assert!(MINI.contains(from), "`{from}` is not in MINI");
    MINI.replacen(from, to, 1)
}

fn car_errors(text: &str) -> Vec<Diagnostic> {
    match parse_car("mini.xml", text) {
        Ok((car, warnings)) => panic!("expected errors, got {car:?} with {warnings:?}"),
        Err(diags) => diags,
    }
}

// ---------------------------------------------------------------------------------------------
// The shipped blueprints.

#[test]
fn seed_example_loads_unchanged() {
    let loaded = load_builtin("CarAssembly1.xml");
    assert!(loaded.warnings.is_empty(), "{}", render(&loaded.warnings));
    let a = &loaded.assembly;
    assert_eq!(a.name, "CarAssembly1");
    assert_eq!(a.car.id, "p917");
    assert_eq!(a.car.name, "Porsche 917");
    assert_eq!(a.car.rigid_body.mass, 1000.0);
    assert_eq!(a.car.rigid_body.inertia, [900.0, 300.0, 1000.0]);
    assert_eq!(a.car.suspensions.len(), 4);

    let names: Vec<&str> = a.wheels.iter().map(|w| w.name.as_str()).collect();
    assert_eq!(names, ["Wheel_FL", "Wheel_FR", "Wheel_RL", "Wheel_RR"]);
    let mounts: Vec<&str> = a
        .wheels
        .iter()
        .map(|w| w.suspension.name.as_str())
        .collect();
    assert_eq!(
        mounts,
        ["Left Front", "Right Front", "Left Rear", "Right Rear"]
    );

    let fl = &a.wheels[0];
    assert_eq!(fl.suspension.joint_mount, [-0.78, 1.22, 0.25]);
    assert_eq!(fl.suspension.joint_axis, [0.0, 0.0, -1.0]);
    assert_eq!(fl.suspension.roll_point, [0.0, 1.42, 0.3]);
    assert_eq!(fl.suspension.roll_axis, [0.0, 1.0, 0.0]);
    assert_close(
        fl.suspension.default_rotation,
        3.146_592_7,
        "seed's DefaultRotation",
    );
    assert_eq!(fl.suspension.max_steering_rotation, 0.2);
    assert_eq!(fl.suspension.drive, 0.0);
    assert_eq!(fl.suspension.brake_torque, 1500.0);
    assert_eq!(fl.suspension.spring_stiffness, 50000.0);
    assert_eq!(fl.suspension.damping_rebound, 5000.0);
    assert_eq!(fl.wheel.id, "FrontTyre");
    assert_eq!(fl.wheel.name, "Front Wheel");
    assert_eq!(fl.wheel.width, 0.2);
    assert_eq!(fl.wheel.radius, 0.3);
    assert_eq!(fl.wheel.tyre.name, "A Front Tyre");
    assert_eq!(fl.wheel.tyre.stiffness_lat, 3.5e4);
    assert_eq!(fl.wheel.tyre.lateral_stiffness, 2.3e5);
    assert_eq!(fl.wheel.tyre.slip_peak_long, 0.15);

    let fr = &a.wheels[1];
    assert_eq!(fr.suspension.joint_mount, [0.78, 1.22, 0.25]);
    assert_eq!(fr.suspension.default_rotation, 0.0);

    let rl = &a.wheels[2];
    assert_eq!(rl.suspension.joint_mount, [-0.8, -1.08, 0.25]);
    assert_eq!(rl.suspension.roll_point, [0.0, -1.08, 0.25]);
    assert_eq!(rl.suspension.drive, 1.0);
    assert_eq!(rl.suspension.brake, 0.8);
    assert_eq!(rl.suspension.hand_brake, 1.0);
    assert_eq!(rl.suspension.mass, 35.0);
    assert_eq!(rl.suspension.spring_stiffness, 60000.0);
    assert_close(
        rl.suspension.default_rotation,
        std::f32::consts::PI,
        "rear DefaultRotation",
    );
    assert_eq!(rl.wheel.id, "RearTyre");
    assert_eq!(rl.wheel.name, "Rear Wheel");
    assert_eq!(rl.wheel.width, 0.35);
    assert_eq!(rl.wheel.radius, 0.33);
    assert_eq!(rl.wheel.tyre.name, "A Rear Tyre");
    assert_eq!(rl.wheel.tyre.radius, 0.33);
    assert_eq!(rl.wheel.tyre.stiffness_lat, 6.0e4);
    assert_eq!(rl.wheel.tyre.stiffness_long, 9.0e4);
    assert_eq!(rl.wheel.tyre.lateral_stiffness, 2.6e5);
}

#[test]
fn seed_car_gets_the_documented_defaults() {
    let car = load_builtin("CarAssembly1.xml").assembly.car;
    let e = &car.engine;
    assert_eq!((e.torque, e.max_speed), (700.0, 700.0));
    assert_close(e.idle_speed, 84.0, "idle = 0.12 maxspeed");
    assert_close(e.inertia, 0.2, "engine inertia");
    assert_curve(
        &e.full_throttle,
        &default_full_curve(700.0, 700.0),
        "full curve",
    );
    assert_curve(
        &e.zero_throttle,
        &default_zero_curve(700.0, 700.0),
        "zero curve",
    );
    assert_curve(
        &e.full_throttle,
        &[
            (0.0, 315.0),
            (84.0, 385.0),
            (210.0, 560.0),
            (420.0, 700.0),
            (595.0, 644.0),
            (700.0, 560.0),
        ],
        "full curve scaled from torque and maxspeed",
    );

    let g = &car.gearbox;
    assert!(g.auto);
    assert_eq!(g.ratios, DEFAULT_GEAR_RATIOS.to_vec());
    assert_eq!((g.reverse, g.final_drive, g.shift_time), (3.2, 3.2, 0.12));
    assert_close(g.upshift_speed, 644.0, "upshift = 0.92 maxspeed");
    assert_close(g.downshift_speed, 350.0, "downshift = 0.5 maxspeed");

    assert_close(car.clutch.max_torque, 1050.0, "clutch = 1.5 torque");
    assert_close(car.clutch.engage_speed, 84.0 + 0.3 * 616.0, "engage speed");
    assert_eq!(car.differential, DifferentialBlueprint::Open);
    assert_eq!(car.aero, None, "the 917 has no <Aerodynamics>");
    assert_eq!(car.rigid_body.centre_of_mass, [0.0; 3]);

    let c = &car.collider;
    assert_close(c.half_extents[0], 0.9, "collider x = 0.8 + 0.1");
    assert_close(c.half_extents[1], 1.82, "collider y = 1.22 + 0.6");
    assert_close(c.half_extents[2], 0.35, "collider z");
    assert_eq!(c.offset, [0.0, 0.0, 0.15]);
    assert_eq!((c.friction, c.restitution), (0.5, 0.1));

    for p in &car.suspensions {
        assert_close(p.min_length, 0.075, "MinLength = 0.25 SpringLength");
        assert_close(p.max_length, 0.3, "MaxLength = SpringLength");
        assert_eq!(p.toe, 0.0);
        assert!(roll_lever(p).abs() >= 0.05);
    }

    let w = &load_builtin("CarAssembly1.xml").assembly.wheels[0].wheel;
    assert_close(w.tyre.lateral_damping, 0.03 * 2.3e5, "lateral damping");
    assert_close(w.tyre.vertical_damping, 0.0015 * 2.0e5, "vertical damping");
    assert_close(w.tyre.torsional_damping, 0.005 * 3.0e4, "torsional damping");
    assert_close(w.tyre.rolling_resistance, 0.012, "rolling resistance");
}

#[test]
fn hatch_uses_its_explicit_extensions() {
    let loaded = load_builtin("Hatch.xml");
    assert!(loaded.warnings.is_empty(), "{}", render(&loaded.warnings));
    let a = &loaded.assembly;
    assert_eq!(a.name, "Hatch");
    let car = &a.car;
    assert_eq!(car.rigid_body.mass, 1150.0);
    assert_eq!(car.rigid_body.inertia, [1800.0, 450.0, 1950.0]);
    let e = &car.engine;
    assert_eq!(
        (e.torque, e.max_speed, e.idle_speed, e.inertia),
        (190.0, 680.0, 85.0, 0.15)
    );
    assert_eq!(
        e.full_throttle,
        vec![
            (0.0, 95.0),
            (85.0, 120.0),
            (200.0, 175.0),
            (330.0, 190.0),
            (480.0, 180.0),
            (600.0, 160.0),
            (680.0, 140.0)
        ]
    );
    assert_eq!(
        e.zero_throttle,
        vec![(0.0, 0.0), (85.0, -8.0), (680.0, -35.0)]
    );
    let g = &car.gearbox;
    assert!(g.auto);
    assert_eq!(g.ratios, vec![3.45, 1.95, 1.35, 1.03, 0.81]);
    assert_eq!((g.reverse, g.final_drive, g.shift_time), (3.2, 3.9, 0.25));
    assert_close(g.upshift_speed, 0.92 * 680.0, "default upshift");
    assert_close(g.downshift_speed, 340.0, "default downshift");
    assert_eq!(car.clutch.max_torque, 300.0);
    assert_close(
        car.clutch.engage_speed,
        85.0 + 0.3 * 595.0,
        "default engage",
    );
    assert_eq!(car.differential, DifferentialBlueprint::Open);
    assert_eq!(
        car.aero,
        Some(AeroBlueprint {
            drag_area: 0.68,
            lift_area: 0.1,
            centre: [0.0, 0.0, 0.1],
            air_density: 1.225,
        })
    );
    assert_eq!(car.collider.half_extents, [0.85, 2.0, 0.6]);
    assert_eq!(car.collider.offset, [0.0, 0.0, 0.25]);

    let front = &a.wheels[0].suspension;
    assert_eq!(front.name, "Left Front");
    assert_eq!(front.joint_mount, [-0.74, 1.05, -0.05]);
    assert_eq!(front.roll_point, [0.0, 1.05, -0.45]);
    assert_eq!((front.max_steering_rotation, front.drive), (0.6, 1.0));
    assert_eq!(
        (front.brake, front.hand_brake, front.brake_torque),
        (1.0, 0.0, 1600.0)
    );
    assert_eq!(
        (front.min_length, front.max_length, front.toe),
        (0.08, 0.28, 0.0)
    );
    let rear = &a.wheels[3].suspension;
    assert_eq!(rear.name, "Right Rear");
    assert_eq!(rear.joint_mount, [0.73, -1.55, -0.05]);
    assert_eq!((rear.drive, rear.brake, rear.hand_brake), (0.0, 0.6, 1.0));
    assert_eq!((rear.mass, rear.spring_stiffness), (20.0, 27000.0));
    for w in &a.wheels {
        assert_eq!(w.wheel.id, "HatchTyre");
        assert_eq!(w.wheel.width, 0.195);
        assert_eq!(w.wheel.tyre.rolling_resistance, 0.011);
        assert_eq!(w.wheel.tyre.my_long, 1.05);
        assert_close(
            w.wheel.tyre.lateral_damping,
            0.03 * 1.8e5,
            "default damping",
        );
    }
}

#[test]
fn every_builtin_car_loads_without_warnings() {
    for (name, path) in BUILTIN_CARS {
        let loaded = load_builtin(path);
        assert!(
            loaded.warnings.is_empty(),
            "{name}: {}",
            render(&loaded.warnings)
        );
        assert_eq!(loaded.assembly.wheels.len(), 4, "{name}");
    }
}

#[test]
fn check_file_accepts_every_built_in_file() {
    let source = builtin_source();
    for path in source.files.keys() {
        let diags = check_file(&source, path);
        assert!(diags.is_empty(), "{path}:\n{}", render(&diags));
    }
}

#[test]
fn every_file_in_the_blueprints_folder_is_built_in() {
    let Some(root) = blueprints_dir() else {
        return; // Not run from a checkout.
    };
    let mut on_disk = Vec::new();
    let mut dirs = vec![root.clone()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "xml") {
                let rel = path.strip_prefix(&root).unwrap();
                on_disk.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    on_disk.sort();
    let source = builtin_source();
    let built_in: Vec<&String> = source.files.keys().collect();
    assert_eq!(built_in, on_disk.iter().collect::<Vec<_>>());
}

#[test]
fn the_file_system_source_loads_the_same_cars_as_the_built_in_one() {
    let Some(root) = blueprints_dir() else {
        return;
    };
    let root = root.to_string_lossy().replace('\\', "/");
    for (name, path) in BUILTIN_CARS {
        let from_disk = load_assembly(&FsSource, &format!("{root}/{path}"))
            .unwrap_or_else(|d| panic!("{name}:\n{}", render(&d)));
        assert_eq!(from_disk.assembly, load_builtin(path).assembly, "{name}");
    }
}

#[test]
fn an_assembly_in_a_parent_folder_finds_its_files_below_it() {
    let mut source = MemorySource::new();
    for (path, text) in &builtin_source().files {
        source.insert(&format!("blueprints/{path}"), text.clone());
    }
    let loaded = load_assembly(&source, "blueprints/CarAssembly1.xml").unwrap();
    assert_eq!(loaded.assembly, load_builtin("CarAssembly1.xml").assembly);
}

#[test]
fn joint_and_roll_axes_are_normalized() {
    let text = mini_with(
        r#"vJointAxis_VRF="0 0 -1""#,
        r#"vJointAxis_VRF="0.3 0 -0.4""#,
    )
    .replacen(r#"vRollAxis_VRF="0 1 0""#, r#"vRollAxis_VRF="0 2.5 0""#, 1);
    let (car, warnings) = parse_car("mini.xml", &text).unwrap();
    assert!(warnings.is_empty());
    let p = &car.suspensions[0];
    assert_close(p.joint_axis[0], 0.6, "axis x");
    assert_close(p.joint_axis[1], 0.0, "axis y");
    assert_close(p.joint_axis[2], -0.8, "axis z");
    assert_eq!(p.roll_axis, [0.0, 1.0, 0.0]);
}

#[test]
fn the_mini_car_loads_and_its_name_defaults_to_the_id() {
    let (car, warnings) = parse_car("mini.xml", MINI).unwrap();
    assert!(warnings.is_empty(), "{}", render(&warnings));
    assert_eq!((car.id.as_str(), car.name.as_str()), ("mini", "mini"));
    assert!(!car.gearbox.auto);
}

#[test]
fn wheel_and_tyre_names_are_optional() {
    let text = include_str!("../../../blueprints/Cars/Blueprints/WheelFront.xml")
        .replace(r#"name                    ="Front Wheel""#, "")
        .replace(r#"name                    ="A Front Tyre""#, "");
    let (wheel, warnings) = parse_wheel("w.xml", &text).unwrap();
    assert!(warnings.is_empty());
    assert_eq!(
        (wheel.name.as_str(), wheel.tyre.name.as_str()),
        ("FrontTyre", "FrontTyre")
    );
}

// ---------------------------------------------------------------------------------------------
// Errors, with the exact place they point at.

#[test]
fn malformed_xml_is_an_error_at_the_parsers_position() {
    let text = mini_with(r#"inertia="1 1 1"/>"#, r#"inertia="1 1 1">"#);
    let diags = car_errors(&text);
    assert_eq!(diags.len(), 1, "{}", render(&diags));
    assert!(
        diags[0].message.starts_with("malformed XML"),
        "{}",
        diags[0]
    );
    assert_eq!((diags[0].line, diags[0].column), (10, 1), "{}", diags[0]);

    let diags = car_errors("<HH>\n<Blueprint id=\"x\">\n<MyFirstCar name=\"a\" name=\"b\"/>");
    assert!(
        diags[0].message.starts_with("malformed XML"),
        "{}",
        diags[0]
    );
    assert_eq!(diags[0].line, 3, "{}", diags[0]);
}

#[test]
fn an_out_of_range_value_points_at_the_value() {
    let diags = car_errors(&mini_with(r#"mass="500""#, r#"mass="-5""#));
    let d = the_error(&diags, "`mass`");
    assert_eq!(at(&d), ("mini.xml", 4, 18));
    assert_eq!(
        d.to_string(),
        "mini.xml:4:18: error: `mass` of <RigidBody> must be > 0, not -5"
    );
}

#[test]
fn a_missing_attribute_points_at_its_element() {
    let diags = car_errors(&mini_with(r#" inertia="1 1 1""#, ""));
    let d = the_error(&diags, "`inertia`");
    assert_eq!(at(&d), ("mini.xml", 4, 1));
    assert!(d.message.contains("missing the required attribute"), "{d}");
}

#[test]
fn a_bad_vector_component_points_at_that_component() {
    let diags = car_errors(&mini_with(r#"inertia="1 1 1""#, r#"inertia="1 x 1""#));
    let d = the_error(&diags, "`x` is not a number");
    assert_eq!(at(&d), ("mini.xml", 4, 34));

    let diags = car_errors(&mini_with(r#"inertia="1 1 1""#, r#"inertia="1 1""#));
    let d = the_error(&diags, "needs 3 numbers");
    assert_eq!(at(&d), ("mini.xml", 4, 32));

    // A value spread over lines: the component is still found, on its own line.
    let diags = car_errors(&mini_with(r#"inertia="1 1 1""#, "inertia=\"1\n\t1\n  -1\""));
    let d = the_error(&diags, "`inertia` of <RigidBody> must be > 0");
    assert_eq!(at(&d), ("mini.xml", 6, 3));
}

#[test]
fn a_missing_gearbox_is_an_error_at_the_car() {
    let diags = car_errors(&mini_with("<Gearbox autogears=\"0\"/>\n", ""));
    let d = the_error(&diags, "<Gearbox>");
    assert_eq!(at(&d), ("mini.xml", 3, 1));
}

#[test]
fn numbers_that_do_not_parse_or_are_not_finite_are_errors() {
    for bad in [
        "heavy",
        "NaN",
        "nan",
        "inf",
        "-Infinity",
        "1e40",
        "",
        "1,5",
        "0x10",
    ] {
        let text = mini_with(r#"mass="500""#, &format!(r#"mass="{bad}""#));
        let diags = car_errors(&text);
        let d = the_error(&diags, "`mass`");
        assert_eq!(at(&d), ("mini.xml", 4, 18), "{bad}: {d}");
    }
    for bad in ["NaN 1 1", "1 inf 1"] {
        let text = mini_with(r#"inertia="1 1 1""#, &format!(r#"inertia="{bad}""#));
        the_error(&car_errors(&text), "not a finite number");
    }
}

/// Replaces `attr="old"` in MINI by `attr="new"` and expects one error (containing `needle`)
/// at the new value.
fn expect_error_at_value(attr: &str, old: &str, new: &str, needle: &str) {
    let text = mini_with(&format!(r#"{attr}="{old}""#), &format!(r#"{attr}="{new}""#));
    let diags = car_errors(&text);
    let d = the_error(&diags, needle);
    let (line, column) = after(&text, &format!(r#"{attr}=""#));
    assert_eq!(at(&d), ("mini.xml", line, column), "{d}");
}

#[test]
fn physical_ranges_are_enforced_on_the_suspension() {
    expect_error_at_value(
        "Drive",
        "1",
        "1.5",
        "`Drive` of <Prismatic> must be in [0, 1]",
    );
    expect_error_at_value("Brake", "1", "-0.1", "`Brake`");
    expect_error_at_value("HandBrake", "0", "2", "`HandBrake`");
    expect_error_at_value("MaxSteeringRotation", "0.3", "1.3", "in [0, 1.2]");
    expect_error_at_value(
        "MaxSteeringRotation",
        "0.3",
        "-0.1",
        "`MaxSteeringRotation`",
    );
    expect_error_at_value("Mass", "20", "0", "`Mass` of <Prismatic> must be > 0");
    expect_error_at_value("SpringStiffness", "20000", "-1", "`SpringStiffness`");
    expect_error_at_value("SpringLength", "0.3", "0", "`SpringLength`");
    expect_error_at_value(
        "DampingBump",
        "1000",
        "-5",
        "`DampingBump` of <Prismatic> must be >= 0",
    );
    expect_error_at_value(
        "vJointAxis_VRF",
        "0 0 -1",
        "0 0 0",
        "must not have zero length",
    );
    expect_error_at_value(
        "vRollAxis_VRF",
        "0 1 0",
        "0 0.0 -0",
        "must not have zero length",
    );
}

#[test]
fn min_length_must_be_below_max_length() {
    let text = mini_with(
        r#"DampingRebound="1500""#,
        r#"DampingRebound="1500" MinLength="0.3" MaxLength="0.2""#,
    );
    let d = the_error(&car_errors(&text), "must be below `MaxLength`");
    assert_eq!((d.line, d.column), after(&text, r#"MinLength=""#));

    // The default MaxLength (= SpringLength 0.3) against an explicit MinLength.
    let text = mini_with(
        r#"DampingRebound="1500""#,
        r#"DampingRebound="1500" MinLength="0.3""#,
    );
    let d = the_error(&car_errors(&text), "the default");
    assert_eq!((d.line, d.column), after(&text, r#"MinLength=""#));
}

#[test]
fn the_roll_axis_may_not_pass_through_the_wheel() {
    // The wheel at rest is at (-0.5, 1, -0.3); a roll point there gives no lever.
    expect_error_at_value(
        "vRollPoint_VRF",
        "0 1 0",
        "-0.5 1 -0.3",
        "the roll axis passes (nearly) through the wheel",
    );
    // A roll axis pointing along the wheel's offset from the roll point: no lever either.
    let text = mini_with(r#"vRollAxis_VRF="0 1 0""#, r#"vRollAxis_VRF="1 0 0""#);
    let d = the_error(&car_errors(&text), "lever");
    assert_eq!((d.line, d.column), after(&text, r#"vRollPoint_VRF=""#));
    // 4 cm sideways is too little, 6 cm is enough.
    expect_error_at_value("vRollPoint_VRF", "0 1 0", "-0.46 1 0", "0.040 m");
    let text = mini_with(r#"vRollPoint_VRF="0 1 0""#, r#"vRollPoint_VRF="-0.44 1 0""#);
    assert!(parse_car("mini.xml", &text).is_ok());
}

#[test]
fn engine_and_gearbox_speeds_must_be_ordered() {
    let text = mini_with(r#"maxspeed="600""#, r#"maxspeed="600" idlespeed="600""#);
    let d = the_error(&car_errors(&text), "must be below `maxspeed`");
    assert_eq!((d.line, d.column), after(&text, r#"idlespeed=""#));

    let text = mini_with(
        r#"autogears="0""#,
        r#"autogears="0" upshiftspeed="400" downshiftspeed="450""#,
    );
    let d = the_error(&car_errors(&text), "must be below `upshiftspeed`");
    assert_eq!((d.line, d.column), after(&text, r#"downshiftspeed=""#));

    // An explicit upshift below the default downshift (0.5 * 600) is reported at the upshift.
    let text = mini_with(r#"autogears="0""#, r#"autogears="0" upshiftspeed="250""#);
    let d = the_error(&car_errors(&text), "must be below `upshiftspeed`");
    assert_eq!((d.line, d.column), after(&text, r#"upshiftspeed=""#));

    expect_error_at_value("autogears", "0", "yes", "`autogears` of <Gearbox> must be");
    let text = mini_with(r#"autogears="0""#, r#"autogears="0" ratios="3 0 1""#);
    let d = the_error(&car_errors(&text), "`ratios`");
    assert_eq!((d.line, d.column), after(&text, r#"ratios="3 "#));
}

#[test]
fn torque_curves_are_checked_point_by_point() {
    let curve = |points: &str| {
        mini_with(
            r#"<Engine torque="100" maxspeed="600"/>"#,
            &format!(
                "<Engine torque=\"100\" maxspeed=\"600\">\n<TorqueCurve throttle=\"full\" \
                 points=\"{points}\"/>\n</Engine>"
            ),
        )
    };
    let text = curve("0:50 300:100 300:90");
    let d = the_error(&car_errors(&text), "must increase strictly");
    assert_eq!((d.line, d.column), after(&text, "points=\"0:50 300:100 "));

    let text = curve("0:50");
    the_error(&car_errors(&text), "at least 2");
    let text = curve("0:50 300-100");
    let d = the_error(&car_errors(&text), "not a `speed:torque` pair");
    assert_eq!((d.line, d.column), after(&text, "points=\"0:50 "));
    let text = curve("0:50 300:NaN");
    the_error(&car_errors(&text), "not a finite number");
    let text = curve("0:50 300:-1");
    the_error(&car_errors(&text), "negative");

    // A curve's peak that disagrees with `torque` only warns.
    let (car, warnings) = parse_car("mini.xml", &curve("0:50 300:150 600:80")).unwrap();
    assert_eq!(
        car.engine.full_throttle,
        vec![(0.0, 50.0), (300.0, 150.0), (600.0, 80.0)]
    );
    assert_eq!(warnings.len(), 1, "{}", render(&warnings));
    assert!(
        warnings[0].message.contains("peaks at 150"),
        "{}",
        warnings[0]
    );

    let zero = mini_with(
        r#"<Engine torque="100" maxspeed="600"/>"#,
        "<Engine torque=\"100\" maxspeed=\"600\">\n<TorqueCurve throttle=\"zero\" points=\"0:0 \
         600:5\"/>\n<TorqueCurve throttle=\"idle\" points=\"0:0 1:0\"/>\n</Engine>",
    );
    let diags = car_errors(&zero);
    the_error(&diags, "engine braking");
    let d = the_error(&diags, "must be `full` or `zero`");
    let idle = "600:5\"/>\n<TorqueCurve throttle=\"";
    assert_eq!((d.line, d.column), after(&zero, idle));
    assert_eq!((d.line, d.column), (7, 24));
}

#[test]
fn extension_elements_are_checked_too() {
    let with = |element: &str| mini_with("<Suspension>", &format!("{element}\n<Suspension>"));
    let text = with(r#"<Differential type="welded"/>"#);
    let d = the_error(&car_errors(&text), "`open`, `limitedslip` or `locked`");
    assert_eq!((d.line, d.column), after(&text, r#"type=""#));

    let text = with(r#"<Differential type="limitedslip" lockratio="1.5"/>"#);
    the_error(&car_errors(&text), "`lockratio`");
    let (car, _) = parse_car("mini.xml", &with(r#"<Differential type="limitedslip"/>"#)).unwrap();
    assert_eq!(
        car.differential,
        DifferentialBlueprint::LimitedSlip {
            preload: 50.0,
            lock_ratio: 0.3
        }
    );
    let (car, warnings) = parse_car(
        "mini.xml",
        &with(r#"<Differential type="locked" preload="9"/>"#),
    )
    .unwrap();
    assert_eq!(car.differential, DifferentialBlueprint::Locked);
    assert!(warnings[0].message.contains("ignored"), "{}", warnings[0]);

    let text = with(r#"<Aerodynamics liftarea="-0.5"/>"#);
    the_error(&car_errors(&text), "`dragarea`");
    let (car, _) = parse_car(
        "mini.xml",
        &with(r#"<Aerodynamics dragarea="0.6" liftarea="-0.5"/>"#),
    )
    .unwrap();
    let aero = car.aero.unwrap();
    assert_eq!(
        (aero.lift_area, aero.air_density, aero.centre),
        (-0.5, 1.225, [0.0; 3])
    );

    let text = with(r#"<Collider halfextents="1 2 0"/>"#);
    the_error(
        &car_errors(&text),
        "`halfextents` of <Collider> must be > 0",
    );
    let text = with(r#"<Collider halfextents="1 2 1" restitution="2"/>"#);
    the_error(&car_errors(&text), "`restitution`");

    let text = with(r#"<Clutch engagespeed="50"/>"#);
    let d = the_error(&car_errors(&text), "above the idle speed");
    assert_eq!((d.line, d.column), after(&text, r#"engagespeed=""#));
    let (car, _) = parse_car("mini.xml", &with(r#"<Clutch engagespeed="300"/>"#)).unwrap();
    assert_eq!(
        (car.clutch.max_torque, car.clutch.engage_speed),
        (150.0, 300.0)
    );

    let text = with(r#"<RigidBody mass="1" inertia="1 1 1"/>"#);
    the_error(
        &car_errors(&text),
        "a second <RigidBody> (the first is on line 4)",
    );
}

#[test]
fn a_car_with_no_driven_wheel_is_an_error_at_its_suspension() {
    let diags = car_errors(&mini_with(r#"Drive="1""#, r#"Drive="0""#));
    let d = the_error(&diags, "no wheel is driven");
    assert_eq!(at(&d), ("mini.xml", 7, 1));
}

#[test]
fn tyre_slide_slip_must_lie_beyond_the_peak() {
    let text = include_str!("../../../blueprints/Cars/Blueprints/WheelFront.xml")
        .replace(
            r#"SlipSlideLat           ="0.5""#,
            r#"SlipSlideLat           ="0.2""#,
        )
        .replace(
            r#"Radius                  ="0.3""#,
            r#"Radius                  ="0""#,
        )
        .replace(
            r#"StiffnessLong          ="8.0e4""#,
            r#"StiffnessLong="-8.0e4""#,
        );
    let diags = parse_wheel("w.xml", &text).unwrap_err();
    let d = the_error(&diags, "`SlipSlideLat` of <Tyre> (0.2) must be greater");
    assert_eq!((d.line, d.column), (20, 30));
    let radius: Vec<&Diagnostic> = errors(&diags)
        .into_iter()
        .filter(|d| d.message.contains("`Radius`"))
        .collect();
    assert_eq!(radius.len(), 2, "wheel and tyre radius: {}", render(&diags));
    assert_eq!((radius[0].line, radius[1].line), (8, 12));
    the_error(&diags, "`StiffnessLong`");
    assert_eq!(errors(&diags).len(), 4, "{}", render(&diags));
}

#[test]
fn several_errors_in_one_file_are_all_reported_in_order() {
    let text = mini_with(r#"mass="500""#, r#"mass="-1""#)
        .replacen(r#"torque="100""#, r#"torque="lots""#, 1)
        .replacen(r#"SpringLength="0.3""#, "", 1)
        .replacen(r#"Mass="20""#, r#"Mass="NaN""#, 1);
    let diags = car_errors(&text);
    let errs = errors(&diags);
    assert_eq!(errs.len(), 4, "{}", render(&diags));
    let lines: Vec<u32> = errs.iter().map(|d| d.line).collect();
    assert_eq!(lines, [4, 5, 8, 8]);
    assert!(errs[2].message.contains("`Mass`") || errs[3].message.contains("`Mass`"));
    assert!(errs.iter().any(|d| d.message.contains("`SpringLength`")));
}

#[test]
fn unknown_attributes_and_elements_only_warn() {
    let text = mini_with(r#"mass="500""#, r#"mass="500" colour="red""#)
        .replacen("<Suspension>", "<Radio station=\"1\"/>\n<Suspension>", 1)
        .replacen(r#"Drive="1""#, r#"Drive="1" drive="1""#, 1);
    let (car, warnings) = parse_car("mini.xml", &text).unwrap();
    assert_eq!(car.rigid_body.mass, 500.0);
    assert_eq!(warnings.len(), 3, "{}", render(&warnings));
    assert!(warnings.iter().all(|w| w.severity == Severity::Warning));
    assert_eq!((warnings[0].line, warnings[0].column), (4, 23));
    assert!(
        warnings[0].message.contains("unknown attribute `colour`"),
        "{}",
        warnings[0]
    );
    assert_eq!((warnings[1].line, warnings[1].column), (7, 1));
    assert!(warnings[1].message.contains("unknown element <Radio>"));
    assert_eq!(warnings[2].line, 9);
    assert!(
        warnings[2]
            .message
            .contains("`drive` on <Prismatic> is ignored (did you mean `Drive`?)"),
        "case-sensitive: {}",
        warnings[2]
    );
}

#[test]
fn a_wheel_on_an_unknown_mount_lists_the_known_mounts() {
    let source = builtin_with(
        "CarAssembly1.xml",
        r#"mount ="Left Rear""#,
        r#"mount ="Left Back""#,
        false,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "unknown mount `Left Back`");
    assert_eq!(at(&d), ("CarAssembly1.xml", 23, 21));
    assert!(
        d.message
            .contains("`Left Front`, `Right Front`, `Left Rear`, `Right Rear`"),
        "{d}"
    );
    assert_eq!(errors(&diags).len(), 1, "{}", render(&diags));
}

#[test]
fn two_wheels_on_one_mount_are_an_error() {
    let source = builtin_with(
        "CarAssembly1.xml",
        r#"mount ="Right Front""#,
        r#"mount ="Left Front""#,
        false,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "two wheels on one mount");
    assert_eq!(at(&d), ("CarAssembly1.xml", 17, 21));
    assert!(d.message.contains("`Wheel_FL` (line 8)"), "{d}");
}

#[test]
fn a_missing_referenced_file_says_where_it_was_looked_for() {
    let source = builtin_with(
        "CarAssembly1.xml",
        "Cars/Blueprints/WheelRear.xml",
        "Cars/Blueprints/WheelBack.xml",
        true,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let errs = errors(&diags);
    assert_eq!(errs.len(), 2, "both rear wheels: {}", render(&diags));
    assert_eq!(at(errs[0]), ("CarAssembly1.xml", 22, 19));
    assert!(
        errs[0]
            .message
            .contains("cannot find the wheel file `Cars/Blueprints/WheelBack.xml`"),
        "{}",
        errs[0]
    );

    let mut source = builtin_source();
    source.files.remove("Cars/Blueprints/p917.xml");
    source.files.insert(
        "bp/CarAssembly1.xml".into(),
        source.files["CarAssembly1.xml"].clone(),
    );
    let diags = load_assembly(&source, "bp/CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "cannot find the car file");
    assert!(
        d.message
            .ends_with("looked for it at: bp/Cars/Blueprints/p917.xml, Cars/Blueprints/p917.xml"),
        "{d}"
    );
    assert_eq!(at(&d), ("bp/CarAssembly1.xml", 5, 28));

    let diags = load_assembly(&source, "nowhere.xml").unwrap_err();
    assert_eq!(diags.len(), 1);
    assert_eq!(at(&diags[0]), ("nowhere.xml", 1, 1));
}

#[test]
fn errors_inside_a_referenced_file_name_that_file() {
    let source = builtin_with(
        "Cars/Blueprints/p917.xml",
        r#"mass="1000.0""#,
        r#"mass="-1000.0""#,
        false,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "`mass`");
    assert_eq!(at(&d), ("Cars/Blueprints/p917.xml", 7, 15));

    let source = builtin_with(
        "Cars/Blueprints/WheelRear.xml",
        r#"MyLat                   ="1.4""#,
        r#"MyLat                   ="NaN""#,
        false,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    // Reported once, though two wheels use the file.
    let d = the_error(&diags, "`MyLat`");
    assert_eq!(at(&d), ("Cars/Blueprints/WheelRear.xml", 16, 31));
}

#[test]
fn errors_of_several_files_are_all_reported_sorted_by_file() {
    let mut source = builtin_with(
        "Cars/Blueprints/p917.xml",
        r#"torque="700.0""#,
        r#"torque="0""#,
        false,
    );
    let wheel = source.files["Cars/Blueprints/WheelFront.xml"].replace("0.2", "-0.2");
    source.insert("Cars/Blueprints/WheelFront.xml", wheel);
    let asm = source.files["CarAssembly1.xml"].replace(r#"mount ="Right Rear""#, r#"mount ="X""#);
    source.insert("CarAssembly1.xml", asm);
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let files: Vec<&str> = errors(&diags).iter().map(|d| d.file.as_str()).collect();
    assert_eq!(
        files,
        [
            "CarAssembly1.xml",
            "Cars/Blueprints/p917.xml",
            "Cars/Blueprints/WheelFront.xml",
            "Cars/Blueprints/WheelFront.xml",
        ],
        "{}",
        render(&diags)
    );
}

#[test]
fn an_assembly_whose_wheels_skip_the_driven_mounts_is_an_error() {
    let source = builtin_with(
        "CarAssembly1.xml",
        "        <Wheel\n            name=\"Wheel_RL\"",
        "        <Unused\n            name=\"Wheel_RL\"",
        false,
    );
    let text = source.files["CarAssembly1.xml"].replace(
        "        <Wheel\n            name=\"Wheel_RR\"",
        "        <Unused\n            name=\"Wheel_RR\"",
    );
    let source = source.with("CarAssembly1.xml", text);
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "no wheel of this assembly is driven");
    assert_eq!(at(&d), ("CarAssembly1.xml", 7, 5));
    let warned: Vec<&Diagnostic> = diags.iter().filter(|d| !d.is_error()).collect();
    assert_eq!(
        warned.len(),
        4,
        "2 unknown elements, 2 bare mounts: {}",
        render(&diags)
    );
}

#[test]
fn a_file_of_the_wrong_kind_is_named_as_such() {
    let source = builtin_with(
        "CarAssembly1.xml",
        r#"file="Cars/Blueprints/p917.xml""#,
        r#"file="Cars/Blueprints/WheelFront.xml""#,
        false,
    );
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(
        &diags,
        "is a wheel blueprint, but a car blueprint is expected",
    );
    assert_eq!(at(&d), ("Cars/Blueprints/WheelFront.xml", 3, 1));

    let diags = load_assembly(&builtin_source(), "Cars/Blueprints/p917.xml").unwrap_err();
    the_error(
        &diags,
        "is a car blueprint, but an assembly blueprint is expected",
    );
    let diags = parse_car("x.xml", "<HH><Blueprint/></HH>").unwrap_err();
    the_error(&diags, "has no <MyFirstCar>");
    let diags = parse_wheel("x.xml", "<Car/>").unwrap_err();
    let d = the_error(&diags, "must be <HH>");
    assert_eq!((d.line, d.column), (1, 1));
}

#[test]
fn check_file_tells_the_kind_and_reports_its_problems() {
    let source = builtin_with(
        "Cars/Blueprints/WheelRear.xml",
        r#"="0.35""#,
        r#"="0""#,
        false,
    )
    .with(
        "odd.xml",
        "<HH>\n  <Blueprint id=\"x\"><Seat/></Blueprint>\n</HH>",
    );
    let diags = check_file(&source, "Cars/Blueprints/WheelRear.xml");
    assert_eq!(errors(&diags).len(), 1, "{}", render(&diags));
    assert_eq!(at(&diags[0]), ("Cars/Blueprints/WheelRear.xml", 6, 31));
    let diags = check_file(&source, "CarAssembly1.xml");
    assert_eq!(
        errors(&diags).len(),
        1,
        "the assembly checks its wheel files"
    );
    assert!(check_file(&source, "Hatch.xml").is_empty());
    let diags = check_file(&source, "odd.xml");
    let d = the_error(&diags, "cannot tell what this blueprint is");
    assert_eq!(at(&d), ("odd.xml", 2, 3));
    let diags = check_file(&source, "missing.xml");
    the_error(&diags, "no such file");
}

// ---------------------------------------------------------------------------------------------
// Robustness: broken input gives diagnostics, never a panic.

/// Runs every entry point on `text` as a car, a wheel and (through a source) an assembly's
/// car, and checks the diagnostics' positions are sane.
fn survives(text: &str) {
    let lines = text.matches('\n').count() as u32 + 1;
    let sane = |diags: &[Diagnostic]| {
        for d in diags {
            assert!(
                d.line >= 1 && d.column >= 1 && d.line <= lines,
                "{d} in {text:?}"
            );
        }
    };
    match parse_car("c.xml", text) {
        Ok((_, w)) => sane(&w),
        Err(e) => {
            assert!(!errors(&e).is_empty());
            sane(&e);
        }
    }
    match parse_wheel("w.xml", text) {
        Ok((_, w)) => sane(&w),
        Err(e) => sane(&e),
    }
}

#[test]
fn every_truncation_of_the_917_is_survived() {
    for end in 0..=P917.len() {
        if let Some(prefix) = P917.get(..end) {
            survives(prefix);
        }
    }
}

#[test]
fn byte_mangled_917s_are_survived() {
    const SUBSTITUTES: [&str; 12] = [
        "<", ">", "\"", "=", "/", "x", "0", "-", " ", "\u{e9}", "\u{0}", "&",
    ];
    let bytes = P917.as_bytes();
    for (i, _) in P917.char_indices() {
        // Replace one character (three substitutes per position, rotating), and delete it.
        for k in 0..3 {
            let sub = SUBSTITUTES[(i * 3 + k) % SUBSTITUTES.len()];
            let mut text = String::with_capacity(P917.len() + 2);
            text.push_str(&P917[..i]);
            text.push_str(sub);
            text.push_str(std::str::from_utf8(&bytes[i + 1..]).unwrap());
            survives(&text);
        }
        let deleted = format!("{}{}", &P917[..i], &P917[i + 1..]);
        survives(&deleted);
    }
}

#[test]
fn every_attribute_value_replaced_by_junk_is_survived_and_caught() {
    let mut values = Vec::new();
    let mut rest = P917;
    let mut offset = 0;
    while let Some(start) = rest.find("=\"") {
        let from = offset + start + 2;
        let Some(len) = P917[from..].find('"') else {
            break;
        };
        values.push((from, from + len));
        offset = from + len + 1;
        rest = &P917[offset..];
    }
    assert!(values.len() > 70, "found {} values", values.len());
    for (from, to) in values {
        let name_start = P917[..from - 2]
            .rfind(|c: char| c.is_whitespace())
            .map_or(0, |i| i + 1);
        let name = &P917[name_start..from - 2];
        for junk in [
            "NaN",
            "-1",
            "",
            "1e40",
            "0",
            "1 2",
            "&amp;",
            "\u{e9}\u{e9}",
            "-0.0 0 0",
        ] {
            let text = format!("{}{junk}{}", &P917[..from], &P917[to..]);
            survives(&text);
            let numeric = !matches!(name, "name" | "id" | "version");
            if numeric && junk == "NaN" {
                let diags = parse_car("c.xml", &text).unwrap_err();
                let d = &errors(&diags)[0];
                let (line, column) = {
                    let before = &text[..from];
                    (
                        before.matches('\n').count() as u32 + 1,
                        before.rsplit('\n').next().unwrap().chars().count() as u32 + 1,
                    )
                };
                assert_eq!((d.line, d.column), (line, column), "{name}: {d}");
            }
        }
    }
}

#[test]
fn broken_assemblies_are_survived() {
    let base = builtin_source();
    let assembly = &base.files["CarAssembly1.xml"];
    for end in (0..=assembly.len()).step_by(7) {
        let source = base.clone().with("CarAssembly1.xml", &assembly[..end]);
        let result = load_assembly(&source, "CarAssembly1.xml");
        if end < assembly.len() - 10 {
            assert!(result.is_err(), "a truncated assembly at {end} loaded");
        }
        let _ = check_file(&source, "CarAssembly1.xml");
    }
    let car = &base.files["Cars/Blueprints/p917.xml"];
    for end in (0..=car.len()).step_by(13) {
        let source = base.clone().with("Cars/Blueprints/p917.xml", &car[..end]);
        assert!(load_assembly(&source, "CarAssembly1.xml").is_err() || end == car.len());
    }
}

#[test]
fn a_collider_can_be_a_convex_hull_of_points() {
    let with = |element: &str| mini_with("<Suspension>", &format!("{element}\n<Suspension>"));
    let wedge = r#"<Collider points="-0.9 -2 -0.2, 0.9 -2 -0.2, 0.9 2 -0.2, -0.9 2 -0.2,
        -0.8 -1.5 0.8, 0.8 -1.5 0.8" friction="0.4"/>"#;
    let (car, warnings) = parse_car("mini.xml", &with(wedge)).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let c = &car.collider;
    assert_eq!(c.hull.as_ref().map(Vec::len), Some(6));
    assert_eq!(c.hull.as_ref().unwrap()[4], [-0.8, -1.5, 0.8]);
    // The box fields describe the hull's bounds.
    assert_eq!(
        (c.half_extents, c.offset),
        ([0.9, 2.0, 0.5], [0.0, 0.0, 0.3])
    );
    assert_eq!((c.friction, c.restitution), (0.4, 0.1));
    let (boxed, _) = parse_car("mini.xml", &with(r#"<Collider halfextents="1 2 1"/>"#)).unwrap();
    assert_eq!(boxed.collider.hull, None);
}

#[test]
fn a_bad_convex_hull_is_an_error_at_its_points() {
    let with = |element: &str| mini_with("<Suspension>", &format!("{element}\n<Suspension>"));

    let text = with(r#"<Collider points="0 0 0, 1 0 0, 0 1 0"/>"#);
    let d = the_error(&car_errors(&text), "needs at least 4 points");
    assert_eq!((d.line, d.column), after(&text, r#"points=""#));

    let text = with(r#"<Collider points="0 0 0, 1 0 0, 0 1 0, 1 1 0.001"/>"#);
    let d = the_error(&car_errors(&text), "lie in one plane");
    assert_eq!((d.line, d.column), after(&text, r#"points=""#));

    let text = with(r#"<Collider points="0 0 0, 1 0 0, 0 1 zero, 0 0 1"/>"#);
    let d = the_error(&car_errors(&text), "`zero` is not a number");
    assert_eq!((d.line, d.column), after(&text, "0 1 "));

    let text = with(r#"<Collider points="0 0 0, 1 0 0 0 1 0, 0 0 1"/>"#);
    let d = the_error(&car_errors(&text), "a point is 3 numbers `x y z`, found 6");
    assert_eq!((d.line, d.column), after(&text, "0 0 0, "));

    let text = with(r#"<Collider halfextents="1 2 1" points="0 0 0, 1 0 0, 0 1 0, 0 0 1"/>"#);
    let d = the_error(&car_errors(&text), "so `halfextents` must be left out");
    assert_eq!((d.line, d.column), after(&text, r#"halfextents=""#));
}

#[test]
fn an_assembly_names_its_car_model_and_a_bad_name_is_an_error_at_the_value() {
    assert_eq!(
        load_builtin("CarAssembly1.xml").assembly.model.as_deref(),
        Some("p917")
    );
    let bad = r#"model="p917 car.glb""#;
    let source = builtin_with("CarAssembly1.xml", r#"model="p917""#, bad, false);
    let diags = load_assembly(&source, "CarAssembly1.xml").unwrap_err();
    let d = the_error(&diags, "`model` of <Car> names a car model");
    assert!(d.message.contains("not `p917 car.glb`"), "{d}");
    let text = source.files.get("CarAssembly1.xml").unwrap();
    let (line, column) = after(text, r#"model=""#);
    assert_eq!(at(&d), ("CarAssembly1.xml", line, column), "{d}");
}

#[test]
fn a_car_model_does_not_change_how_the_car_drives() {
    // The model is how a car looks: the digest (what replays check) leaves it out.
    let mut assembly = load_builtin("CarAssembly1.xml").assembly;
    let digest = assembly.digest();
    assembly.model = None;
    assert_eq!(assembly.digest(), digest);
    assembly.body = "Chassis".into();
    assert_ne!(assembly.digest(), digest);
}
