//! Writing a track as a binary glTF (`.glb`), for the track generator and for tests.

use super::look::Texture;
use super::scenery::{Scenery, Shape};
use crate::glb::Buffers;
use crate::track::{SurfaceKind, SurfaceMesh, Track, to_gltf};
use glam::DVec3;
use serde_json::{Value, json};

/// Writes `track` as a `.glb` with no scenery.
pub fn write(track: &Track) -> Vec<u8> {
    write_with(track, &Scenery::default())
}

/// Writes `track` and `scenery` as a `.glb`: one node per surface mesh (material named
/// after the surface), `DriveLine` as a `LINE_LOOP`, the start slots as empty nodes facing
/// their heading, an empty `Sky` node when the track has one; then the scenery, every node
/// named `Scenery…` (never collided with): `Scenery_ground` (the terrain: grass, with
/// normals, casting no shadow),
/// `Scenery_props` (one plain material, a colour per vertex) and a node per instanced prop
/// (`EXT_mesh_gpu_instancing`) whose coarser levels are nodes outside the scene that
/// `MSFT_lod` names, with the picture's share each needs in `MSFT_screencoverage`.
pub fn write_with(track: &Track, scenery: &Scenery) -> Vec<u8> {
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
    let mut extensions: Vec<&str> = Vec::new();
    let mut scene: Vec<usize> = (0..nodes.len()).collect();
    if !scenery.is_empty() {
        // The ground wears the grass's textures; its vertex colours tint them.
        let grass = SurfaceKind::Grass.look();
        let mut pbr = json!({
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": grass.roughness,
        });
        if let Some(t) = texture(&mut b, grass.base_color_texture, json!({})) {
            pbr["baseColorTexture"] = t;
        }
        let mut ground = json!({ "name": "scenery_ground", "pbrMetallicRoughness": pbr });
        if let Some(t) = texture(
            &mut b,
            grass.normal_texture,
            json!({ "scale": grass.normal_scale }),
        ) {
            ground["normalTexture"] = t;
        }
        materials.push(ground);
        let ground = materials.len() - 1;
        materials.push(json!({ "name": "scenery", "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.85
        } }));
        let plain = materials.len() - 1;
        let mut shape_mesh =
            |b: &mut Buffers, name: &str, shape: &Shape, material: usize, tile: Option<f32>| {
                let shape = &shared(shape);
                let positions: Vec<[f32; 3]> =
                    shape.positions.iter().map(|&p| to_gltf(p)).collect();
                let mut attributes = json!({
                    "POSITION": b.vec3(&positions),
                    "COLOR_0": b.vec3(&shape.colors),
                });
                if !shape.normals.is_empty() {
                    let normals: Vec<[f32; 3]> =
                        shape.normals.iter().map(|&n| to_gltf(n)).collect();
                    attributes["NORMAL"] = json!(b.vec3(&normals));
                }
                if let Some(tile) = tile {
                    let uvs: Vec<[f32; 2]> = shape
                        .positions
                        .iter()
                        .map(|p| {
                            [
                                (p.x / f64::from(tile)) as f32,
                                (p.y / f64::from(tile)) as f32,
                            ]
                        })
                        .collect();
                    attributes["TEXCOORD_0"] = json!(b.vec2(&uvs));
                }
                let indices = b.indices(&shape.triangles);
                meshes.push(json!({ "name": name, "primitives": [{
                "attributes": attributes, "indices": indices, "material": material, "mode": 4
            }] }));
                meshes.len() - 1
            };
        if !scenery.terrain.triangles.is_empty() {
            let mesh = shape_mesh(
                &mut b,
                "terrain",
                &scenery.terrain,
                ground,
                Some(grass.tile),
            );
            nodes.push(json!({ "name": "Scenery_ground", "mesh": mesh }));
        }
        if !scenery.props.triangles.is_empty() {
            let mesh = shape_mesh(&mut b, "props", &scenery.props, plain, None);
            nodes.push(json!({ "name": "Scenery_props", "mesh": mesh }));
        }
        // The coarser levels are nodes after every node of the scene, outside it.
        let in_scene = nodes.len() + scenery.instanced.len();
        let mut outside = Vec::new();
        for prop in &scenery.instanced {
            // Each instance: where it stands (glTF axes), turned about glTF's up (+y, the
            // world's z), scaled evenly.
            let translation: Vec<[f32; 3]> =
                prop.instances.iter().map(|i| to_gltf(i.position)).collect();
            let rotation: Vec<[f32; 4]> = prop
                .instances
                .iter()
                .map(|i| {
                    let half = i.yaw / 2.0;
                    [0.0, libm::sin(half) as f32, 0.0, libm::cos(half) as f32]
                })
                .collect();
            let scale: Vec<[f32; 3]> = prop.instances.iter().map(|i| [i.scale as f32; 3]).collect();
            let instancing = json!({ "EXT_mesh_gpu_instancing": { "attributes": {
                "TRANSLATION": b.vec3(&translation),
                "ROTATION": b.vec4(&rotation),
                "SCALE": b.vec3(&scale),
            } } });
            let mut ids = Vec::new();
            let mut finest = None;
            for (k, shape) in prop.levels.iter().enumerate() {
                let mesh = shape_mesh(&mut b, &format!("{}_lod{k}", prop.name), shape, plain, None);
                let mut node = json!({
                    "name": format!("Scenery_{}_lod{k}", prop.name),
                    "mesh": mesh,
                    "extensions": instancing.clone(),
                });
                if k == 0 {
                    node["name"] = json!(format!("Scenery_{}", prop.name));
                    finest = Some(node);
                } else {
                    ids.push(in_scene + outside.len());
                    outside.push(node);
                }
            }
            let Some(mut node) = finest else { continue };
            if !ids.is_empty() {
                node["extensions"]["MSFT_lod"] = json!({ "ids": ids });
                node["extras"] = json!({ "MSFT_screencoverage": prop.coverage });
            }
            nodes.push(node);
        }
        scene = (0..nodes.len()).collect();
        nodes.extend(outside);
        extensions.extend(["EXT_mesh_gpu_instancing", "MSFT_lod"]);
    }
    let mut doc = json!({
        "scene": 0,
        "scenes": [{ "nodes": scene }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": (0..b.images.len()).map(|k| json!({ "sampler": 0, "source": k })).collect::<Vec<_>>(),
        // Linear filtering with mipmaps, repeating.
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497 }],
    });
    if !extensions.is_empty() {
        // Used, not required: a viewer without them still shows one of each prop.
        doc["extensionsUsed"] = json!(extensions);
    }
    b.finish(doc)
}

/// `shape` with each corner that has no normal of its own stored once per position and
/// colour (a reader shades such triangles flat, so sharing them changes nothing drawn).
fn shared(shape: &Shape) -> Shape {
    if !shape.normals.is_empty() {
        return shape.clone();
    }
    let mut out = Shape::default();
    let mut seen = std::collections::HashMap::new();
    let index: Vec<u32> = shape
        .positions
        .iter()
        .zip(&shape.colors)
        .map(|(p, c)| {
            let p32 = to_gltf(*p);
            let key = (p32.map(f32::to_bits), c.map(f32::to_bits));
            *seen.entry(key).or_insert_with(|| {
                out.positions.push(*p);
                out.colors.push(*c);
                out.positions.len() as u32 - 1
            })
        })
        .collect();
    out.triangles = shape
        .triangles
        .iter()
        .map(|t| t.map(|i| index[i as usize]))
        .collect();
    out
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
