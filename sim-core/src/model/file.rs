//! Reading a car model from `.glb` bytes: every node with a mesh becomes a part, its kind
//! by its name or its nearest named ancestor's, its triangles in the car's frame.

use super::from_gltf;
use glam::{DMat4, DVec3, Vec3};
use gltf::mesh::Mode;

/// A car model as drawn: its parts and the materials they use.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CarModel {
    pub parts: Vec<Part>,
    pub materials: Vec<Material>,
}

/// One node of the model with its mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// The node's name (a wheel's is the assembly's wheel name).
    pub name: String,
    pub kind: PartKind,
    /// Where the node is in the car's frame, m: a wheel's centre. A wheel's triangles are
    /// relative to it (the renderer puts them where the suspension has the wheel); every
    /// other part's are in the car's frame.
    pub origin: Vec3,
    pub primitives: Vec<Primitive>,
}

/// What a part is, by its node's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartKind {
    Body,
    /// See-through, drawn after everything solid.
    Glass,
    /// Steers, spins and travels with its wheel.
    Wheel,
    /// Glows when its light is on.
    Light(Light),
}

/// The lights a model may have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Light {
    Head,
    Tail,
    /// On while the brake is pressed.
    Brake,
    /// On in reverse gear.
    Reverse,
}

impl PartKind {
    /// The kind a node called `name` gives its mesh and its children's (None: its parent's).
    pub fn of(name: &str) -> Option<PartKind> {
        let lights = [
            ("Light_Head", Light::Head),
            ("Light_Tail", Light::Tail),
            ("Light_Brake", Light::Brake),
            ("Light_Reverse", Light::Reverse),
        ];
        if name.starts_with("Wheel_") {
            Some(PartKind::Wheel)
        } else if name.starts_with("Glass") {
            Some(PartKind::Glass)
        } else if let Some((_, light)) = lights.iter().find(|(p, _)| name.starts_with(p)) {
            Some(PartKind::Light(*light))
        } else if name == super::BODY {
            Some(PartKind::Body)
        } else {
            None
        }
    }
}

/// Triangles in one material.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Primitive {
    /// Car frame, m (a wheel's relative to its centre).
    pub positions: Vec<Vec3>,
    /// Unit normals, one per position.
    pub normals: Vec<Vec3>,
    /// Three per triangle, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    /// Index into [`CarModel::materials`].
    pub material: usize,
}

/// A glTF metallic-roughness material, with the clear coat and the emission a car needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear RGB and alpha.
    pub base_color: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    /// Linear RGB a light gives off when on (`emissiveFactor` times the emissive
    /// strength): 1 is as bright as white paint in full sun.
    pub emissive: [f32; 3],
    /// `KHR_materials_clearcoat`: the clear layer's strength (0: none) and roughness.
    pub clearcoat: f32,
    pub clearcoat_roughness: f32,
    /// `alphaMode` BLEND: see-through.
    pub blend: bool,
}

impl Default for Material {
    /// glTF's default material: white, fully metallic, fully rough.
    fn default() -> Material {
        Material {
            name: String::new(),
            base_color: [1.0; 4],
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.0; 3],
            clearcoat: 0.0,
            clearcoat_roughness: 0.0,
            blend: false,
        }
    }
}

impl CarModel {
    /// The part called `name`.
    pub fn part(&self, name: &str) -> Option<&Part> {
        self.parts.iter().find(|p| p.name == name)
    }

    /// The lowest and highest corner of every part but the wheels, car frame, m (zero
    /// without one).
    pub fn body_bounds(&self) -> (Vec3, Vec3) {
        let mut points = self
            .parts
            .iter()
            .filter(|p| p.kind != PartKind::Wheel)
            .flat_map(|p| p.primitives.iter().flat_map(|m| m.positions.iter()))
            .peekable();
        if points.peek().is_none() {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        points.fold((Vec3::MAX, Vec3::MIN), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        })
    }
}

