//! Coarser copies of a car model's parts for a car far away and for its shadow: any model
//! the page loads (a user's own too) gets them by vertex clustering, each corner moved to
//! the mean of the vertices in its grid cell and the triangles that collapse dropped.
//!
//! A triangle keeps its corners' own normals and colours, so a part shades as it did; only
//! its silhouette coarsens, by at most a cell.

use crate::mesh::{ModelPart, Place, Vertex};
use glam::Vec3;
use std::collections::{HashMap, HashSet};

/// The levels of detail a car is drawn at: the model itself, then clustered on cells of
/// these sizes, m.
pub const CELLS_M: [f32; 2] = [0.09, 0.2];

/// How far (pixels) a level may move a corner on the screen: a part is drawn at the
/// coarsest level whose cell spans at most this. Raising it draws fewer triangles and lets
/// the outline shift more as a car comes and goes.
pub const ERROR_PX: f32 = 2.0;

/// The level a part `distance` m from the camera is drawn at, 0 (the model) to
/// [`CELLS_M`]'s length, where a metre a metre away spans `pixels` on the screen (the
/// picture's height over twice the tangent of half its vertical field of view).
pub fn level(distance: f32, pixels: f32) -> usize {
    CELLS_M
        .iter()
        .filter(|&&cell| cell * pixels <= ERROR_PX * distance)
        .count()
}

/// The coarser levels of `part` (one per [`CELLS_M`]), none for a light: a few triangles
/// that would vanish into one cell.
pub fn coarser(part: &ModelPart) -> Vec<Vec<Vertex>> {
    if matches!(part.place, Place::Light(_)) {
        return Vec::new();
    }
    CELLS_M
        .iter()
        .map(|&cell| cluster(&part.vertices, cell))
        .collect()
}

