//! Bodies lofted from cross-sections: each section a superellipse across the car, the
//! sections joined along it, wheel arches cut where the wheels are.

use super::Section;
use crate::model::Primitive;
use crate::model::file::smooth_normals;
use glam::Vec3;

/// Points round each section.
pub const RING: usize = 40;
/// Spacing of the sections the loft is made of, m (between the source's, interpolated),
/// where nothing is cut: raising it draws fewer triangles for a coarser profile.
pub const STEP_M: f32 = 0.12;
/// Spacing of the sections across a wheel's arch, m, so that the arch is round.
pub const ARCH_STEP_M: f32 = 0.06;

/// A wheel's arch: the body is cut away within `radius` of `centre` (m, heights above the
/// road) outside the floor.
#[derive(Clone, Copy, Debug)]
pub struct Arch {
    pub centre: Vec3,
    pub radius: f32,
}

/// A loft's surface: smooth, one vertex per grid point, and its end caps.
#[derive(Clone, Debug, Default)]
pub struct Loft {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
}

/// Source sections interpolated at `y` (Catmull-Rom through them, by y).
fn section_at(keys: &[Section], y: f32) -> Section {
    // `keys` run front (largest y) to back.
    let n = keys.len();
    let k = (0..n - 1)
        .find(|&k| y <= keys[k].y && y >= keys[k + 1].y)
        .unwrap_or(if y > keys[0].y { 0 } else { n - 2 });
    let span = keys[k].y - keys[k + 1].y;
    let t = if span > 0.0 {
        ((keys[k].y - y) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p0 = &keys[k.saturating_sub(1)];
    let (p1, p2) = (&keys[k], &keys[k + 1]);
    let p3 = &keys[(k + 2).min(n - 1)];
    let cr = |f: fn(&Section) -> f32| {
        let (a, b, c, d) = (f(p0), f(p1), f(p2), f(p3));
        let t2 = t * t;
        let t3 = t2 * t;
        0.5 * (2.0 * b
            + (c - a) * t
            + (2.0 * a - 5.0 * b + 4.0 * c - d) * t2
            + (3.0 * b - a - 3.0 * c + d) * t3)
    };
    // Between two keys the shape stays within them (no bulge past either).
    let bounded = |f: fn(&Section) -> f32| {
        let (lo, hi) = (f(p1).min(f(p2)), f(p1).max(f(p2)));
        cr(f).clamp(lo, hi)
    };
    Section {
        y,
        width: bounded(|s| s.width),
        bottom: bounded(|s| s.bottom),
        top: bounded(|s| s.top),
        round: bounded(|s| s.round),
        taper: bounded(|s| s.taper),
    }
}

/// Point `j` of [`RING`] round section `s`, from the bottom's middle towards the right.
fn ring_point(s: &Section, j: usize) -> Vec3 {
    let theta = -std::f32::consts::FRAC_PI_2 + std::f32::consts::TAU * j as f32 / RING as f32;
    let (sin, cos) = theta.sin_cos();
    let e = 2.0 / s.round;
    let signed = |v: f32| v.signum() * v.abs().powf(e);
    let half = (s.top - s.bottom) / 2.0;
    let width = s.width * (1.0 - s.taper * sin.max(0.0));
    Vec3::new(
        width * signed(cos),
        s.y,
        s.bottom + half + half * signed(sin),
    )
}

/// The surface through `sections` (at least two), arches cut outside `tub` of the middle.
pub fn loft(sections: &[Section], arches: &[Arch], tub: f32) -> Loft {
    let mut keys = sections.to_vec();
    keys.sort_by(|a, b| b.y.total_cmp(&a.y));
    let front = keys[0].y;
    // Every source section, and between them steps of STEP_M, finer across an arch (and
    // a little either side of it, where the cut begins).
    let near_arch = |y: f32| {
        arches
            .iter()
            .any(|a| (y - a.centre.y).abs() < a.radius + ARCH_STEP_M)
    };
    let mut ys = vec![front];
    for pair in keys.windows(2) {
        let (from, to) = (pair[0].y, pair[1].y);
        let mut y = from;
        while y > to {
            let step = if near_arch(y) || near_arch(y - STEP_M) {
                ARCH_STEP_M
            } else {
                STEP_M
            };
            // The last step to a source section is evened out with the one before it.
            let left = y - to;
            let n = (left / step).ceil().max(1.0);
            y = if n <= 1.0 { to } else { y - left / n };
            ys.push(y);
        }
    }
    ys.dedup();
    let count = ys.len() - 1;
    let stations: Vec<Section> = ys.iter().map(|&y| section_at(&keys, y)).collect();
    let mut loft = Loft::default();
    for s in &stations {
        for j in 0..RING {
            let mut p = ring_point(s, j);
            if p.x.abs() > tub {
                for a in arches
                    .iter()
                    .filter(|a| a.centre.x.signum() == p.x.signum())
                {
                    let dy = p.y - a.centre.y;
                    if dy.abs() < a.radius {
                        let arch = a.centre.z + (a.radius * a.radius - dy * dy).sqrt();
                        p.z = p.z.max(arch.min(s.top - 0.02));
                    }
                }
            }
            loft.positions.push(p);
        }
    }
    let at = |i: usize, j: usize| (i * RING + j % RING) as u32;
    for i in 0..count {
        for j in 0..RING {
            loft.indices.extend([at(i, j), at(i, j + 1), at(i + 1, j)]);
            loft.indices
                .extend([at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    loft.normals = smooth_normals(&loft.positions, &loft.indices);
    // The ends, flat: the front faces +y, the back -y.
    for (i, out) in [(0, 1.0f32), (count, -1.0)] {
        let s = &stations[i];
        let base = loft.positions.len() as u32;
        loft.positions
            .push(Vec3::new(0.0, s.y, (s.bottom + s.top) / 2.0));
        loft.normals.push(Vec3::Y * out);
        for j in 0..RING {
            loft.positions.push(loft.positions[at(i, j) as usize]);
            loft.normals.push(Vec3::Y * out);
        }
        for j in 0..RING as u32 {
            let (a, b) = (base + 1 + j, base + 1 + (j + 1) % RING as u32);
            if out > 0.0 {
                loft.indices.extend([base, b, a]);
            } else {
                loft.indices.extend([base, a, b]);
            }
        }
    }
    loft
}

/// `loft`'s triangles as primitives by the material `material(centroid, face normal)`
/// gives each.
pub fn split(loft: &Loft, material: impl Fn(Vec3, Vec3) -> usize) -> Vec<Primitive> {
    let mut out: Vec<(Primitive, Vec<u32>)> = Vec::new();
    for t in loft.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| loft.positions[i as usize]);
        let m = material((a + b + c) / 3.0, (b - a).cross(c - a).normalize_or_zero());
        let k = match out.iter().position(|(p, _)| p.material == m) {
            Some(k) => k,
            None => {
                out.push((
                    Primitive {
                        material: m,
                        ..Primitive::default()
                    },
                    vec![u32::MAX; loft.positions.len()],
                ));
                out.len() - 1
            }
        };
        let (prim, remap) = &mut out[k];
        for &i in t {
            if remap[i as usize] == u32::MAX {
                remap[i as usize] = prim.positions.len() as u32;
                prim.positions.push(loft.positions[i as usize]);
                prim.normals.push(loft.normals[i as usize]);
            }
            prim.indices.push(remap[i as usize]);
        }
    }
    out.into_iter().map(|(p, _)| p).collect()
}

/// Adds a box of half extents `half` round `centre` to `prim`, its faces flat.
pub fn cuboid(prim: &mut Primitive, centre: Vec3, half: Vec3) {
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let (u, v) = match axis {
                0 => (Vec3::Y, Vec3::Z),
                1 => (Vec3::Z, Vec3::X),
                _ => (Vec3::X, Vec3::Y),
            };
            // Counter-clockwise seen from outside.
            let (u, v) = if sign > 0.0 { (u, v) } else { (v, u) };
            let base = prim.positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                prim.positions.push(centre + (n + u * a + v * b) * half);
                prim.normals.push(n);
            }
            prim.indices
                .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
}
