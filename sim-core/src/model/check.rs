//! A car model against the blueprint it is drawn for: what `hempster check --model` says.

use super::{BODY, CarModel, PartKind};
use crate::vehicle::Vehicle;
use glam::Vec3;

/// How far a wheel's node may be from its suspension's travel, m.
pub const WHEEL_PLACE_TOLERANCE_M: f32 = 0.15;
/// How far a wheel's mesh radius may be from its tyre's, as a fraction of the tyre's.
pub const WHEEL_SIZE_TOLERANCE: f32 = 0.2;

/// Everything wrong with `model` as the look of `vehicle`, each naming the node: the body's
/// node and every wheel's (by the assembly's wheel names), each wheel's place on its
/// suspension's travel and its size against its tyre, and the model's scale (1 unit, 1 m).
/// Empty when it fits.
pub fn check(model: &CarModel, vehicle: &Vehicle) -> Vec<String> {
    let mut problems = Vec::new();
    if model.part(BODY).is_none() {
        problems.push(format!(
            "no `{BODY}` node with a mesh: the car's body is drawn from it"
        ));
    }
    let missing: Vec<&str> = vehicle
        .wheels
        .iter()
        .map(|w| w.name.as_str())
        .filter(|name| model.part(name).is_none_or(|p| p.kind != PartKind::Wheel))
        .collect();
    if !missing.is_empty() {
        problems.push(format!(
            "no wheel node{} {} with a mesh: the assembly's wheels are {}",
            if missing.len() > 1 { "s" } else { "" },
            missing
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", "),
            vehicle
                .wheels
                .iter()
                .map(|w| format!("`{}`", w.name))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    for wheel in &vehicle.wheels {
        let Some(part) = model
            .part(&wheel.name)
            .filter(|p| p.kind == PartKind::Wheel)
        else {
            continue;
        };
        let s = &wheel.suspension;
        let (top, bottom) = (
            s.mount + s.axis * s.min_length,
            s.mount + s.axis * s.max_length,
        );
        let off = distance_to_segment(part.origin, top, bottom);
        if off > WHEEL_PLACE_TOLERANCE_M {
            problems.push(format!(
                "`{}` is at {} m, {off:.2} m from its suspension's travel ({} m to {} m): the node must be at the wheel's centre",
                wheel.name,
                shown(part.origin),
                shown(top),
                shown(bottom)
            ));
        }
        // The wheel's radius about its axle (the car's x through the node).
        let radius = part
            .primitives
            .iter()
            .flat_map(|p| p.positions.iter())
            .map(|p| p.y.hypot(p.z))
            .fold(0.0f32, f32::max);
        let tyre = wheel.tyre.radius;
        if (radius / tyre - 1.0).abs() > WHEEL_SIZE_TOLERANCE {
            problems.push(format!(
                "`{}` is {radius:.3} m in radius and its tyre {tyre:.3} m{}",
                wheel.name,
                scale_hint(radius / tyre)
            ));
        }
    }
    // The body against the wheelbase: longer than it, and not many times longer.
    let ys: Vec<f32> = vehicle
        .wheels
        .iter()
        .map(|w| w.suspension.mount.y)
        .collect();
    let wheelbase =
        ys.iter().copied().fold(f32::MIN, f32::max) - ys.iter().copied().fold(f32::MAX, f32::min);
    let (lo, hi) = model.body_bounds();
    let length = hi.y - lo.y;
    if wheelbase > 0.5
        && model.part(BODY).is_some()
        && !(wheelbase..=wheelbase * 3.0).contains(&length)
    {
        problems.push(format!(
            "the body is {length:.2} m long for a {wheelbase:.2} m wheelbase{}",
            scale_hint(length / (wheelbase * 1.8))
        ));
    }
    problems
}

/// What a size `ratio` times too big suggests.
fn scale_hint(ratio: f32) -> String {
    if ratio > 50.0 {
        ": 1 unit must be 1 m (was it exported in centimetres?)".into()
    } else if ratio < 0.02 {
        ": 1 unit must be 1 m (was it exported in kilometres?)".into()
    } else {
        String::new()
    }
}

fn shown(p: Vec3) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

fn distance_to_segment(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + ab * t)
}