/// `vertices` (three a triangle) clustered on cells `cell` m wide: a corner moves to the
/// mean of the model's vertices in its cell, a triangle with two corners in one cell is
/// dropped, and of two triangles on the same three cells with the same turn only one is
/// kept (the opposite turn, the other side of a thin part, is kept too).
pub fn cluster(vertices: &[Vertex], cell: f32) -> Vec<Vertex> {
    let key = |v: &Vertex| -> [i32; 3] {
        let p = Vec3::from_array(v.position) / cell;
        [p.x, p.y, p.z].map(|c| libm::floorf(c) as i32)
    };
    let mut sums: HashMap<[i32; 3], (Vec3, f32)> = HashMap::new();
    for v in vertices {
        let e = sums.entry(key(v)).or_insert((Vec3::ZERO, 0.0));
        e.0 += Vec3::from_array(v.position);
        e.1 += 1.0;
    }
    let mut kept = HashSet::new();
    let mut out = Vec::new();
    for tri in vertices.chunks_exact(3) {
        let keys = [key(&tri[0]), key(&tri[1]), key(&tri[2])];
        if keys[0] == keys[1] || keys[1] == keys[2] || keys[0] == keys[2] {
            continue;
        }
        // The same triangle whichever corner it starts from: rotated to start at the least.
        let first = (0..3).min_by_key(|&k| keys[k]).unwrap_or(0);
        let turn = [0, 1, 2].map(|k| keys[(first + k) % 3]);
        if !kept.insert(turn) {
            continue;
        }
        for (v, k) in tri.iter().zip(keys) {
            let (sum, n) = sums[&k];
            out.push(Vertex {
                position: (sum / n).to_array(),
                ..*v
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::cuboid;

    /// A sphere of `radius` m as `rings` bands of `2 * rings` quads, three vertices a
    /// triangle, facing out.
    fn sphere(radius: f32, rings: usize) -> Vec<Vertex> {
        let point = |i: usize, j: usize| {
            let (t, p) = (
                std::f32::consts::PI * i as f32 / rings as f32,
                std::f32::consts::TAU * j as f32 / (2 * rings) as f32,
            );
            Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
        };
        let mut out = Vec::new();
        for i in 0..rings {
            for j in 0..2 * rings {
                let (a, b, c, d) = (
                    point(i, j),
                    point(i + 1, j),
                    point(i + 1, j + 1),
                    point(i, j + 1),
                );
                for p in [a, b, c, a, c, d] {
                    out.push(Vertex::plain(p * radius, p, [1.0; 4]));
                }
            }
        }
        out
    }

    #[test]
    fn a_fine_sphere_clustered_keeps_its_size_with_far_fewer_triangles() {
        // 1 m across, 64 rings: about 5 cm between rings at the equator, 1.5 at 8 degrees.
        let fine = sphere(0.5, 64);
        let coarse = cluster(&fine, 0.12);
        assert!(
            coarse.len() * 5 < fine.len(),
            "{} of {} vertices",
            coarse.len(),
            fine.len()
        );
        assert_eq!(coarse.len() % 3, 0);
        // Every corner is the mean of points on the sphere within one cell: within the
        // cell's diagonal of the surface, and inside it (a mean of points on a convex
        // surface).
        for v in &coarse {
            let r = Vec3::from_array(v.position).length();
            assert!(r <= 0.5 + 1e-4 && r > 0.5 - 0.12 * 3f32.sqrt(), "{r}");
        }
        // Its extent along each axis is within a cell of the sphere's.
        let hi = coarse
            .iter()
            .map(|v| v.position[0])
            .fold(f32::MIN, f32::max);
        assert!(hi > 0.5 - 0.12 && hi <= 0.5 + 1e-4, "{hi}");
    }

    #[test]
    fn a_box_larger_than_a_cell_is_kept_whole() {
        // Its eight corners are in eight cells: every triangle survives, corners unmoved.
        let b = cuboid(Vec3::new(0.3, 0.3, 0.3), Vec3::splat(0.25), [1.0; 4]);
        let c = cluster(&b, 0.12);
        assert_eq!(c.len(), b.len());
        for (a, b) in c.iter().zip(&b) {
            let d = Vec3::from_array(a.position) - Vec3::from_array(b.position);
            assert!(d.length() < 1e-6 && a.normal == b.normal, "{a:?} {b:?}");
        }
    }

    #[test]
    fn a_part_smaller_than_a_cell_collapses_to_nothing() {
        let b = cuboid(Vec3::splat(0.05), Vec3::splat(0.01), [1.0; 4]);
        assert!(cluster(&b, 0.12).is_empty());
    }

    #[test]
    fn the_shipped_cars_far_away_are_a_fraction_of_their_triangles_and_keep_their_size() {
        for (name, glb) in sim_core::model::BUILTIN_MODELS {
            let file = sim_core::model::file::read(name, glb).unwrap();
            let assembly = sim_core::blueprint::builtin_car(name).unwrap();
            let model = crate::mesh::CarModel::from_file(
                &file,
                &sim_core::vehicle::Vehicle::of_assembly(&assembly),
                [1.0; 3],
            );
            // At each level, a part lacking it (a light) drawn at its finest.
            let count = |level: usize| -> usize {
                model
                    .parts
                    .iter()
                    .map(|p| match level {
                        0 => p.vertices.len(),
                        _ => coarser(p).get(level - 1).unwrap_or(&p.vertices).len(),
                    })
                    .sum::<usize>()
                    / 3
            };
            let (full, one, two) = (count(0), count(1), count(2));
            eprintln!("{name}: {full} triangles, {one} at level 1, {two} at level 2");
            assert!(
                one * 3 < full * 2 && two * 5 < full,
                "{name}: {full} {one} {two}"
            );
            // The body keeps its length and height to within a cell.
            let body = |cell: Option<f32>| {
                let part = model.parts.iter().find(|p| p.place == Place::Body);
                let v = cell.map_or(part.unwrap().vertices.clone(), |c| {
                    cluster(&part.unwrap().vertices, c)
                });
                v.iter().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), v| {
                    let p = Vec3::from_array(v.position);
                    (lo.min(p), hi.max(p))
                })
            };
            let ((lo, hi), (clo, chi)) = (body(None), body(Some(CELLS_M[1])));
            assert!(
                (hi - lo - (chi - clo)).abs().max_element() < CELLS_M[1],
                "{name}: {lo} {hi} against {clo} {chi}"
            );
        }
    }

    #[test]
    fn the_level_rises_with_distance_and_falls_with_the_pictures_size() {
        // 450 pixels high at 60 degrees: 390 pixels a metre a metre away. Level 1's cell
        // spans two pixels at 17.5 m, level 2's at 39.0 m.
        let pixels = 450.0 / (2.0 * (30f32).to_radians().tan());
        assert_eq!(level(3.0, pixels), 0);
        assert_eq!(level(17.0, pixels), 0);
        assert_eq!(level(18.0, pixels), 1);
        assert_eq!(level(38.5, pixels), 1);
        assert_eq!(level(39.5, pixels), 2);
        assert_eq!(level(5000.0, pixels), 2);
        // Twice as many pixels, twice as far.
        assert_eq!(level(34.5, pixels * 2.0), 0);
        assert_eq!(level(35.5, pixels * 2.0), 1);
    }
}
