//! A track as the renderer sees it, read from the same `.glb` the simulation reads: every
//! triangle mesh (collidable or not) cut into [`CHUNK`]-sized chunks per material, with
//! the file's normals, texture coordinates, tangents and vertex colours where it has them
//! (flat normals and tangents from the texture coordinates where not), and its glTF
//! metallic-roughness materials with their textures' encoded images, for the browser to
//! decode.

use crate::mesh::{Mesh, Vertex};
use glam::{DMat4, DVec3, Vec2, Vec3};
use sim_core::track::{from_gltf, glb};
use std::collections::BTreeMap;

/// Edge of a chunk, m.
pub const CHUNK: f64 = 256.0;
/// Edge of a chunk of scenery (nodes named `Scenery…`), m: the terrain reaches to the
/// horizon, and in these it is a few dozen draws, not hundreds.
pub const SCENERY_CHUNK: f64 = 1024.0;
/// Scenery nodes whose names begin so are ground: drawn and shadowed, casting no shadow.
pub const GROUND: &str = "Scenery_ground";

/// Edge of the cells an instanced prop's copies are gathered in, m: each cell is one draw,
/// culled and given its level of detail whole. Raising it draws fewer, larger batches.
pub const PROP_CELL: f64 = 200.0;

/// One object drawn many times (`EXT_mesh_gpu_instancing`), at levels of detail
/// (`MSFT_lod`).
#[derive(Clone, Debug)]
pub struct Prop {
    pub name: String,
    /// Finest first: each level's triangles per material, in the prop's own frame (world
    /// axes, m).
    pub levels: Vec<Vec<Mesh>>,
    /// Per level, the least share of the picture's height the prop must span to be drawn
    /// at it; below the last it is not drawn.
    pub coverage: Vec<f32>,
    /// Height of its finest level, m, before an instance's scale.
    pub height: f32,
    pub cells: Vec<PropCell>,
}

/// The copies of a prop in one [`PROP_CELL`].
#[derive(Clone, Debug)]
pub struct PropCell {
    pub origin: DVec3,
    /// Each copy's transform from the prop's frame, relative to `origin`.
    pub instances: Vec<glam::Mat4>,
    /// The largest scale among them.
    pub scale: f32,
}

/// A glTF metallic-roughness material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear base colour factor.
    pub base_color: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    /// How far the normal map tilts the surface.
    pub normal_scale: f32,
    /// Indices into [`Scenery::images`].
    pub base_color_texture: Option<usize>,
    pub metallic_roughness_texture: Option<usize>,
    pub normal_texture: Option<usize>,
}

impl Default for Material {
    /// glTF's default material (for primitives that name none).
    fn default() -> Material {
        Material {
            name: "default".into(),
            base_color: [1.0; 4],
            metallic: 1.0,
            roughness: 1.0,
            normal_scale: 1.0,
            base_color_texture: None,
            metallic_roughness_texture: None,
            normal_texture: None,
        }
    }
}

/// An image as the file holds it (PNG or JPEG bytes), and whether it holds colour (to be
/// read as sRGB) or data (roughness, normals: linear).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub name: String,
    pub mime: String,
    pub bytes: Vec<u8>,
    pub srgb: bool,
}

#[derive(Clone, Debug, Default)]
pub struct Scenery {
    pub materials: Vec<Material>,
    pub images: Vec<Image>,
    pub meshes: Vec<Mesh>,
    pub props: Vec<Prop>,
    /// What was left out, and why.
    pub warnings: Vec<String>,
}

