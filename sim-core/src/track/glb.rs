//! Reading a track from a binary glTF (`.glb`). It works from bytes, so the browser can use
//! it unchanged; writing one is track authoring's (`authoring::glb`).

use super::{StartSlot, SurfaceKind, Track, from_gltf};
use glam::{DMat4, DVec3};
use gltf::mesh::Mode;

/// Nodes whose names begin so are scenery: the browser draws them, the simulation skips
/// them.
pub const SCENERY: &str = "Scenery";

/// What loading found besides the track: things it ignored, for `hempster check`.
pub type Warnings = Vec<String>;

/// Reads a track from `.glb` bytes. Errors name `file`; structural problems (no drive line,
/// an open one, ...) are left to [`super::check::check`] so that all of them are reported.
pub fn read(file: &str, bytes: &[u8]) -> Result<(Track, Warnings), String> {
    let gltf = crate::glb::open(file, bytes)?;
    let buffers = crate::glb::buffers(file, &gltf, "tracks")?;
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
        // Scenery is drawn, never collided with (see `authoring::scenery`).
        if name.starts_with(SCENERY) {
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
