//! The wheel-with-tyre blueprint (seed appendix 7.5.3) and its Hempster extensions.

use super::diagnostic::Diagnostic;
use super::model::{TyreBlueprint, WheelBlueprint, defaults};
use super::xml::{Ctx, Kind, Range, parse_document};
use roxmltree::Node;

/// The attributes of a `<Tyre>`: the seed's, then the extensions.
const TYRE_ATTRS: &[&str] = &[
    "name",
    "Radius",
    "LateralStiffness",
    "VerticalStiffness",
    "TorsionalStiffness",
    "MyLat",
    "MyLong",
    "MySlide",
    "SlipPeakLat",
    "SlipSlideLat",
    "StiffnessLat",
    "SlipPeakLong",
    "SlipSlideLong",
    "StiffnessLong",
    "LateralDamping",
    "VerticalDamping",
    "TorsionalDamping",
    "RollingResistance",
];

/// Parses a wheel file. `None` when it is malformed or lacks `<Wheel>` or `<Tyre>`; the
/// diagnostics tell whether a returned wheel is usable.
pub(crate) fn read_wheel_text(file: &str, text: &str) -> (Option<WheelBlueprint>, Vec<Diagnostic>) {
    let doc = match parse_document(file, text) {
        Ok(doc) => doc,
        Err(e) => return (None, vec![e]),
    };
    let mut ctx = Ctx::new(file, &doc);
    let wheel = read_wheel(&mut ctx);
    let mut diags = ctx.diags;
    diags.sort_by_key(|d| (d.line, d.column));
    (wheel, diags)
}

fn read_wheel(ctx: &mut Ctx) -> Option<WheelBlueprint> {
    let bp = ctx.blueprint(Kind::Wheel)?;
    let id = bp.attribute("id").unwrap_or("").to_string();
    let kids = ctx.children(bp, &["Wheel", "Tyre"]);
    let wheel = ctx.required_child(bp, &kids, "Wheel");
    let tyre = ctx.required_child(bp, &kids, "Tyre");
    let wheel = wheel.map(|n| wheel_of(ctx, n, &id));
    let tyre = tyre.map(|n| tyre_of(ctx, n, &id));
    let (mut wheel, tyre) = (wheel?, tyre?);
    wheel.tyre = tyre;
    Some(wheel)
}

fn wheel_of(ctx: &mut Ctx, node: Node, id: &str) -> WheelBlueprint {
    ctx.check_attributes(node, &["name", "Width", "HubOffset", "Radius"]);
    ctx.children(node, &[]);
    let width = ctx.req_f32(node, "Width", Range::Positive);
    let hub_offset = ctx.req_f32(node, "HubOffset", Range::Any);
    let radius = ctx.req_f32(node, "Radius", Range::Positive);
    WheelBlueprint {
        id: id.to_string(),
        name: node.attribute("name").unwrap_or(id).to_string(),
        width: width.unwrap_or(0.0),
        hub_offset: hub_offset.unwrap_or(0.0),
        radius: radius.unwrap_or(0.0),
        tyre: placeholder_tyre(),
    }
}

fn placeholder_tyre() -> TyreBlueprint {
    TyreBlueprint {
        name: String::new(),
        radius: 0.0,
        lateral_stiffness: 0.0,
        vertical_stiffness: 0.0,
        torsional_stiffness: 0.0,
        my_lat: 0.0,
        my_long: 0.0,
        my_slide: 0.0,
        slip_peak_lat: 0.0,
        slip_slide_lat: 0.0,
        stiffness_lat: 0.0,
        slip_peak_long: 0.0,
        slip_slide_long: 0.0,
        stiffness_long: 0.0,
        lateral_damping: 0.0,
        vertical_damping: 0.0,
        torsional_damping: 0.0,
        rolling_resistance: 0.0,
    }
}

