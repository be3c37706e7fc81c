//! Car models: the glTF 2.0 files cars are drawn from, apart from the blueprints they drive
//! by. A model follows the seed's export conventions (its 4.6): a `Body` node, and a node
//! per wheel named as the assembly's `<Wheel name>` (`Wheel_FL`, `Wheel_FR`, `Wheel_RL`,
//! `Wheel_RR`) at the wheel's centre; by name also `Glass` and the lights (`Light_Head`,
//! `Light_Tail`, `Light_Brake`, `Light_Reverse`; a name may go on, as `Light_Brake_L`).
//! 1 unit is 1 m; the car faces glTF's front (+Z), +Y up, so its left is +X. A material
//! named `Paint` takes the colour the player chooses; `KHR_materials_clearcoat` and
//! `KHR_materials_emissive_strength` are read.
//!
//! - [`file`]: reading a model's parts and materials from `.glb` bytes, in the car's frame
//!   (the browser draws them, `hempster check --model` checks them).
//! - [`check`]: a model against the blueprint it is drawn for.
//! - [`authoring`]: the generator of the shipped cars' models, and the `.glb` writer.

pub mod authoring;
pub mod check;
pub mod file;

pub use check::check;
pub use file::{CarModel, Light, Material, Part, PartKind, Primitive, read};

use glam::Vec3;

/// The shipped cars' models (`cargo xtask cars` makes them): name and glTF binary.
pub const BUILTIN_MODELS: &[(&str, &[u8])] = &[
    ("hatch", include_bytes!("../../../assets/cars/hatch.glb")),
    ("p917", include_bytes!("../../../assets/cars/p917.glb")),
];

/// The name of the body's node.
pub const BODY: &str = "Body";
/// The name of the paint material (the player's colour).
pub const PAINT: &str = "Paint";

/// glTF's axes (+Y up, +Z the car's front, +X its left) to the car's (the blueprint's:
/// +x right, +y forward, +z up).
pub fn from_gltf(p: [f32; 3]) -> Vec3 {
    Vec3::new(-p[0], p[2], p[1])
}

/// The car's axes to glTF's.
pub fn to_gltf(p: Vec3) -> [f32; 3] {
    [-p.x, p.z, p.y]
}

/// Whether `name` can name a car model (`/cars/NAME.glb`): 1 to 64 ASCII letters, digits,
/// `_` or `-`.
pub fn valid_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}