/// Reads a car model from `.glb` bytes; errors name `file`.
pub fn read(file: &str, bytes: &[u8]) -> Result<CarModel, String> {
    let gltf = crate::glb::open(file, bytes)?;
    let buffers = crate::glb::buffers(file, &gltf, "car models")?;
    let mut model = CarModel {
        materials: gltf.document.materials().map(material).collect(),
        parts: Vec::new(),
    };
    // glTF's default material, for primitives that name none (added once one does).
    let default_material = model.materials.len();
    let scene = gltf
        .document
        .default_scene()
        .or_else(|| gltf.document.scenes().next())
        .ok_or_else(|| format!("{file}: the file has no scene"))?;
    // Depth first, each node with its transform and the kind and origin it inherits.
    let mut stack: Vec<(gltf::Node, DMat4, PartKind, Vec3, String)> = scene
        .nodes()
        .map(|n| {
            (
                n,
                DMat4::IDENTITY,
                PartKind::Body,
                Vec3::ZERO,
                String::new(),
            )
        })
        .collect();
    stack.reverse();
    while let Some((node, parent, inherited, inherited_origin, owner)) = stack.pop() {
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let global = parent * local;
        let name = node.name().unwrap_or("").to_string();
        let (kind, origin, owner) = match PartKind::of(&name) {
            Some(kind) => {
                let origin = if kind == PartKind::Wheel {
                    car_point(&global, [0.0; 3]).as_vec3()
                } else {
                    Vec3::ZERO
                };
                (kind, origin, name.clone())
            }
            None => (inherited, inherited_origin, owner),
        };
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, global, kind, origin, owner.clone()));
        }
        let Some(mesh) = node.mesh() else { continue };
        let mut primitives = Vec::new();
        for (k, prim) in mesh.primitives().enumerate() {
            let at = format!("{file}: mesh `{}` primitive {k}", mesh.name().unwrap_or(""));
            if prim.mode() != Mode::Triangles {
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).copied());
            let positions: Vec<Vec3> = reader
                .read_positions()
                .ok_or_else(|| format!("{at} has no positions"))?
                .map(|p| (car_point(&global, p) - origin.as_dvec3()).as_vec3())
                .collect();
            let indices =
                crate::track::glb::triangle_indices(reader.read_indices(), positions.len())
                    .map_err(|bad| format!("{at}: index {bad} is past its vertices"))?;
            if !indices.len().is_multiple_of(3) {
                return Err(format!(
                    "{at}: {} indices is not whole triangles",
                    indices.len()
                ));
            }
            // Normals turn with the node (its inverse transpose keeps them across a scale).
            let normal_matrix = global.inverse().transpose();
            let normals = match reader.read_normals() {
                Some(n) => n
                    .map(|n| {
                        let v = normal_matrix.transform_vector3(DVec3::from(n.map(f64::from)));
                        let n = from_gltf(v.as_vec3().to_array());
                        // Unit as written stays as written (a scale would stretch it).
                        if (n.length_squared() - 1.0).abs() < 1e-5 {
                            n
                        } else {
                            n.normalize_or(Vec3::Z)
                        }
                    })
                    .collect(),
                None => smooth_normals(&positions, &indices),
            };
            if normals.len() != positions.len() {
                return Err(format!(
                    "{at}: {} normals for {} positions",
                    normals.len(),
                    positions.len()
                ));
            }
            primitives.push(Primitive {
                positions,
                normals,
                indices,
                material: prim.material().index().unwrap_or(default_material),
            });
        }
        if primitives.is_empty() {
            continue;
        }
        if primitives.iter().any(|p| p.material == default_material)
            && model.materials.len() == default_material
        {
            model.materials.push(Material::default());
        }
        // A wheel's children are parts of the wheel: they join its part.
        if let Some(part) = model
            .parts
            .iter_mut()
            .find(|p| p.name == owner && !owner.is_empty())
        {
            part.primitives.extend(primitives);
        } else {
            model.parts.push(Part {
                name: if owner.is_empty() { name } else { owner },
                kind,
                origin,
                primitives,
            });
        }
    }
    Ok(model)
}

/// A point of a node (glTF axes, the node's frame) in the car's frame, unrounded (a
/// wheel's points are taken relative to its centre before they are rounded to f32, so that
/// a wheel written relative to its node reads back to the bit).
fn car_point(global: &DMat4, p: [f32; 3]) -> DVec3 {
    let g = global.transform_point3(DVec3::from(p.map(f64::from)));
    DVec3::new(-g.x, g.z, g.y)
}

fn material(m: gltf::Material) -> Material {
    let pbr = m.pbr_metallic_roughness();
    let number = |v: Option<&serde_json::Value>, key: &str| {
        v.and_then(|v| v.get(key))
            .and_then(serde_json::Value::as_f64)
    };
    let clearcoat = m.extension_value("KHR_materials_clearcoat");
    let strength = number(
        m.extension_value("KHR_materials_emissive_strength"),
        "emissiveStrength",
    )
    .unwrap_or(1.0) as f32;
    Material {
        name: m.name().unwrap_or("").to_string(),
        base_color: pbr.base_color_factor(),
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        emissive: m.emissive_factor().map(|c| c * strength),
        clearcoat: number(clearcoat, "clearcoatFactor").unwrap_or(0.0) as f32,
        clearcoat_roughness: number(clearcoat, "clearcoatRoughnessFactor").unwrap_or(0.0) as f32,
        blend: m.alpha_mode() == gltf::material::AlphaMode::Blend,
    }
}

/// Per-vertex normals of triangles without their own: each the mean of its triangles'
/// (weighted by their area).
pub fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for i in t {
            normals[*i as usize] += n;
        }
    }
    normals.iter().map(|n| n.normalize_or(Vec3::Z)).collect()
}
