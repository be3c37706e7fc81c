//! Writing a car model as a binary glTF: a node per part (a wheel's at its centre, every
//! other at the car's origin), a mesh per node with a primitive per material, the materials
//! with their clear coat and emission.

use crate::glb::Buffers;
use crate::model::{CarModel, PartKind, to_gltf};
use serde_json::{Value, json};

/// Writes `model` as a `.glb` that [`crate::model::read`] reads back part for part.
pub fn write(model: &CarModel) -> Vec<u8> {
    let mut b = Buffers::default();
    let mut nodes = Vec::new();
    let mut meshes = Vec::new();
    for part in &model.parts {
        let primitives: Vec<Value> = part
            .primitives
            .iter()
            .map(|p| {
                let positions: Vec<[f32; 3]> = p.positions.iter().map(|&v| to_gltf(v)).collect();
                let normals: Vec<[f32; 3]> = p.normals.iter().map(|&v| to_gltf(v)).collect();
                let triangles: Vec<[u32; 3]> = p
                    .indices
                    .chunks_exact(3)
                    .map(|t| [t[0], t[1], t[2]])
                    .collect();
                json!({
                    "attributes": { "POSITION": b.vec3(&positions), "NORMAL": b.vec3(&normals) },
                    "indices": b.indices(&triangles),
                    "material": p.material,
                    "mode": 4,
                })
            })
            .collect();
        meshes.push(json!({ "name": part.name, "primitives": primitives }));
        let mut node = json!({ "name": part.name, "mesh": meshes.len() - 1 });
        if part.kind == PartKind::Wheel {
            node["translation"] = json!(to_gltf(part.origin));
        }
        nodes.push(node);
    }
    let materials: Vec<Value> = model
        .materials
        .iter()
        .map(|m| {
            let mut v = json!({
                "name": m.name,
                "pbrMetallicRoughness": {
                    "baseColorFactor": m.base_color,
                    "metallicFactor": m.metallic,
                    "roughnessFactor": m.roughness,
                },
            });
            if m.blend {
                v["alphaMode"] = json!("BLEND");
            }
            let mut extensions = serde_json::Map::new();
            if m.clearcoat > 0.0 {
                extensions.insert(
                    "KHR_materials_clearcoat".into(),
                    json!({ "clearcoatFactor": m.clearcoat, "clearcoatRoughnessFactor": m.clearcoat_roughness }),
                );
            }
            // emissiveFactor stops at 1: the rest is the strength.
            let strength = m.emissive.iter().copied().fold(0.0f32, f32::max);
            if strength > 0.0 {
                v["emissiveFactor"] = json!(m.emissive.map(|c| c / strength.max(1.0)));
                if strength > 1.0 {
                    extensions.insert(
                        "KHR_materials_emissive_strength".into(),
                        json!({ "emissiveStrength": strength }),
                    );
                }
            }
            if !extensions.is_empty() {
                v["extensions"] = Value::Object(extensions);
            }
            v
        })
        .collect();
    let doc = json!({
        "scene": 0,
        "scenes": [{ "nodes": (0..nodes.len()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "extensionsUsed": ["KHR_materials_clearcoat", "KHR_materials_emissive_strength"],
    });
    b.finish(doc)
}