/// `SlipSlide*` must lie beyond `SlipPeak*`.
fn check_slide_beyond_peak(
    ctx: &mut Ctx,
    node: Node,
    (peak_name, peak): (&str, Option<f32>),
    (slide_name, slide): (&str, Option<f32>),
) {
    if let (Some(peak), Some(slide)) = (peak, slide)
        && slide <= peak
    {
        ctx.error_at(
            Ctx::at_attr_or_node(node, slide_name),
            format!(
                "`{slide_name}` of <Tyre> ({slide}) must be greater than `{peak_name}` ({peak}): \
                 the tyre slides only after its peak"
            ),
        );
    }
}

fn tyre_of(ctx: &mut Ctx, node: Node, id: &str) -> TyreBlueprint {
    ctx.check_attributes(node, TYRE_ATTRS);
    ctx.children(node, &[]);
    let pos = Range::Positive;
    let radius = ctx.req_f32(node, "Radius", pos);
    let lateral = ctx.req_f32(node, "LateralStiffness", pos);
    let vertical = ctx.req_f32(node, "VerticalStiffness", pos);
    let torsional = ctx.req_f32(node, "TorsionalStiffness", pos);
    let my_lat = ctx.req_f32(node, "MyLat", pos);
    let my_long = ctx.req_f32(node, "MyLong", pos);
    let my_slide = ctx.req_f32(node, "MySlide", pos);
    let peak_lat = ctx.req_f32(node, "SlipPeakLat", pos);
    let slide_lat = ctx.req_f32(node, "SlipSlideLat", pos);
    let stiffness_lat = ctx.req_f32(node, "StiffnessLat", pos);
    let peak_long = ctx.req_f32(node, "SlipPeakLong", pos);
    let slide_long = ctx.req_f32(node, "SlipSlideLong", pos);
    let stiffness_long = ctx.req_f32(node, "StiffnessLong", pos);
    check_slide_beyond_peak(
        ctx,
        node,
        ("SlipPeakLat", peak_lat),
        ("SlipSlideLat", slide_lat),
    );
    check_slide_beyond_peak(
        ctx,
        node,
        ("SlipPeakLong", peak_long),
        ("SlipSlideLong", slide_long),
    );
    let non_negative = Range::NonNegative;
    let lateral_damping = ctx
        .opt_f32(node, "LateralDamping", non_negative)
        .or_else(|| lateral.map(|k| defaults::LATERAL_DAMPING_TIME * k));
    let vertical_damping = ctx
        .opt_f32(node, "VerticalDamping", non_negative)
        .or_else(|| vertical.map(|k| defaults::VERTICAL_DAMPING_TIME * k));
    let torsional_damping = ctx
        .opt_f32(node, "TorsionalDamping", non_negative)
        .or_else(|| torsional.map(|k| defaults::TORSIONAL_DAMPING_TIME * k));
    let rolling_resistance = ctx
        .opt_f32(node, "RollingResistance", non_negative)
        .or(defaults::ROLLING_RESISTANCE);
    TyreBlueprint {
        name: node.attribute("name").unwrap_or(id).to_string(),
        radius: radius.unwrap_or(0.0),
        lateral_stiffness: lateral.unwrap_or(0.0),
        vertical_stiffness: vertical.unwrap_or(0.0),
        torsional_stiffness: torsional.unwrap_or(0.0),
        my_lat: my_lat.unwrap_or(0.0),
        my_long: my_long.unwrap_or(0.0),
        my_slide: my_slide.unwrap_or(0.0),
        slip_peak_lat: peak_lat.unwrap_or(0.0),
        slip_slide_lat: slide_lat.unwrap_or(0.0),
        stiffness_lat: stiffness_lat.unwrap_or(0.0),
        slip_peak_long: peak_long.unwrap_or(0.0),
        slip_slide_long: slide_long.unwrap_or(0.0),
        stiffness_long: stiffness_long.unwrap_or(0.0),
        lateral_damping: lateral_damping.unwrap_or(0.0),
        vertical_damping: vertical_damping.unwrap_or(0.0),
        torsional_damping: torsional_damping.unwrap_or(0.0),
        rolling_resistance: rolling_resistance.unwrap_or(0.0),
    }
}
