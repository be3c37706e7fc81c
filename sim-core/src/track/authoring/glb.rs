//! Writing a track as a binary glTF (`.glb`), for the track generator and for tests.

use super::look::Texture;
use crate::glb::Buffers;
use crate::track::{SurfaceMesh, Track, to_gltf};
use glam::DVec3;
use serde_json::{Value, json};

/// Writes `track` as a `.glb`: one node per surface mesh (material named after the
/// surface), `DriveLine` as a `LINE_LOOP`, the start slots as empty nodes facing their
/// heading, and an empty `Sky` node when the track has one.
pub fn write(track: &Track) -> Vec<u8> {
    let mut b = Buffers::default();
    let mut nodes = Vec::new();
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    let line = b.vec3(&gltf_points(&track.drive_line));
    meshes.push(json!({ "name": "DriveLine", "primitives": [{ "attributes": { "POSITION": line }, "mode": 2 }] }));
    nodes.push(json!({ "name": "DriveLine", "mesh": 0 }));
    let mut images: Vec<Texture> = Vec::new();
    let mut texture = |b: &mut Buffers, t: Option<Texture>, extra: Value| -> Option<Value> {
        let t = t?;
        let index = images.iter().position(|&i| i == t).unwrap_or_else(|| {
            let view = b.view(&t.png());
            b.images
                .push(json!({ "name": t.name(), "bufferView": view, "mimeType": "image/png" }));
            images.push(t);
            images.len() - 1
        });
        let mut info = json!({ "index": index });
        if let (Value::Object(info), Value::Object(extra)) = (&mut info, extra) {
            info.extend(extra);
        }
        Some(info)
    };
    for m in &track.meshes {
        let look = m.surface.look();
        let position = b.vec3(&gltf_points(&m.vertices));
        let indices = b.indices(&m.triangles);
        let mut pbr = json!({
            "baseColorFactor": look.base_color,
            "metallicFactor": look.metallic,
            "roughnessFactor": look.roughness,
        });
        if let Some(t) = texture(&mut b, look.base_color_texture, json!({})) {
            pbr["baseColorTexture"] = t;
        }
        if let Some(t) = texture(&mut b, look.metallic_roughness_texture, json!({})) {
            pbr["metallicRoughnessTexture"] = t;
        }
        let mut material = json!({ "name": m.surface.name(), "pbrMetallicRoughness": pbr });
        if let Some(t) = texture(
            &mut b,
            look.normal_texture,
            json!({ "scale": look.normal_scale }),
        ) {
            material["normalTexture"] = t;
        }
        materials.push(material);
        let mut attributes = json!({ "POSITION": position });
        let textured = look.base_color_texture.is_some()
            || look.metallic_roughness_texture.is_some()
            || look.normal_texture.is_some();
        if textured {
            attributes["TEXCOORD_0"] = json!(b.vec2(&planar_uvs(m, look.tile)));
        }
        meshes.push(json!({ "name": m.surface.name(), "primitives": [{
            "attributes": attributes, "indices": indices, "material": materials.len() - 1, "mode": 4
        }] }));
        nodes.push(
            json!({ "name": format!("{}_surface", m.surface.name()), "mesh": meshes.len() - 1 }),
        );
    }
    for (n, slot) in track.start_slots.iter().enumerate() {
        // The node's +Z (glTF's front) must point along the heading; see `read`.
        let half = (slot.heading as f64 + std::f64::consts::PI) / 2.0;
        nodes.push(json!({
            "name": format!("startpos{n:02}"),
            "translation": to_gltf(slot.position),
            "rotation": [0.0, libm::sin(half), 0.0, libm::cos(half)],
        }));
    }
    if track.has_sky {
        nodes.push(json!({ "name": "Sky" }));
    }
    let doc = json!({
        "scene": 0,
        "scenes": [{ "nodes": (0..nodes.len()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": (0..b.images.len()).map(|k| json!({ "sampler": 0, "source": k })).collect::<Vec<_>>(),
        // Linear filtering with mipmaps, repeating.
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497 }],
    });
    b.finish(doc)
}

/// Texture coordinates for `mesh`, one repeat per `tile` m: the world's x and y on ground
/// that faces up or down, the horizontal and z on walls (by each vertex's mean normal).
fn planar_uvs(mesh: &SurfaceMesh, tile: f32) -> Vec<[f32; 2]> {
    let mut normals = vec![DVec3::ZERO; mesh.vertices.len()];
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.vertices[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        for i in t {
            normals[*i as usize] += n;
        }
    }
    let tile = f64::from(tile);
    mesh.vertices
        .iter()
        .zip(&normals)
        .map(|(p, n)| {
            let n = n.normalize_or_zero();
            let (u, v) = if n.z.abs() >= 0.5 {
                (p.x, p.y)
            } else if n.x.abs() > n.y.abs() {
                (p.y, p.z)
            } else {
                (p.x, p.z)
            };
            // 20 km out on 2 m tiles f32 still resolves 2 mm.
            [(u / tile) as f32, (v / tile) as f32]
        })
        .collect()
}

/// World points in glTF's axes, rounded to f32 as the file holds them.
fn gltf_points(points: &[DVec3]) -> Vec<[f32; 3]> {
    points.iter().map(|&p| to_gltf(p)).collect()
}
