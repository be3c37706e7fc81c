//! Car models: the shipped ones regenerate from their sources and fit their cars; a model
//! reads back as written; `check` names what is wrong with one that does not fit.

use glam::Vec3;
use sim_core::blueprint::builtin_car;
use sim_core::model::authoring::{self, build};
use sim_core::model::{CarModel, Light, PartKind, check, read};
use sim_core::vehicle::Vehicle;

fn vehicle(car: &str) -> Vehicle {
    Vehicle::of_assembly(&builtin_car(car).unwrap())
}

/// The shipped model `name` as its source builds it, and the committed file.
fn shipped(name: &str) -> (CarModel, Vec<u8>) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/cars");
    let text = std::fs::read_to_string(dir.join(format!("src/{name}.json"))).unwrap();
    let src = authoring::parse(name, &text).unwrap();
    let built = build(&src, &vehicle(&src.car));
    (
        built,
        std::fs::read(dir.join(format!("{name}.glb"))).unwrap(),
    )
}

#[test]
fn shipped_models_regenerate_byte_for_byte_and_fit_their_cars() {
    for name in ["p917", "hatch"] {
        let (built, committed) = shipped(name);
        assert!(
            authoring::glb::write(&built) == committed,
            "{name}.glb is stale: run `cargo xtask cars`"
        );
        let model = read(name, &committed).unwrap();
        assert_eq!(
            check(&model, &vehicle(name)),
            Vec::<String>::new(),
            "{name}"
        );
        // The blueprint names it.
        assert_eq!(builtin_car(name).unwrap().model.as_deref(), Some(name));
    }
}

#[test]
fn a_model_reads_back_as_written() {
    let (built, _) = shipped("hatch");
    let back = read("hatch.glb", &authoring::glb::write(&built)).unwrap();
    // Part for part (glTF's axes are the car's, turned: to the bit, but for a wheel's
    // points, read through its node's place, within a micrometre); the materials as
    // written, an emission split into its factor and strength within rounding.
    for (b, m) in back.parts.iter().zip(&built.parts) {
        assert_eq!((&b.name, b.kind, b.origin), (&m.name, m.kind, m.origin));
        for (bp, mp) in b.primitives.iter().zip(&m.primitives) {
            let bad = bp
                .positions
                .iter()
                .zip(&mp.positions)
                .find(|(a, b)| a.distance(**b) > 1e-6);
            assert!(
                bp.positions.len() == mp.positions.len() && bad.is_none(),
                "{}: positions {bad:?}",
                m.name
            );
            assert!(bp.normals == mp.normals, "{}: normals", m.name);
            assert!(
                bp.indices == mp.indices && bp.material == mp.material,
                "{}",
                m.name
            );
        }
    }
    assert_eq!(back.materials.len(), built.materials.len());
    for (b, m) in back.materials.iter().zip(&built.materials) {
        let close = b
            .emissive
            .iter()
            .zip(&m.emissive)
            .all(|(x, y)| (x - y).abs() < 1e-5);
        assert!(close, "{}: {:?} vs {:?}", m.name, b.emissive, m.emissive);
        let same = sim_core::model::Material {
            emissive: m.emissive,
            ..b.clone()
        };
        assert_eq!(&same, m);
    }
}

