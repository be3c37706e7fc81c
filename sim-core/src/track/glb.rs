//! Reading a track from a binary glTF (`.glb`) and writing one (for the track generator and
//! for tests). Reading works from bytes, so the browser can use it unchanged.

use super::look::Texture;
use super::{StartSlot, SurfaceKind, Track, from_gltf, to_gltf};
use glam::{DMat4, DVec3};
use gltf::mesh::Mode;
use serde_json::{Value, json};
use std::borrow::Cow;

/// What loading found besides the track: things it ignored, for `hempster check`.
pub type Warnings = Vec<String>;

/// Reads a track from `.glb` bytes. Errors name `file`; structural problems (no drive line,
/// an open one, ...) are left to [`super::check::check`] so that all of them are reported.
pub fn read(file: &str, bytes: &[u8]) -> Result<(Track, Warnings), String> {
    let gltf = gltf::Gltf::from_slice(bytes)
        .map_err(|e| format!("{file}: not a valid glTF binary: {e}"))?;
    let blob = gltf.blob.as_deref();
    let buffers: Vec<&[u8]> = gltf
        .document
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Bin => {
                blob.ok_or_else(|| format!("{file}: the BIN chunk is missing"))
            }
            gltf::buffer::Source::Uri(uri) => Err(format!(
                "{file}: buffer {} refers to `{uri}`; tracks must be self-contained .glb",
                b.index()
            )),
        })
        .collect::<Result<_, _>>()?;
    let mut track = Track::default();
    let mut warnings = Vec::new();
    let mut slots = Vec::new();
    let nodes =
        scene_nodes(&gltf.document).ok_or_else(|| format!("{file}: the file has no scene"))?;
    for (node, global) in nodes {
        let name = node.name().unwrap_or("");
        let point = |p: [f32; 3]| world_point(&global, p);
        if name == "DriveLine" {
            let mesh = node
                .mesh()
                .ok_or_else(|| format!("{file}: node `DriveLine` has no polyline mesh"))?;
            for prim in mesh.primitives() {
                let reader = prim.reader(|b| buffers.get(b.index()).copied());
                let positions: Vec<[f32; 3]> = reader
                    .read_positions()
                    .ok_or_else(|| format!("{file}: DriveLine has no POSITION"))?
                    .collect();
                let order: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..positions.len() as u32).collect(),
                };
                let knots: Vec<DVec3> = order
                    .iter()
                    .filter_map(|&i| positions.get(i as usize))
                    .map(|&p| point(p))
                    .collect();
                match prim.mode() {
                    Mode::LineLoop => {
                        track.drive_line = knots;
                        track.drive_line_closed = true;
                    }
                    Mode::LineStrip
                        if knots.len() > 2 && knots[0].distance(knots[knots.len() - 1]) < 1e-3 =>
                    {
                        track.drive_line = knots[..knots.len() - 1].to_vec();
                        track.drive_line_closed = true;
                    }
                    Mode::LineStrip | Mode::Lines => {
                        // Kept so `check` can say the line is open rather than missing.
                        track.drive_line = knots;
                        warnings.push(format!("{file}: DriveLine is not a LINE_LOOP"));
                    }
                    other => {
                        return Err(format!(
                            "{file}: DriveLine must be a polyline, not {other:?}"
                        ));
                    }
                }
            }
            continue;
        }
        if let Some(number) = name.strip_prefix("startpos") {
            let Ok(number) = number.parse::<u32>() else {
                warnings.push(format!(
                    "{file}: node `{name}` looks like a start slot but has no number"
                ));
                continue;
            };
            let position = point([0.0; 3]);
            let ahead = point([0.0, 0.0, 1.0]) - position;
            let heading = libm::atan2(-ahead.x, ahead.y) as f32;
            slots.push((number, StartSlot { position, heading }));
            continue;
        }
        if name == "Sky" {
            track.has_sky = true;
            continue;
        }
        let Some(mesh) = node.mesh() else { continue };
        for prim in mesh.primitives() {
            let material = prim.material().name().unwrap_or("");
            let Some(surface) = SurfaceKind::from_material(material) else {
                warnings.push(format!(
                    "{file}: node `{name}`: material `{material}` is no surface; not collidable"
                ));
                continue;
            };
            if prim.mode() != Mode::Triangles {
                warnings.push(format!(
                    "{file}: node `{name}`: {:?} primitive ignored",
                    prim.mode()
                ));
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).copied());
            let Some(positions) = reader.read_positions() else {
                continue;
            };
            let positions: Vec<DVec3> = positions.map(point).collect();
            let indices =
                triangle_indices(reader.read_indices(), positions.len()).map_err(|bad| {
                    format!(
                        "{file}: node `{name}`: index {bad} past its {} vertices",
                        positions.len()
                    )
                })?;
            let target = super::surface_mesh(&mut track.meshes, surface);
            let base = target.vertices.len() as u32;
            target.vertices.extend(positions);
            target.triangles.extend(
                indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
    }
    slots.sort_by_key(|(n, _)| *n);
    for (expected, (n, _)) in slots.iter().enumerate() {
        if *n != expected as u32 {
            warnings.push(format!(
                "{file}: start slots skip from {} to startpos{n:02}",
                expected.max(1) - 1
            ));
            break;
        }
    }
    track.start_slots = slots.into_iter().map(|(_, s)| s).collect();
    track.meshes.sort_by_key(|m| m.surface);
    Ok((track, warnings))
}

/// Every node of the file's scene (its default one, else its first) with its transform to
/// the scene's root, depth first from the last root node (the order tracks are read in).
pub fn scene_nodes(doc: &gltf::Document) -> Option<Vec<(gltf::Node<'_>, DMat4)>> {
    let scene = doc.default_scene().or_else(|| doc.scenes().next())?;
    let mut out = Vec::new();
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let global = parent * local;
        stack.extend(node.children().map(|c| (c, global)));
        out.push((node, global));
    }
    Some(out)
}

/// A point of a node (glTF axes, the node's frame) in the world: through the node's
/// transform `global`, rounded to `f32` as the file holds it, then to the world's axes.
pub fn world_point(global: &DMat4, p: [f32; 3]) -> DVec3 {
    from_gltf(
        global
            .transform_point3(DVec3::from(p.map(f64::from)))
            .as_vec3()
            .to_array(),
    )
}

/// A triangle primitive's indices (its vertices in order when it has none); `Err` holds
/// the first index past its `count` vertices.
pub fn triangle_indices(
    read: Option<gltf::mesh::util::ReadIndices>,
    count: usize,
) -> Result<Vec<u32>, u32> {
    let indices: Vec<u32> = match read {
        Some(i) => i.into_u32().collect(),
        None => (0..count as u32).collect(),
    };
    match indices.iter().find(|&&i| i as usize >= count) {
        Some(&bad) => Err(bad),
        None => Ok(indices),
    }
}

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
fn planar_uvs(mesh: &super::SurfaceMesh, tile: f32) -> Vec<[f32; 2]> {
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
