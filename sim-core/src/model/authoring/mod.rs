//! Making car models, apart from reading them: the generator that builds the shipped cars'
//! models from their sources (`assets/cars/src/*.json` -> `cargo xtask cars` ->
//! `assets/cars/*.glb`), and the `.glb` writer. The simulation never runs any of it.
//!
//! - [`body`]: the body and its glass house, lofted from cross-sections, with wheel arches
//!   cut over the blueprint's wheels.
//! - [`wheel`]: a wheel: tyre with its sidewalls, rim with spokes, brake disc.
//! - [`glb`]: writing a [`CarModel`] as a binary glTF with the conventions
//!   [`read`](super::read) reads.

pub mod body;
pub mod glb;
pub mod wheel;

use super::{CarModel, Light, Material, PAINT, Part, PartKind, Primitive};
use crate::vehicle::Vehicle;
use glam::Vec3;
use serde::Deserialize;

/// A car model's source: the shapes the generator lofts and where the lights are. Lengths
/// are metres in the car's frame (+x right, +y forward, +z up), heights above the road
/// with the car at rest.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarSource {
    /// The model's name: `assets/cars/NAME.glb`, served as `/cars/NAME.glb`.
    pub name: String,
    /// The built-in car it is drawn for (`p917`, `hatch`): where its wheels are and their
    /// sizes come from its blueprint.
    pub car: String,
    /// The paint's colour until the player chooses one, linear RGB.
    pub paint: [f32; 3],
    /// The body's cross-sections, any order along y.
    pub body: Vec<Section>,
    /// The glass house's cross-sections on the body; above `roof` it is painted.
    pub cabin: Vec<Section>,
    /// Height of the roof's edge above the road, m: the glass house is glass below it
    /// (within `glass_y`), paint above.
    pub roof: f32,
    /// Where along the car the glass house is glass, m: from the back to the front.
    pub glass_y: [f32; 2],
    /// Half the width of the floor that stays down between the wheel arches, m: the arches
    /// are cut outside it (less than the wheels' inner edges).
    pub tub: f32,
    /// The lights, each on the right side and mirrored to the left.
    pub lights: Vec<LightSource>,
    /// The rim's radius, as a fraction of the tyre's.
    #[serde(default = "default_rim")]
    pub rim: f32,
    /// Spokes of each wheel.
    #[serde(default = "default_spokes")]
    pub spokes: u32,
}

fn default_rim() -> f32 {
    0.66
}

fn default_spokes() -> u32 {
    5
}

/// One cross-section of a loft: a rounded rectangle (a superellipse) across the car.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Where along the car, m forward of its origin.
    pub y: f32,
    /// Half the width at the widest, m.
    pub width: f32,
    /// Lowest and highest points above the road, m.
    pub bottom: f32,
    pub top: f32,
    /// The superellipse's exponent: 2 is an ellipse; raising it squares the corners.
    #[serde(default = "default_round")]
    pub round: f32,
    /// How much narrower the top is than the widest, as a fraction (the sides lean in).
    #[serde(default)]
    pub taper: f32,
}

fn default_round() -> f32 {
    3.0
}

/// A light on the right of the car (mirrored to the left).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSource {
    pub kind: LightKind,
    /// Its centre, m (z above the road).
    pub at: [f32; 3],
    /// Across and up, m.
    pub size: [f32; 2],
}

/// [`Light`] as a source names it.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LightKind {
    Head,
    Tail,
    Brake,
    Reverse,
}

impl LightKind {
    fn light(self) -> Light {
        match self {
            LightKind::Head => Light::Head,
            LightKind::Tail => Light::Tail,
            LightKind::Brake => Light::Brake,
            LightKind::Reverse => Light::Reverse,
        }
    }
}