#[test]
fn the_shipped_cars_have_their_parts_by_name_and_their_real_size() {
    for (name, length, width, height) in [("p917", 4.78, 2.03, 0.92), ("hatch", 4.0, 1.69, 1.42)] {
        let (model, _) = shipped(name);
        let kinds: Vec<PartKind> = model.parts.iter().map(|p| p.kind).collect();
        for kind in [
            PartKind::Body,
            PartKind::Glass,
            PartKind::Light(Light::Head),
            PartKind::Light(Light::Tail),
            PartKind::Light(Light::Brake),
            PartKind::Light(Light::Reverse),
        ] {
            assert!(kinds.contains(&kind), "{name}: no {kind:?}");
        }
        assert_eq!(
            kinds.iter().filter(|k| **k == PartKind::Wheel).count(),
            4,
            "{name}"
        );
        // Within 5 cm of the real car's length and width, lights and all (a 917 long-tail:
        // 4.78 m by 2.03 m, 0.92 m tall; a small hatchback: 4.0 m by 1.69 m, 1.42 m tall);
        // its height above the road at rest within 10 cm.
        let v = vehicle(name);
        let road = authoring::rest_hub(&v, 0).z - v.wheels[0].tyre.radius;
        let (lo, hi) = model.body_bounds();
        let size = hi - lo;
        assert!((size.y - length).abs() < 0.05, "{name}: {size}");
        assert!((size.x - width).abs() < 0.05, "{name}: {size}");
        assert!(
            (hi.z - road - height).abs() < 0.1,
            "{name}: top {} over the road {road}",
            hi.z
        );
        // The paint is clear-coated; the brake light glows brighter than the tail light.
        let paint = model.materials.iter().find(|m| m.name == "Paint").unwrap();
        assert!(paint.clearcoat > 0.5 && paint.clearcoat_roughness < 0.1);
        let glow = |n: &str| {
            model
                .materials
                .iter()
                .find(|m| m.name == n)
                .unwrap()
                .emissive[0]
        };
        assert!(glow("BrakeLight") > 2.0 * glow("TailLight"), "{name}");
        // Each wheel within the body's width, its tyre's bottom on the road.
        for p in model.parts.iter().filter(|p| p.kind == PartKind::Wheel) {
            let points = p.primitives.iter().flat_map(|m| m.positions.iter());
            let outer = points
                .clone()
                .map(|q| (p.origin + *q).x.abs())
                .fold(0.0f32, f32::max);
            assert!(
                outer <= hi.x + 0.01,
                "{name} {}: out to {outer} m, the body {}",
                p.name,
                hi.x
            );
            let bottom = points.map(|q| (p.origin + *q).z).fold(f32::MAX, f32::min);
            let own_road = p.origin.z
                - v.wheels
                    .iter()
                    .find(|w| w.name == p.name)
                    .unwrap()
                    .tyre
                    .radius;
            assert!(
                (bottom - own_road).abs() < 0.01,
                "{name} {}: {bottom} vs {own_road}",
                p.name
            );
        }
    }
}

#[test]
fn a_model_without_wheel_nodes_is_refused_naming_them() {
    let (mut model, _) = shipped("p917");
    model.parts.retain(|p| p.kind != PartKind::Wheel);
    let problems = check(&model, &vehicle("p917"));
    assert_eq!(problems.len(), 1, "{problems:?}");
    for name in ["Wheel_FL", "Wheel_FR", "Wheel_RL", "Wheel_RR"] {
        assert!(
            problems[0].contains(&format!("`{name}`")),
            "{}",
            problems[0]
        );
    }
    // And one without its body.
    let (mut model, _) = shipped("p917");
    model.parts.retain(|p| p.kind != PartKind::Body);
    let problems = check(&model, &vehicle("p917"));
    assert!(
        problems.iter().any(|p| p.contains("no `Body` node")),
        "{problems:?}"
    );
}

#[test]
fn a_wheel_off_its_suspension_or_of_the_wrong_size_is_named() {
    let (mut model, _) = shipped("hatch");
    let fl = model
        .parts
        .iter_mut()
        .find(|p| p.name == "Wheel_FL")
        .unwrap();
    fl.origin += Vec3::new(0.0, 0.4, 0.0);
    let rr = model
        .parts
        .iter_mut()
        .find(|p| p.name == "Wheel_RR")
        .unwrap();
    for prim in &mut rr.primitives {
        for p in &mut prim.positions {
            *p *= 1.5;
        }
    }
    let problems = check(&model, &vehicle("hatch"));
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(
        problems[0].starts_with("`Wheel_FL` is at")
            && problems[0].contains("0.40 m from its suspension's travel"),
        "{}",
        problems[0]
    );
    // 0.31 m the tyre; 1.5 times that drawn.
    assert!(
        problems[1].starts_with("`Wheel_RR` is 0.465 m in radius and its tyre 0.310 m"),
        "{}",
        problems[1]
    );
}

#[test]
fn a_model_exported_in_centimetres_is_told_so() {
    let (mut model, _) = shipped("hatch");
    for part in &mut model.parts {
        part.origin *= 100.0;
        for prim in &mut part.primitives {
            for p in &mut prim.positions {
                *p *= 100.0;
            }
        }
    }
    let problems = check(&model, &vehicle("hatch"));
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("the body is 403.") && p.contains("centimetres")),
        "{problems:?}"
    );
}

#[test]
fn a_damaged_model_file_is_refused_naming_it() {
    let e = read("mine.glb", b"not a glb at all").unwrap_err();
    assert!(e.starts_with("mine.glb: not a valid glTF binary"), "{e}");
}
