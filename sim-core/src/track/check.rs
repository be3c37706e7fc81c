//! Validation of a loaded track: what `hempster check TRACK.glb` reports.

use super::Track;
use glam::DVec3;

/// How far above or below a start slot the road may be, m.
const SLOT_ROAD_REACH: f64 = 2.0;
/// Triangles smaller than this are degenerate, m².
const MIN_TRIANGLE_AREA: f64 = 1e-6;

/// Every problem with `track`, worded for a person; empty when it is fine to race on.
pub fn check(track: &Track) -> Vec<String> {
    let mut problems = Vec::new();
    let line = &track.drive_line;
    if line.is_empty() {
        problems.push(
            "no `DriveLine` node: the track needs a closed polyline along the racing line"
                .to_owned(),
        );
    } else if line.len() < 3 {
        problems.push(format!(
            "`DriveLine` has {} knots; a closed line needs at least 3",
            line.len()
        ));
    } else if !track.drive_line_closed {
        problems.push(
            "`DriveLine` is open: make it a LINE_LOOP, or end it on its first knot".to_owned(),
        );
    }
    for (i, w) in line.windows(2).enumerate() {
        if w[0].distance(w[1]) < 1e-3 {
            problems.push(format!("`DriveLine` knots {i} and {} coincide", i + 1));
        }
    }
    if track.start_slots.is_empty() {
        problems.push("no start slots: add point nodes `startpos00`, `startpos01`, ...".to_owned());
    }
    if !track.has_sky {
        problems.push("no `Sky` node".to_owned());
    }
    if !track
        .meshes
        .iter()
        .any(|m| m.surface.is_road() && !m.triangles.is_empty())
    {
        problems
            .push("no road surface: no triangles with an `asphalt` or `kerb` material".to_owned());
    }
    for (n, slot) in track.start_slots.iter().enumerate() {
        if road_height_near(track, slot.position).is_none() {
            let p = slot.position;
            problems.push(format!(
                "`startpos{n:02}` at ({:.1}, {:.1}, {:.1}) is not on the road (no asphalt or kerb within {SLOT_ROAD_REACH} m below or above)",
                p.x, p.y, p.z
            ));
        }
    }
    // The racing line must run on the road, with nothing else laid over it (run-off
    // folding over the inside of a tight corner would put grass under a car on the line).
    let off: Vec<usize> = (0..line.len())
        .filter(|&i| !top_surface_near(track, line[i]).is_some_and(|(kind, _)| kind.is_road()))
        .collect();
    if let Some(&first) = off.first() {
        let p = line[first];
        problems.push(format!(
            "{} `DriveLine` knot(s) not on open road, the first is #{first} at ({:.1}, {:.1}, {:.1})",
            off.len(),
            p.x,
            p.y,
            p.z
        ));
    }
    for m in &track.meshes {
        let degenerate: Vec<usize> = m
            .triangles
            .iter()
            .enumerate()
            .filter(|(_, t)| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                (b - a).cross(c - a).length() / 2.0 < MIN_TRIANGLE_AREA
            })
            .map(|(i, _)| i)
            .collect();
        if let Some(first) = degenerate.first() {
            problems.push(format!(
                "{} degenerate `{}` triangle(s) (area under {MIN_TRIANGLE_AREA} m²), the first is #{first}",
                degenerate.len(),
                m.surface.name()
            ));
        }
    }
    problems
}

/// Height of the road (asphalt or kerb) straight above or below `p`, within reach.
pub fn road_height_near(track: &Track, p: DVec3) -> Option<f64> {
    track
        .meshes
        .iter()
        .filter(|m| m.surface.is_road())
        .flat_map(|m| {
            m.triangles
                .iter()
                .map(move |t| t.map(|i| m.vertices[i as usize]))
        })
        .filter_map(|[a, b, c]| height_in_triangle(p, a, b, c))
        .filter(|z| (z - p.z).abs() <= SLOT_ROAD_REACH)
        .min_by(|x, y| (x - p.z).abs().total_cmp(&(y - p.z).abs()))
}

/// The highest surface straight above or below `p` within reach, and its height (paint is
/// not a surface: a car touches the road under it).
pub fn top_surface_near(track: &Track, p: DVec3) -> Option<(super::SurfaceKind, f64)> {
    track
        .meshes
        .iter()
        .filter(|m| m.surface != super::SurfaceKind::Paint)
        .flat_map(|m| {
            m.triangles
                .iter()
                .map(move |t| (m.surface, t.map(|i| m.vertices[i as usize])))
        })
        .filter_map(|(kind, [a, b, c])| height_in_triangle(p, a, b, c).map(|z| (kind, z)))
        .filter(|(_, z)| (z - p.z).abs() <= SLOT_ROAD_REACH)
        .max_by(|x, y| x.1.total_cmp(&y.1))
}

/// Height of triangle (a, b, c) at p's x and y, if p lies inside it seen from above.
fn height_in_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let det = (b.y - c.y) * (a.x - c.x) + (c.x - b.x) * (a.y - c.y);
    if det.abs() < 1e-12 {
        return None;
    }
    let l1 = ((b.y - c.y) * (p.x - c.x) + (c.x - b.x) * (p.y - c.y)) / det;
    let l2 = ((c.y - a.y) * (p.x - c.x) + (a.x - c.x) * (p.y - c.y)) / det;
    let l3 = 1.0 - l1 - l2;
    let eps = -1e-9;
    (l1 >= eps && l2 >= eps && l3 >= eps).then_some(l1 * a.z + l2 * b.z + l3 * c.z)
}