/// Reads a source; errors name `file`, line and column.
pub fn parse(file: &str, text: &str) -> Result<CarSource, String> {
    let src: CarSource = serde_json::from_str(text)
        .map_err(|e| format!("{file}:{}:{}: error: {e}", e.line(), e.column()))?;
    for (what, sections) in [("body", &src.body), ("cabin", &src.cabin)] {
        if sections.len() < 2 {
            return Err(format!(
                "{file}: error: the {what} needs at least 2 sections"
            ));
        }
        if let Some(s) = sections
            .iter()
            .find(|s| !(s.width > 0.0 && s.top >= s.bottom && s.round >= 1.0))
        {
            return Err(format!(
                "{file}: error: the {what}'s section at y {} needs a width above 0, its top at or above its bottom and round at least 1",
                s.y
            ));
        }
    }
    if !(0.2..0.95).contains(&src.rim) {
        return Err(format!(
            "{file}: error: rim must be 0.2 to 0.95 of the tyre's radius"
        ));
    }
    Ok(src)
}

/// The materials every generated model has, by index.
pub mod materials {
    pub const PAINT: usize = 0;
    pub const GLASS: usize = 1;
    pub const TRIM: usize = 2;
    pub const RUBBER: usize = 3;
    pub const RIM: usize = 4;
    pub const DISC: usize = 5;
    pub const HEAD: usize = 6;
    pub const TAIL: usize = 7;
    pub const BRAKE: usize = 8;
    pub const REVERSE: usize = 9;
}

fn material_list(paint: [f32; 3]) -> Vec<Material> {
    let m = |name: &str, base: [f32; 4], metallic: f32, roughness: f32| Material {
        name: name.into(),
        base_color: base,
        metallic,
        roughness,
        ..Material::default()
    };
    let lamp = |name: &str, base: [f32; 3], glow: [f32; 3], strength: f32| Material {
        emissive: glow.map(|c| c * strength),
        ..m(name, [base[0], base[1], base[2], 1.0], 0.0, 0.15)
    };
    vec![
        Material {
            clearcoat: 1.0,
            clearcoat_roughness: 0.04,
            ..m(PAINT, [paint[0], paint[1], paint[2], 1.0], 0.0, 0.45)
        },
        Material {
            blend: true,
            ..m("Glass", [0.03, 0.04, 0.05, 0.55], 0.0, 0.05)
        },
        m("Trim", [0.02, 0.02, 0.02, 1.0], 0.0, 0.7),
        m("Rubber", [0.025, 0.025, 0.025, 1.0], 0.0, 0.9),
        m("Rim", [0.75, 0.75, 0.77, 1.0], 1.0, 0.3),
        m("Disc", [0.3, 0.3, 0.3, 1.0], 1.0, 0.55),
        lamp("HeadLight", [0.85, 0.85, 0.8], [1.0, 0.95, 0.85], 3.0),
        lamp("TailLight", [0.2, 0.005, 0.005], [1.0, 0.01, 0.005], 1.5),
        lamp("BrakeLight", [0.25, 0.005, 0.005], [1.0, 0.01, 0.005], 4.0),
        lamp("ReverseLight", [0.75, 0.75, 0.75], [1.0, 1.0, 1.0], 3.0),
    ]
}

/// Where wheel `k` of `vehicle` is with the car at rest on level ground: its joint
/// compressed by its share of the car's weight (the share by the centre of mass between the
/// axles).
pub fn rest_hub(vehicle: &Vehicle, k: usize) -> Vec3 {
    let ys: Vec<f32> = vehicle
        .wheels
        .iter()
        .map(|w| w.suspension.mount.y)
        .collect();
    let front = ys.iter().copied().fold(f32::MIN, f32::max);
    let rear = ys.iter().copied().fold(f32::MAX, f32::min);
    let s = &vehicle.wheels[k].suspension;
    let com = vehicle.centre_of_mass.y;
    let axle_share = if front - rear > 0.1 {
        let front_share = ((com - rear) / (front - rear)).clamp(0.0, 1.0);
        if s.mount.y > (front + rear) / 2.0 {
            front_share
        } else {
            1.0 - front_share
        }
    } else {
        1.0
    };
    let on_axle = ys
        .iter()
        .filter(|y| (**y - s.mount.y).abs() < 0.3)
        .count()
        .max(1) as f32;
    let load = vehicle.mass * 9.81 * axle_share / on_axle;
    let length = (s.spring_length - load / s.spring_stiffness.max(1.0)).clamp(
        s.min_length.min(s.max_length),
        s.max_length.max(s.min_length),
    );
    s.mount + s.axis * length
}