/// Reads the drawable part of `.glb` bytes; errors name `file`.
pub fn read(file: &str, bytes: &[u8]) -> Result<Scenery, String> {
    let gltf = gltf::Gltf::from_slice(bytes)
        .map_err(|e| format!("{file}: not a valid glTF binary: {e}"))?;
    let blob = gltf.blob.as_deref();
    let buffer = |b: gltf::Buffer| match b.source() {
        gltf::buffer::Source::Bin => blob,
        gltf::buffer::Source::Uri(_) => None,
    };
    let mut scenery = Scenery::default();
    let doc = &gltf.document;

    // Images: the encoded bytes of those in buffer views. Colour or data by use.
    let mut srgb = vec![false; doc.images().len()];
    for m in doc.materials() {
        if let Some(t) = m.pbr_metallic_roughness().base_color_texture() {
            srgb[t.texture().source().index()] = true;
        }
    }
    let mut image_index = vec![None; doc.images().len()];
    for image in doc.images() {
        let name = image
            .name()
            .map_or_else(|| format!("image {}", image.index()), str::to_string);
        match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                let Some(data) = buffer(view.buffer()) else {
                    scenery
                        .warnings
                        .push(format!("{file}: {name} is not in the file; left out"));
                    continue;
                };
                let Some(bytes) = data.get(view.offset()..view.offset() + view.length()) else {
                    return Err(format!("{file}: {name} reaches past its buffer"));
                };
                image_index[image.index()] = Some(scenery.images.len());
                scenery.images.push(Image {
                    name,
                    mime: mime_type.to_string(),
                    bytes: bytes.to_vec(),
                    srgb: srgb[image.index()],
                });
            }
            gltf::image::Source::Uri { uri, .. } => scenery.warnings.push(format!(
                "{file}: {name} refers to `{}`; tracks must be self-contained .glb; left out",
                uri.chars().take(40).collect::<String>()
            )),
        }
    }
    let texture = |t: gltf::Texture| image_index[t.source().index()];
    for m in doc.materials() {
        let pbr = m.pbr_metallic_roughness();
        scenery.materials.push(Material {
            name: m.name().map_or_else(
                || format!("material {}", scenery.materials.len()),
                str::to_string,
            ),
            base_color: pbr.base_color_factor(),
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            normal_scale: m.normal_texture().map_or(1.0, |n| n.scale()),
            base_color_texture: pbr.base_color_texture().and_then(|t| texture(t.texture())),
            metallic_roughness_texture: pbr
                .metallic_roughness_texture()
                .and_then(|t| texture(t.texture())),
            normal_texture: m.normal_texture().and_then(|t| texture(t.texture())),
        });
    }
    let default_material = scenery.materials.len();
    let mut uses_default = false;

    let nodes = glb::scene_nodes(doc).ok_or_else(|| format!("{file}: the file has no scene"))?;
    let mut chunks: BTreeMap<(usize, u8, i64, i64), Mesh> = BTreeMap::new();
    let mut material_of = |prim: &gltf::Primitive| {
        prim.material().index().unwrap_or_else(|| {
            uses_default = true;
            default_material
        })
    };
    for (node, global) in nodes {
        let Some(mesh) = node.mesh() else { continue };
        if let Some(instancing) = node
            .extensions()
            .and_then(|e| e.get("EXT_mesh_gpu_instancing"))
        {
            let prop = read_prop(
                file,
                doc,
                &node,
                &global,
                instancing,
                &buffer,
                &mut material_of,
            )?;
            scenery.props.push(prop);
            continue;
        }
        // Scenery spreads wide (terrain to the horizon): in coarser chunks, fewer draws.
        // Ground casts no shadow worth its cost (it lies under everything).
        let name = node.name().unwrap_or("");
        let wide = name.starts_with(glb::SCENERY);
        let ground = name.starts_with(GROUND);
        let size = if wide { SCENERY_CHUNK } else { CHUNK };
        triangles(
            file,
            &mesh,
            &global,
            &buffer,
            &mut material_of,
            |material, p, mut v| {
                let key = (
                    material,
                    u8::from(wide) + u8::from(ground),
                    (p[0].x / size).floor() as i64,
                    (p[0].y / size).floor() as i64,
                );
                let chunk = chunks.entry(key).or_insert_with(|| Mesh {
                    origin: DVec3::new(key.2 as f64 * size, key.3 as f64 * size, 0.0),
                    material,
                    vertices: Vec::new(),
                    scenic: wide,
                    casts_shadow: !ground,
                });
                for k in 0..3 {
                    v[k].position = (p[k] - chunk.origin).as_vec3().to_array();
                }
                chunk.vertices.extend(v);
            },
        )?;
    }
    if uses_default {
        scenery.materials.push(Material::default());
    }
    scenery.meshes = chunks.into_values().collect();
    Ok(scenery)
}

