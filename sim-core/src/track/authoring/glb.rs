//! Writing a track as a binary glTF (`.glb`), for the track generator and for tests.

use super::look::Texture;
use crate::track::{SurfaceMesh, Track, to_gltf};
use glam::DVec3;
use serde_json::{Value, json};
use std::borrow::Cow;

/// Writes `track` as a `.glb`: one node per surface mesh (material named after the
/// surface), `DriveLine` as a `LINE_LOOP`, the start slots as empty nodes facing their
/// heading, and an empty `Sky` node when the track has one.
pub fn write(track: &Track) -> Vec<u8> {
    let mut b = Buffers::default();
    let mut nodes = Vec::new();
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    let line = b.positions(&track.drive_line);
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
        let position = b.positions(&m.vertices);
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
            attributes["TEXCOORD_0"] = json!(b.uvs(&planar_uvs(m, look.tile)));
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
        "asset": { "version": "2.0", "generator": "hempster" },
        "scene": 0,
        "scenes": [{ "nodes": (0..nodes.len()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": (0..b.images.len()).map(|k| json!({ "sampler": 0, "source": k })).collect::<Vec<_>>(),
        "images": b.images,
        // Linear filtering with mipmaps, repeating.
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497 }],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{ "byteLength": b.bin.len() }],
    });
    let json = serde_json::to_vec(&doc).expect("a JSON value serializes");
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(b.bin)),
    };
    glb.to_vec().expect("writing to memory cannot fail")
}

/// The BIN chunk being written, with its buffer views and accessors.
#[derive(Default)]
struct Buffers {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
    images: Vec<Value>,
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

impl Buffers {
    fn view(&mut self, bytes: &[u8]) -> usize {
        // Accessors must start on a multiple of their component's size.
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.views
            .push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() }));
        self.views.len() - 1
    }

    /// A VEC3 float accessor of `points` (glTF axes), with the min/max glTF requires.
    fn positions(&mut self, points: &[DVec3]) -> usize {
        let pts: Vec<[f32; 3]> = points.iter().map(|&p| to_gltf(p)).collect();
        let bytes: Vec<u8> = pts.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &pts {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if pts.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": pts.len(), "type": "VEC3", "min": lo, "max": hi
        }));
        self.accessors.len() - 1
    }

    /// A VEC2 float accessor (texture coordinates).
    fn uvs(&mut self, uvs: &[[f32; 2]]) -> usize {
        let bytes: Vec<u8> = uvs.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": uvs.len(), "type": "VEC2"
        }));
        self.accessors.len() - 1
    }

    /// A u32 SCALAR index accessor.
    fn indices(&mut self, triangles: &[[u32; 3]]) -> usize {
        let bytes: Vec<u8> = triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }
}