/// The model `src` describes, drawn for `vehicle` (the car `src.car` names).
pub fn build(src: &CarSource, vehicle: &Vehicle) -> CarModel {
    let hubs: Vec<Vec3> = (0..vehicle.wheels.len())
        .map(|k| rest_hub(vehicle, k))
        .collect();
    // The road under the car at rest: each tyre's bottom.
    let road = hubs
        .iter()
        .zip(&vehicle.wheels)
        .map(|(h, w)| h.z - w.tyre.radius)
        .sum::<f32>()
        / hubs.len().max(1) as f32;
    let arches: Vec<body::Arch> = hubs
        .iter()
        .zip(&vehicle.wheels)
        .map(|(h, w)| body::Arch {
            centre: *h - Vec3::Z * road,
            radius: w.tyre.radius + 0.04,
        })
        .collect();
    let shell = body::loft(&src.body, &arches, src.tub);
    let cabin = body::loft(&src.cabin, &[], 0.0);
    let mut body_mesh = body::split(&shell, |_, n| {
        if n.z < -0.8 {
            materials::TRIM
        } else {
            materials::PAINT
        }
    });
    let [back, front] = src.glass_y;
    let glass_mesh = body::split(&cabin, |c, _| {
        if c.z < src.roof && (back..=front).contains(&c.y) {
            materials::GLASS
        } else {
            materials::PAINT
        }
    });
    let (roof, glass): (Vec<Primitive>, Vec<Primitive>) = glass_mesh
        .into_iter()
        .partition(|p| p.material != materials::GLASS);
    body_mesh.extend(roof);
    let lift = |mut prims: Vec<Primitive>| {
        for p in &mut prims {
            for v in &mut p.positions {
                v.z += road;
            }
        }
        prims
    };
    let mut parts = vec![
        Part {
            name: super::BODY.into(),
            kind: PartKind::Body,
            origin: Vec3::ZERO,
            primitives: lift(merge(body_mesh)),
        },
        Part {
            name: "Glass".into(),
            kind: PartKind::Glass,
            origin: Vec3::ZERO,
            primitives: lift(glass),
        },
    ];
    for (kind, name, material) in [
        (LightKind::Head, "Light_Head", materials::HEAD),
        (LightKind::Tail, "Light_Tail", materials::TAIL),
        (LightKind::Brake, "Light_Brake", materials::BRAKE),
        (LightKind::Reverse, "Light_Reverse", materials::REVERSE),
    ] {
        let mut prim = Primitive {
            material,
            ..Primitive::default()
        };
        for l in src.lights.iter().filter(|l| l.kind == kind) {
            for side in [1.0, -1.0] {
                let centre = Vec3::new(l.at[0] * side, l.at[1], l.at[2]);
                // 6 cm deep along the car, so that it stands out of the body's surface.
                body::cuboid(
                    &mut prim,
                    centre,
                    Vec3::new(l.size[0] / 2.0, 0.03, l.size[1] / 2.0),
                );
            }
        }
        if !prim.indices.is_empty() {
            parts.push(Part {
                name: name.into(),
                kind: PartKind::Light(kind.light()),
                origin: Vec3::ZERO,
                primitives: lift(vec![prim]),
            });
        }
    }
    for (k, w) in vehicle.wheels.iter().enumerate() {
        let left = w.suspension.mount.x < 0.0;
        parts.push(Part {
            name: w.name.clone(),
            kind: PartKind::Wheel,
            origin: hubs[k],
            primitives: wheel::wheel(w.tyre.radius, w.width.max(0.12), src.rim, src.spokes, left),
        });
    }
    CarModel {
        parts,
        materials: material_list(src.paint),
    }
}

/// `prims` with those of one material joined.
fn merge(prims: Vec<Primitive>) -> Vec<Primitive> {
    let mut out: Vec<Primitive> = Vec::new();
    for p in prims {
        match out.iter_mut().find(|o| o.material == p.material) {
            Some(o) => {
                let base = o.positions.len() as u32;
                o.positions.extend(p.positions);
                o.normals.extend(p.normals);
                o.indices.extend(p.indices.iter().map(|i| i + base));
            }
            None => out.push(p),
        }
    }
    out
}