/// Every triangle of `mesh` placed by `global` (glTF axes), handed to `emit` with its
/// material, its corners in the world and their vertices (positions left for `emit`).
fn triangles<'a, 's>(
    file: &str,
    mesh: &gltf::Mesh<'a>,
    global: &DMat4,
    buffer: &impl for<'b> Fn(gltf::Buffer<'b>) -> Option<&'s [u8]>,
    material_of: &mut impl FnMut(&gltf::Primitive) -> usize,
    mut emit: impl FnMut(usize, [DVec3; 3], [Vertex; 3]),
) -> Result<(), String> {
    // Normals go through the inverse transpose; a mirroring transform flips windings.
    let normal_matrix = global.inverse().transpose();
    let mirrored = global.determinant() < 0.0;
    let point = |p: [f32; 3]| glb::world_point(global, p);
    let direction = |m: &DMat4, d: [f32; 3]| {
        from_gltf(
            m.transform_vector3(DVec3::from(d.map(f64::from)))
                .as_vec3()
                .to_array(),
        )
        .as_vec3()
        .normalize_or_zero()
    };
    for prim in mesh.primitives() {
        if prim.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let reader = prim.reader(buffer);
        let Some(positions) = reader.read_positions() else {
            continue;
        };
        let positions: Vec<DVec3> = positions.map(point).collect();
        let normals: Option<Vec<Vec3>> = reader
            .read_normals()
            .map(|n| n.map(|n| direction(&normal_matrix, n)).collect());
        let uvs: Option<Vec<[f32; 2]>> = reader.read_tex_coords(0).map(|t| t.into_f32().collect());
        let tangents: Option<Vec<[f32; 4]>> = reader.read_tangents().map(|t| {
            t.map(|t| {
                let d = direction(global, [t[0], t[1], t[2]]);
                [d.x, d.y, d.z, if mirrored { -t[3] } else { t[3] }]
            })
            .collect()
        });
        let colors: Option<Vec<[f32; 4]>> =
            reader.read_colors(0).map(|c| c.into_rgba_f32().collect());
        let indices =
            glb::triangle_indices(reader.read_indices(), positions.len()).map_err(|bad| {
                format!(
                    "{file}: mesh `{}`: index {bad} past its {} vertices",
                    mesh.name().unwrap_or(""),
                    positions.len()
                )
            })?;
        let material = material_of(&prim);
        for tri in indices.chunks_exact(3) {
            let mut tri = [tri[0], tri[1], tri[2]].map(|i| i as usize);
            if mirrored {
                tri.swap(1, 2);
            }
            let p = tri.map(|i| positions[i]);
            let face = (p[1] - p[0])
                .cross(p[2] - p[0])
                .normalize_or_zero()
                .as_vec3();
            let uv = tri.map(|i| uvs.as_ref().map_or([0.0; 2], |u| u[i]));
            let face_tangent = triangle_tangent(p.map(|q| q.as_vec3()), uv.map(Vec2::from));
            let vertex = |k: usize| {
                let i = tri[k];
                let normal = normals.as_ref().map_or(face, |n| n[i]);
                let tangent = tangents.as_ref().map_or_else(
                    || {
                        // Made perpendicular to this vertex's normal.
                        let t = (face_tangent.0 - normal * normal.dot(face_tangent.0))
                            .try_normalize()
                            .unwrap_or_else(|| normal.any_orthonormal_vector());
                        [t.x, t.y, t.z, face_tangent.1]
                    },
                    |t| t[i],
                );
                let c = colors.as_ref().map_or([1.0; 4], |c| c[i]);
                Vertex {
                    position: [0.0; 3],
                    normal: normal.to_array(),
                    color: [c[0], c[1], c[2], 1.0],
                    uv: uv[k],
                    tangent,
                }
            };
            emit(material, p, [vertex(0), vertex(1), vertex(2)]);
        }
    }
    Ok(())
}

/// glTF's axes to the world's (x, -z, y), as a matrix.
const GLTF_TO_WORLD: DMat4 = DMat4::from_cols(
    glam::DVec4::new(1.0, 0.0, 0.0, 0.0),
    glam::DVec4::new(0.0, 0.0, 1.0, 0.0),
    glam::DVec4::new(0.0, -1.0, 0.0, 0.0),
    glam::DVec4::W,
);

