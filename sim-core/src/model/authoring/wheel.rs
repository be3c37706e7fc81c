//! A wheel, centred on its hub with its axle along the car's x: a tyre with rounded
//! sidewalls and shoulders, a rim with its barrel, lip, hub and spokes, and a brake disc
//! behind them. The outer face is +x for a right wheel, -x for a left one.

use super::body::cuboid;
use super::materials::{DISC, RIM, RUBBER};
use crate::model::Primitive;
use glam::{Quat, Vec2, Vec3};

/// Steps round the axle: raising it rounds the wheel for more triangles.
pub const SEGMENTS: usize = 24;
/// Steps across the tyre's section, bead to bead.
pub const TYRE_STEPS: usize = 10;

/// A wheel of tyre `radius` and `width` (m), its rim `rim` of the radius, with `spokes`.
pub fn wheel(radius: f32, width: f32, rim: f32, spokes: u32, left: bool) -> Vec<Primitive> {
    let r = radius;
    let half = width / 2.0;
    let rim_r = rim * r;
    // The tyre's section: a superellipse round the middle of the sidewall, its beads tucked
    // under the rim's edge, open where the rim is.
    let bead = rim_r - 0.02;
    let centre = Vec2::new(0.0, (r + bead) / 2.0);
    let (a, b) = (half, (r - bead) / 2.0);
    let signed = |v: f32| v.signum() * v.abs().powf(0.5);
    let tyre_profile: Vec<Vec2> = (0..=TYRE_STEPS)
        .map(|k| {
            let psi = -std::f32::consts::FRAC_PI_2
                + 0.45
                + (std::f32::consts::TAU - 0.9) * k as f32 / TYRE_STEPS as f32;
            centre + Vec2::new(a * signed(psi.cos()), b * signed(psi.sin()))
        })
        .collect();
    let mut tyre = revolve(&tyre_profile, centre, RUBBER);
    // The rim: its barrel seen from outside through the spokes (facing the axle), the lip
    // round its edge and the hub's cap.
    let lip = [
        Vec2::new(half - 0.01, rim_r + 0.012),
        Vec2::new(half - 0.004, rim_r - 0.004),
        Vec2::new(half - 0.012, rim_r - 0.025),
        Vec2::new(-half + 0.01, rim_r - 0.025),
    ];
    let mut rim_prim = revolve(&lip, Vec2::new(0.0, rim_r + 0.05), RIM);
    let hub = [
        Vec2::new(half - 0.07, 0.24 * r),
        Vec2::new(half - 0.03, 0.24 * r),
        Vec2::new(half - 0.02, 0.14 * r),
        Vec2::new(half - 0.018, 0.0),
    ];
    append(&mut rim_prim, revolve(&hub, Vec2::new(-1.0, 0.0), RIM));
    let (inner, outer) = (0.2 * r, rim_r - 0.02);
    for s in 0..spokes.max(1) {
        let mut spoke = Primitive::default();
        cuboid(
            &mut spoke,
            Vec3::new(half - 0.045, (inner + outer) / 2.0, 0.0),
            Vec3::new(0.018, (outer - inner) / 2.0, 0.07 * r),
        );
        let turn = Quat::from_rotation_x(std::f32::consts::TAU * s as f32 / spokes.max(1) as f32);
        for (p, n) in spoke.positions.iter_mut().zip(&mut spoke.normals) {
            *p = turn * *p;
            *n = turn * *n;
        }
        append(&mut rim_prim, spoke);
    }
    // The brake disc, a thin ring behind the spokes.
    let disc = [
        Vec2::new(half - 0.09, 0.25 * r),
        Vec2::new(half - 0.09, rim_r - 0.05),
        Vec2::new(half - 0.11, rim_r - 0.05),
        Vec2::new(half - 0.11, 0.25 * r),
    ];
    let disc = revolve(
        &disc,
        Vec2::new(half - 0.1, (0.25 * r + rim_r - 0.05) / 2.0),
        DISC,
    );
    let mut parts = vec![std::mem::take(&mut tyre), rim_prim, disc];
    if left {
        for p in &mut parts {
            for (v, n) in p.positions.iter_mut().zip(&mut p.normals) {
                v.x = -v.x;
                n.x = -n.x;
            }
            for t in p.indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
    }
    parts
}

/// `b` joined onto `a` (one material).
fn append(a: &mut Primitive, b: Primitive) {
    let base = a.positions.len() as u32;
    a.positions.extend(b.positions);
    a.normals.extend(b.normals);
    a.indices.extend(b.indices.iter().map(|i| i + base));
}

/// The surface `profile` (x along the axle, distance from it) sweeps round the axle, its
/// normals away from `inside` (a point of the profile's plane the surface wraps).
fn revolve(profile: &[Vec2], inside: Vec2, material: usize) -> Primitive {
    let n = profile.len();
    // Each profile point's normal: across its neighbours' chord, away from `inside`.
    let normals: Vec<Vec2> = (0..n)
        .map(|k| {
            let t = profile[(k + 1).min(n - 1)] - profile[k.saturating_sub(1)];
            let mut nrm = Vec2::new(-t.y, t.x).normalize_or_zero();
            if nrm.dot(profile[k] - inside) < 0.0 {
                nrm = -nrm;
            }
            nrm
        })
        .collect();
    let mut prim = Primitive {
        material,
        ..Primitive::default()
    };
    for m in 0..=SEGMENTS {
        let (sin, cos) = (std::f32::consts::TAU * m as f32 / SEGMENTS as f32).sin_cos();
        for (p, nrm) in profile.iter().zip(&normals) {
            prim.positions.push(Vec3::new(p.x, p.y * cos, p.y * sin));
            prim.normals
                .push(Vec3::new(nrm.x, nrm.y * cos, nrm.y * sin));
        }
    }
    let at = |m: usize, k: usize| (m * n + k) as u32;
    for m in 0..SEGMENTS {
        for k in 0..n - 1 {
            for t in [
                [at(m, k), at(m + 1, k), at(m, k + 1)],
                [at(m + 1, k), at(m + 1, k + 1), at(m, k + 1)],
            ] {
                // Counter-clockwise seen from where the normals point.
                let [a, b, c] = t.map(|i| prim.positions[i as usize]);
                let mean: Vec3 = t.iter().map(|&i| prim.normals[i as usize]).sum();
                if (b - a).cross(c - a).dot(mean) < 0.0 {
                    prim.indices.extend([t[0], t[2], t[1]]);
                } else {
                    prim.indices.extend(t);
                }
            }
        }
    }
    prim
}