/// An instanced node (`EXT_mesh_gpu_instancing` in `instancing`): its levels (itself,
/// then the nodes its `MSFT_lod` names), the coverage each needs
/// (`extras.MSFT_screencoverage`), and its instances gathered into cells.
fn read_prop<'a, 's>(
    file: &str,
    doc: &'a gltf::Document,
    node: &gltf::Node<'a>,
    global: &DMat4,
    instancing: &serde_json::Value,
    buffer: &impl for<'b> Fn(gltf::Buffer<'b>) -> Option<&'s [u8]>,
    material_of: &mut impl FnMut(&gltf::Primitive) -> usize,
) -> Result<Prop, String> {
    let name = node.name().unwrap_or("instanced node").to_string();
    let bad = |what: &str| format!("{file}: node `{name}`: {what}");
    let attribute = |key: &str| -> Result<Option<gltf::Accessor<'a>>, String> {
        match instancing["attributes"].get(key) {
            None => Ok(None),
            Some(v) => {
                let index = v
                    .as_u64()
                    .ok_or_else(|| bad(&format!("{key} is no accessor")))?;
                doc.accessors()
                    .nth(index as usize)
                    .map(Some)
                    .ok_or_else(|| bad(&format!("{key} names accessor {index}, not in the file")))
            }
        }
    };
    let read3 =
        |a: Option<gltf::Accessor<'a>>, key: &str| -> Result<Option<Vec<[f32; 3]>>, String> {
            a.map(|a| {
                gltf::accessor::Iter::<[f32; 3]>::new(a, buffer)
                    .map(|i| i.collect())
                    .ok_or_else(|| bad(&format!("{key} cannot be read as floats")))
            })
            .transpose()
        };
    let translation = read3(attribute("TRANSLATION")?, "TRANSLATION")?;
    let scale = read3(attribute("SCALE")?, "SCALE")?;
    let rotation: Option<Vec<[f32; 4]>> = attribute("ROTATION")?
        .map(|a| {
            gltf::accessor::Iter::<[f32; 4]>::new(a, buffer)
                .map(|i| i.collect())
                .ok_or_else(|| bad("ROTATION cannot be read as floats"))
        })
        .transpose()?;
    let count = [
        translation.as_ref().map(Vec::len),
        rotation.as_ref().map(Vec::len),
        scale.as_ref().map(Vec::len),
    ]
    .into_iter()
    .flatten()
    .min()
    .unwrap_or(0);
    // Each instance in the world: the node's transform after the instance's own.
    let world = GLTF_TO_WORLD * *global;
    let back = GLTF_TO_WORLD.transpose();
    let mut cells: BTreeMap<(i64, i64), PropCell> = BTreeMap::new();
    for i in 0..count {
        let t = translation.as_ref().map_or([0.0; 3], |t| t[i]);
        let r = rotation.as_ref().map_or([0.0, 0.0, 0.0, 1.0], |r| r[i]);
        let s = scale.as_ref().map_or([1.0; 3], |s| s[i]);
        let local = DMat4::from_scale_rotation_translation(
            DVec3::from(s.map(f64::from)),
            glam::DQuat::from_array(r.map(f64::from)).normalize(),
            DVec3::from(t.map(f64::from)),
        );
        let m = world * local * back;
        let at = m.w_axis.truncate();
        let key = (
            (at.x / PROP_CELL).floor() as i64,
            (at.y / PROP_CELL).floor() as i64,
        );
        let cell = cells.entry(key).or_insert_with(|| PropCell {
            origin: DVec3::new(key.0 as f64 * PROP_CELL, key.1 as f64 * PROP_CELL, 0.0),
            instances: Vec::new(),
            scale: 0.0,
        });
        let mut relative = m;
        relative.w_axis -= cell.origin.extend(0.0);
        cell.instances.push(relative.as_mat4());
        cell.scale = cell.scale.max(s.into_iter().fold(0.0, f32::max));
    }
    // Its levels: this node's mesh, then each MSFT_lod names, in the prop's own frame.
    let mut level_nodes = vec![node.clone()];
    if let Some(ids) = node
        .extensions()
        .and_then(|e| e.get("MSFT_lod"))
        .and_then(|l| l["ids"].as_array())
    {
        for id in ids {
            let n = id
                .as_u64()
                .and_then(|i| doc.nodes().nth(i as usize))
                .ok_or_else(|| bad(&format!("MSFT_lod names node {id}, not in the file")))?;
            level_nodes.push(n);
        }
    }
    let coverage: Vec<f32> = node
        .extras()
        .as_ref()
        .and_then(|x| serde_json::from_str::<serde_json::Value>(x.get()).ok())
        .and_then(|x| {
            x["MSFT_screencoverage"].as_array().map(|a| {
                a.iter()
                    .filter_map(|v| v.as_f64())
                    .map(|v| v as f32)
                    .collect()
            })
        })
        // Without coverages: the finest level, however far.
        .unwrap_or_else(|| vec![0.0]);
    let mut levels = Vec::new();
    for n in level_nodes.iter().take(coverage.len().max(1)) {
        let Some(mesh) = n.mesh() else {
            return Err(bad("a level of detail has no mesh"));
        };
        let mut parts: BTreeMap<usize, Mesh> = BTreeMap::new();
        triangles(
            file,
            &mesh,
            &DMat4::IDENTITY,
            buffer,
            material_of,
            |material, p, mut v| {
                let part = parts.entry(material).or_insert_with(|| Mesh {
                    origin: DVec3::ZERO,
                    material,
                    vertices: Vec::new(),
                    scenic: true,
                    casts_shadow: true,
                });
                for k in 0..3 {
                    v[k].position = p[k].as_vec3().to_array();
                }
                part.vertices.extend(v);
            },
        )?;
        levels.push(parts.into_values().collect::<Vec<_>>());
    }
    let height = levels.first().map_or(0.0, |parts: &Vec<Mesh>| {
        let z = parts
            .iter()
            .flat_map(|m| m.vertices.iter().map(|v| v.position[2]));
        let (lo, hi) = z.fold((f32::MAX, f32::MIN), |(lo, hi), z| (lo.min(z), hi.max(z)));
        (hi - lo).max(0.0)
    });
    Ok(Prop {
        name,
        levels,
        coverage,
        height,
        cells: cells.into_values().collect(),
    })
}

/// The direction of increasing u across triangle `p` with texture coordinates `uv`, and
/// the sign of the bitangent (v) against the normal's cross product; along the first edge
/// where the coordinates do not span the triangle.
fn triangle_tangent(p: [Vec3; 3], uv: [Vec2; 3]) -> (Vec3, f32) {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
    let det = d1.x * d2.y - d2.x * d1.y;
    if det.abs() < 1e-12 {
        return (e1.normalize_or_zero(), 1.0);
    }
    let r = 1.0 / det;
    let t = (e1 * d2.y - e2 * d1.y) * r;
    let b = (e2 * d1.x - e1 * d2.x) * r;
    let n = e1.cross(e2);
    let sign = if n.cross(t).dot(b) < 0.0 { -1.0 } else { 1.0 };
    (t.normalize_or_zero(), sign)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::track::SurfaceKind;

    fn ring_bytes() -> Vec<u8> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
        std::fs::read(path).unwrap()
    }

    #[test]
    fn the_ring_draws_every_collision_triangle_in_chunks_near_their_origin() {
        let bytes = ring_bytes();
        let (ring, _) = sim_core::track::glb::read("ring", &bytes).unwrap();
        let scenery = read("ring", &bytes).unwrap();
        assert!(scenery.warnings.is_empty(), "{:?}", scenery.warnings);
        let triangles: usize = ring.meshes.iter().map(|m| m.triangles.len()).sum();
        let scenic = |c: &Mesh| scenery.materials[c.material].name.starts_with("scenery");
        assert_eq!(
            scenery
                .meshes
                .iter()
                .filter(|c| !scenic(c))
                .map(|c| c.vertices.len())
                .sum::<usize>(),
            3 * triangles
        );
        assert!(scenery.meshes.len() > 4, "{}", scenery.meshes.len());
        for c in &scenery.meshes {
            assert!(c.material < scenery.materials.len());
            for v in &c.vertices {
                // A triangle may reach past its chunk, never far (the longest edge).
                let size = if scenic(c) { SCENERY_CHUNK } else { CHUNK };
                assert!(
                    Vec3::from_array(v.position).truncate().max_element() < (size + 200.0) as f32
                );
                let n = Vec3::from_array(v.normal);
                assert!((n.length() - 1.0).abs() < 1e-3 || n == Vec3::ZERO);
                // The tangent lies in the surface.
                let t = Vec3::new(v.tangent[0], v.tangent[1], v.tangent[2]);
                assert!(t.dot(n).abs() < 1e-3, "{t} vs {n}");
            }
        }
    }

    #[test]
    fn the_ring_has_the_generators_materials_with_their_textures() {
        let scenery = read("ring", &ring_bytes()).unwrap();
        let asphalt = scenery
            .materials
            .iter()
            .find(|m| m.name == "asphalt")
            .expect("an asphalt material");
        let look = SurfaceKind::Asphalt.look();
        assert_eq!(asphalt.base_color, look.base_color);
        assert_eq!((asphalt.metallic, asphalt.roughness), (0.0, 1.0));
        assert_eq!(asphalt.normal_scale, look.normal_scale);
        let image = |i: Option<usize>| &scenery.images[i.expect("a texture")];
        let color = image(asphalt.base_color_texture);
        assert_eq!((color.mime.as_str(), color.srgb), ("image/png", true));
        assert_eq!(&color.bytes[1..4], b"PNG");
        assert!(!image(asphalt.normal_texture).srgb);
        assert!(!image(asphalt.metallic_roughness_texture).srgb);
        // The wall has factors only.
        let wall = scenery.materials.iter().find(|m| m.name == "wall").unwrap();
        assert_eq!(wall.base_color_texture, None);
        assert_eq!(wall.normal_texture, None);
        // Asphalt's texture coordinates repeat every 4 m of ground.
        let chunk = scenery
            .meshes
            .iter()
            .find(|m| scenery.materials[m.material].name == "asphalt")
            .unwrap();
        let v = chunk.vertices[0];
        let world = chunk.origin + Vec3::from_array(v.position).as_dvec3();
        assert!((f64::from(v.uv[0]) - world.x / 4.0).abs() < 1e-3);
        assert!((f64::from(v.uv[1]) - world.y / 4.0).abs() < 1e-3);
    }

    #[test]
    fn the_ring_s_props_are_read_with_their_levels_and_every_copy_where_the_generator_put_it() {
        use sim_core::track::authoring::generate;
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks");
        let text = std::fs::read_to_string(format!("{dir}/src/ring.json")).unwrap();
        let src = generate::parse("ring", &text).unwrap();
        let made = generate::scenery(&src, &generate::build(&src));
        let scenery = read("ring", &ring_bytes()).unwrap();
        assert!(scenery.warnings.is_empty(), "{:?}", scenery.warnings);
        assert_eq!(scenery.props.len(), made.instanced.len());
        for made in &made.instanced {
            let name = format!("Scenery_{}", made.name);
            let prop = scenery.props.iter().find(|p| p.name == name).unwrap();
            assert_eq!(prop.coverage, made.coverage);
            assert_eq!(prop.levels.len(), made.levels.len());
            for (level, shape) in prop.levels.iter().zip(&made.levels) {
                let triangles: usize = level.iter().map(|m| m.vertices.len() / 3).sum();
                assert_eq!(triangles, shape.triangles.len(), "{}", prop.name);
            }
            // Its finest level stands on its origin, as tall as the generator made it.
            let top = made.levels[0]
                .positions
                .iter()
                .map(|p| p.z)
                .fold(0.0, f64::max);
            assert!((f64::from(prop.height) - top).abs() < 1e-3, "{}", prop.name);
            // Every copy, in its cell, stands where the generator placed it, as turned
            // and scaled.
            let mut copies: Vec<(DVec3, f64)> = prop
                .cells
                .iter()
                .flat_map(|c| {
                    c.instances.iter().map(|m| {
                        let at = c.origin + m.w_axis.truncate().as_dvec3();
                        assert!(m.w_axis.truncate().length() < (PROP_CELL * 1.5) as f32);
                        (at, f64::from(m.x_axis.truncate().length()))
                    })
                })
                .collect();
            assert_eq!(copies.len(), made.instances.len());
            copies.sort_by(|a, b| a.0.x.total_cmp(&b.0.x));
            let mut placed: Vec<_> = made.instances.clone();
            placed.sort_by(|a, b| a.position.x.total_cmp(&b.position.x));
            for ((at, scale), want) in copies.iter().zip(&placed) {
                assert!(
                    at.distance(want.position) < 1e-3,
                    "{at} vs {}",
                    want.position
                );
                assert!((scale - want.scale).abs() < 1e-5);
            }
        }
        // A copy turned by its yaw: a conifer's x axis points along (cos, sin) of it.
        let conifer = scenery
            .props
            .iter()
            .find(|p| p.name == "Scenery_conifer")
            .unwrap();
        let m = conifer.cells[0].instances[0];
        let at = conifer.cells[0].origin + m.w_axis.truncate().as_dvec3();
        let want = made
            .instanced
            .iter()
            .find(|p| p.name == "conifer")
            .unwrap()
            .instances
            .iter()
            .find(|p| p.position.distance(at) < 1e-3)
            .unwrap();
        let x = m.x_axis.truncate().normalize();
        assert!((f64::from(x.x) - want.yaw.cos()).abs() < 1e-5);
        assert!((f64::from(x.y) - want.yaw.sin()).abs() < 1e-5);
        assert!(x.z.abs() < 1e-6);
    }

    #[test]
    fn a_tangent_follows_increasing_u() {
        let p = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        let uv = [Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)];
        let (t, sign) = triangle_tangent(p, uv);
        assert!((t - Vec3::X).length() < 1e-6);
        assert_eq!(sign, 1.0);
        // Mirrored coordinates flip the bitangent's sign.
        let uv = [Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(0.0, -1.0)];
        assert_eq!(triangle_tangent(p, uv).1, -1.0);
    }

    /// A `.glb` of one triangle (glTF axes) with `attributes` from `bin` and `extra` JSON
    /// on its node.
    fn one_triangle(
        bin: Vec<u8>,
        attributes: serde_json::Value,
        node: serde_json::Value,
    ) -> Vec<u8> {
        let mut node = node;
        node["mesh"] = serde_json::json!(0);
        let doc = serde_json::json!({
            "asset": { "version": "2.0" },
            "scene": 0,
            "scenes": [{ "nodes": [0] }],
            "nodes": [node],
            "meshes": [{ "primitives": [{ "attributes": attributes, "mode": 4 }] }],
            "accessors": [
                { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                  "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0] },
                { "bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3" },
            ],
            "bufferViews": [
                { "buffer": 0, "byteOffset": 0, "byteLength": 36 },
                { "buffer": 0, "byteOffset": 36, "byteLength": 36 },
            ],
            "buffers": [{ "byteLength": bin.len() }],
        });
        gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: serde_json::to_vec(&doc).unwrap().into(),
            bin: Some(bin.into()),
        }
        .to_vec()
        .unwrap()
    }

    fn floats(v: &[[f32; 3]]) -> Vec<u8> {
        v.iter().flatten().flat_map(|f| f.to_le_bytes()).collect()
    }

    #[test]
    fn a_mirrored_node_without_a_material_keeps_its_faces_and_normals_outward() {
        // A triangle in glTF's ground plane (y up), facing up, its normals given (up).
        let positions = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
        let normals = [[0.0, 1.0, 0.0]; 3];
        let mut bin = floats(&positions);
        bin.extend(floats(&normals));
        let attributes = serde_json::json!({ "POSITION": 0, "NORMAL": 1 });
        let plain = read(
            "t.glb",
            &one_triangle(bin.clone(), attributes.clone(), serde_json::json!({})),
        )
        .unwrap();
        // Mirrored in x and scaled: still facing up, winding reversed to stay front-facing.
        let mirrored = read(
            "t.glb",
            &one_triangle(
                bin,
                attributes,
                serde_json::json!({ "scale": [-2.0, 1.0, 1.0] }),
            ),
        )
        .unwrap();
        for s in [&plain, &mirrored] {
            // No material named: glTF's default one, appended.
            assert_eq!(s.materials, [Material::default()]);
            assert_eq!(s.meshes.len(), 1);
            let v = &s.meshes[0].vertices;
            assert_eq!(v.len(), 3);
            for vertex in v {
                assert!((Vec3::from_array(vertex.normal) - Vec3::Z).length() < 1e-6);
                assert_eq!(vertex.color, [1.0; 4]);
            }
            let p: Vec<Vec3> = v.iter().map(|v| Vec3::from_array(v.position)).collect();
            let winding = (p[1] - p[0]).cross(p[2] - p[0]);
            assert!(
                winding.z > 0.0,
                "counter-clockwise seen from above: {winding}"
            );
        }
        // glTF's -z is the world's +y (north).
        let p = Vec3::from_array(plain.meshes[0].vertices[2].position);
        assert!((p - Vec3::Y).length() < 1e-6, "{p}");
    }

    #[test]
    fn garbage_is_an_error_that_names_the_file() {
        let e = read("broken.glb", b"glTF nonsense").unwrap_err();
        assert!(e.starts_with("broken.glb: "), "{e}");
    }
}
