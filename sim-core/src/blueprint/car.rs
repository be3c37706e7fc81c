//! `<MyFirstCar>`: the car blueprint (seed appendix 7.5.2) and its Hempster extensions.

use super::diagnostic::Diagnostic;
use super::model::{
    AeroBlueprint, CarBlueprint, ClutchBlueprint, ColliderBlueprint, DEFAULT_GEAR_RATIOS,
    DifferentialBlueprint, EngineBlueprint, GearboxBlueprint, PrismaticBlueprint,
    RigidBodyBlueprint, Vrf, default_full_curve, default_zero_curve, defaults,
};
use super::xml::{Ctx, Kind, Range, parse_document, parse_number, shown, tag, tokens};
use roxmltree::Node;

/// The elements a `<MyFirstCar>` may hold.
const CAR_ELEMENTS: &[&str] = &[
    "RigidBody",
    "Engine",
    "Gearbox",
    "Clutch",
    "Differential",
    "Aerodynamics",
    "Collider",
    "Suspension",
];

/// The attributes of a `<Prismatic>`: the seed's, then the extensions.
const PRISMATIC_ATTRS: &[&str] = &[
    "name",
    "vJointMount_VRF",
    "vJointAxis_VRF",
    "vRollPoint_VRF",
    "vRollAxis_VRF",
    "DefaultRotation",
    "MaxSteeringRotation",
    "Drive",
    "Brake",
    "HandBrake",
    "BrakeTorque",
    "Inertia",
    "Mass",
    "SpringLength",
    "SpringStiffness",
    "DampingBump",
    "DampingRebound",
    "MinLength",
    "MaxLength",
    "Toe",
];

/// The smallest lever (m) a wheel's spring force may have about the body roll axis.
pub(crate) const MIN_ROLL_LEVER: f32 = 0.05;

/// Parses a car file. The car is `Some` whenever the document had a `<MyFirstCar>`, even
/// with errors (then with placeholder values), so an assembly can still check its mounts.
pub(crate) fn read_car_text(file: &str, text: &str) -> (Option<CarBlueprint>, Vec<Diagnostic>) {
    let doc = match parse_document(file, text) {
        Ok(doc) => doc,
        Err(e) => return (None, vec![e]),
    };
    let mut ctx = Ctx::new(file, &doc);
    let car = read_car(&mut ctx);
    let mut diags = ctx.diags;
    diags.sort_by_key(|d| (d.line, d.column));
    (car, diags)
}

fn read_car(ctx: &mut Ctx) -> Option<CarBlueprint> {
    let bp = ctx.blueprint(Kind::Car)?;
    let id = bp.attribute("id").unwrap_or("").to_string();
    let kids = ctx.children(bp, &["MyFirstCar"]);
    let car = ctx.required_child(bp, &kids, "MyFirstCar")?;
    ctx.check_attributes(car, &["name"]);
    let name = car
        .attribute("name")
        .map_or_else(|| id.clone(), str::to_string);
    let kids = ctx.children(car, CAR_ELEMENTS);

    let rigid_body = match ctx.required_child(car, &kids, "RigidBody") {
        Some(n) => rigid_body(ctx, n),
        None => RigidBodyBlueprint {
            mass: 0.0,
            inertia: [0.0; 3],
            centre_of_mass: [0.0; 3],
        },
    };
    let engine = match ctx.required_child(car, &kids, "Engine") {
        Some(n) => engine(ctx, n),
        None => Engine::missing(),
    };
    let gearbox = ctx.required_child(car, &kids, "Gearbox");
    let gearbox = gearbox_of(ctx, gearbox, engine.max);
    let clutch = ctx.single(&kids, "Clutch");
    let clutch = clutch_of(ctx, clutch, &engine);
    let differential = ctx.single(&kids, "Differential");
    let differential = differential_of(ctx, differential);
    let aero = ctx.single(&kids, "Aerodynamics").map(|n| aero_of(ctx, n));
    let collider = ctx.single(&kids, "Collider");
    let suspensions = match ctx.required_child(car, &kids, "Suspension") {
        Some(n) => suspension(ctx, n),
        None => Vec::new(),
    };
    let collider = collider_of(ctx, collider, &suspensions);

    Some(CarBlueprint {
        id,
        name,
        rigid_body,
        engine: engine.blueprint,
        gearbox,
        clutch,
        differential,
        aero,
        collider,
        suspensions,
    })
}

fn rigid_body(ctx: &mut Ctx, node: Node) -> RigidBodyBlueprint {
    ctx.check_attributes(node, &["mass", "inertia", "vCentreOfMass_VRF"]);
    ctx.children(node, &[]);
    let mass = ctx.req_f32(node, "mass", Range::Positive);
    let inertia = ctx.req_vec3(node, "inertia", Range::Positive);
    let centre = ctx
        .opt_vec3(node, "vCentreOfMass_VRF", Range::Any)
        .or([0.0; 3]);
    RigidBodyBlueprint {
        mass: mass.unwrap_or(0.0),
        inertia: inertia.unwrap_or([0.0; 3]),
        centre_of_mass: centre.unwrap_or([0.0; 3]),
    }
}

/// The engine, with the values other elements' defaults depend on (`None` where wrong).
struct Engine {
    blueprint: EngineBlueprint,
    torque: Option<f32>,
    max: Option<f32>,
    idle: Option<f32>,
}

impl Engine {
    fn missing() -> Self {
        Engine {
            blueprint: EngineBlueprint {
                torque: 0.0,
                max_speed: 0.0,
                idle_speed: 0.0,
                inertia: 0.0,
                full_throttle: Vec::new(),
                zero_throttle: Vec::new(),
            },
            torque: None,
            max: None,
            idle: None,
        }
    }
}

/// A `<TorqueCurve>` element and its points (`None` when they are wrong).
type ExplicitCurve<'a, 'i> = (Node<'a, 'i>, Option<Vec<(f32, f32)>>);

fn engine(ctx: &mut Ctx, node: Node) -> Engine {
    ctx.check_attributes(node, &["torque", "maxspeed", "idlespeed", "inertia"]);
    let torque = ctx.req_f32(node, "torque", Range::Positive);
    let max = ctx.req_f32(node, "maxspeed", Range::Positive);
    let mut idle = ctx
        .opt_f32(node, "idlespeed", Range::Positive)
        .or_else(|| max.map(|m| defaults::IDLE_SPEED_FRACTION * m));
    if let (Some(i), Some(m)) = (idle, max)
        && i >= m
    {
        ctx.error_at(
            Ctx::at_attr_or_node(node, "idlespeed"),
            format!(
                "`idlespeed` of {} ({i} rad/s) must be below `maxspeed` ({m} rad/s)",
                tag(node)
            ),
        );
        idle = None;
    }
    let inertia = ctx
        .opt_f32(node, "inertia", Range::Positive)
        .or(defaults::ENGINE_INERTIA);

    // Explicit curves: `None` absent, `Some(None)` wrong, `Some(Some(points))`.
    let mut full: Option<ExplicitCurve> = None;
    let mut zero: Option<ExplicitCurve> = None;
    for curve in ctx.children(node, &["TorqueCurve"]) {
        ctx.check_attributes(curve, &["throttle", "points"]);
        ctx.children(curve, &[]);
        let Some(throttle) = ctx.required_attr(curve, "throttle") else {
            continue;
        };
        let is_zero = match throttle.value().trim() {
            "full" => false,
            "zero" => true,
            other => {
                ctx.error_at(
                    Ctx::at_value(&throttle),
                    format!(
                        "`throttle` of <TorqueCurve> must be `full` or `zero`, not `{}`",
                        shown(other)
                    ),
                );
                continue;
            }
        };
        let slot = if is_zero { &mut zero } else { &mut full };
        if let Some((first, _)) = slot {
            let line = ctx.line_of(*first);
            ctx.error_at(
                Ctx::at_node(curve),
                format!(
                    "a second <TorqueCurve throttle=\"{}\"> (the first is on line {line})",
                    throttle.value().trim()
                ),
            );
            continue;
        }
        let points = torque_curve(ctx, curve, is_zero);
        *slot = Some((curve, points));
    }

    if let (Some((curve, Some(points))), Some(t)) = (&full, torque) {
        let peak = points.iter().map(|p| p.1).fold(f32::MIN, f32::max);
        if (peak - t).abs() > 0.02 * t {
            ctx.warning_at(
                Ctx::at_node(*curve),
                format!(
                    "the full-throttle <TorqueCurve> peaks at {peak} N·m but `torque` of \
                     <Engine> says {t} N·m; the curve is used"
                ),
            );
        }
    }
    let both = torque.zip(max);
    let full_throttle = match full {
        Some((_, points)) => points,
        None => both.map(|(t, m)| default_full_curve(t, m)),
    };
    let zero_throttle = match zero {
        Some((_, points)) => points,
        None => both.map(|(t, m)| default_zero_curve(t, m)),
    };
    Engine {
        blueprint: EngineBlueprint {
            torque: torque.unwrap_or(0.0),
            max_speed: max.unwrap_or(0.0),
            idle_speed: idle.unwrap_or(0.0),
            inertia: inertia.unwrap_or(0.0),
            full_throttle: full_throttle.unwrap_or_default(),
            zero_throttle: zero_throttle.unwrap_or_default(),
        },
        torque,
        max,
        idle,
    }
}

/// `points="speed:torque ..."` of a `<TorqueCurve>`: at least two pairs, speeds >= 0 and
/// strictly increasing, torques >= 0 at full throttle and <= 0 at zero throttle.
fn torque_curve(ctx: &mut Ctx, node: Node, zero: bool) -> Option<Vec<(f32, f32)>> {
    let attr = ctx.required_attr(node, "points")?;
    let toks = tokens(attr.value());
    if toks.len() < 2 {
        ctx.error_at(
            Ctx::at_value(&attr),
            format!(
                "`points` of <TorqueCurve> needs at least 2 `speed:torque` pairs, found {}",
                toks.len()
            ),
        );
        return None;
    }
    let mut points: Vec<(f32, f32)> = Vec::with_capacity(toks.len());
    let mut ok = true;
    for (offset, tok) in toks {
        let pos = ctx.at_value_offset(&attr, offset);
        let Some((speed, torque)) = tok.split_once(':') else {
            ctx.error_at(
                pos,
                format!(
                    "`{}` in `points` of <TorqueCurve> is not a `speed:torque` pair",
                    shown(tok)
                ),
            );
            ok = false;
            continue;
        };
        let (speed, torque) = match (parse_number(speed), parse_number(torque)) {
            (Ok(s), Ok(t)) => (s, t),
            (Err(why), _) | (_, Err(why)) => {
                ctx.error_at(
                    pos,
                    format!(
                        "in the pair `{}` of `points` of <TorqueCurve>: {why}",
                        shown(tok)
                    ),
                );
                ok = false;
                continue;
            }
        };
        let problem = if speed < 0.0 {
            Some(format!("speed {speed} rad/s is negative"))
        } else if zero && torque > 0.0 {
            Some(format!(
                "torque {torque} N·m is positive; the zero-throttle curve is engine braking (<= 0)"
            ))
        } else if !zero && torque < 0.0 {
            Some(format!(
                "torque {torque} N·m is negative; full-throttle torques must be >= 0"
            ))
        } else {
            match points.last() {
                Some(&(prev, _)) if speed <= prev => Some(format!(
                    "speed {speed} rad/s does not follow {prev} rad/s; speeds must increase \
                     strictly"
                )),
                _ => None,
            }
        };
        match problem {
            Some(why) => {
                ctx.error_at(pos, format!("`points` of <TorqueCurve>: {why}"));
                ok = false;
            }
            None => points.push((speed, torque)),
        }
    }
    ok.then_some(points)
}

fn gearbox_of(ctx: &mut Ctx, node: Option<Node>, max: Option<f32>) -> GearboxBlueprint {
    let Some(node) = node else {
        let max = max.unwrap_or(0.0);
        return GearboxBlueprint {
            auto: true,
            ratios: DEFAULT_GEAR_RATIOS.to_vec(),
            reverse: defaults::REVERSE_RATIO,
            final_drive: defaults::FINAL_DRIVE,
            shift_time: defaults::SHIFT_TIME,
            upshift_speed: defaults::UPSHIFT_FRACTION * max,
            downshift_speed: defaults::DOWNSHIFT_FRACTION * max,
        };
    };
    ctx.check_attributes(
        node,
        &[
            "autogears",
            "ratios",
            "reverse",
            "finaldrive",
            "shifttime",
            "upshiftspeed",
            "downshiftspeed",
        ],
    );
    ctx.children(node, &[]);
    let auto = ctx
        .required_attr(node, "autogears")
        .and_then(|a| match a.value().trim() {
            "1" | "true" => Some(true),
            "0" | "false" => Some(false),
            other => {
                ctx.error_at(
                    Ctx::at_value(&a),
                    format!(
                        "`autogears` of <Gearbox> must be `1` (automatic) or `0` (manual), \
                         not `{}`",
                        shown(other)
                    ),
                );
                None
            }
        });
    let ratios = ctx
        .opt_list(node, "ratios", Range::Positive)
        .or(DEFAULT_GEAR_RATIOS.to_vec());
    if let Some(r) = &ratios
        && r.windows(2).any(|w| w[1] >= w[0])
    {
        ctx.warning_at(
            Ctx::at_attr_or_node(node, "ratios"),
            "`ratios` of <Gearbox> do not fall from first gear up; check their order",
        );
    }
    let reverse = ctx
        .opt_f32(node, "reverse", Range::Positive)
        .or(defaults::REVERSE_RATIO);
    let final_drive = ctx
        .opt_f32(node, "finaldrive", Range::Positive)
        .or(defaults::FINAL_DRIVE);
    let shift_time = ctx
        .opt_f32(node, "shifttime", Range::NonNegative)
        .or(defaults::SHIFT_TIME);
    let up_got = ctx.opt_f32(node, "upshiftspeed", Range::Positive);
    let up_explicit = up_got.is_present();
    let up = up_got.or_else(|| max.map(|m| defaults::UPSHIFT_FRACTION * m));
    let down_got = ctx.opt_f32(node, "downshiftspeed", Range::Positive);
    let down_explicit = down_got.is_present();
    let down = down_got.or_else(|| max.map(|m| defaults::DOWNSHIFT_FRACTION * m));
    if let (Some(u), Some(d)) = (up, down)
        && d >= u
    {
        let name = if down_explicit || !up_explicit {
            "downshiftspeed"
        } else {
            "upshiftspeed"
        };
        let note = |explicit: bool| if explicit { "" } else { ", the default" };
        ctx.error_at(
            Ctx::at_attr_or_node(node, name),
            format!(
                "`downshiftspeed` of <Gearbox> ({d} rad/s{}) must be below `upshiftspeed` \
                 ({u} rad/s{})",
                note(down_explicit),
                note(up_explicit)
            ),
        );
    }
    if let (Some(u), Some(m)) = (up, max)
        && u > m
    {
        ctx.warning_at(
            Ctx::at_attr_or_node(node, "upshiftspeed"),
            format!(
                "`upshiftspeed` of <Gearbox> ({u} rad/s) is above the engine's `maxspeed` \
                 ({m} rad/s): the automatic gearbox never shifts up"
            ),
        );
    }
    GearboxBlueprint {
        auto: auto.unwrap_or(true),
        ratios: ratios.unwrap_or_default(),
        reverse: reverse.unwrap_or(0.0),
        final_drive: final_drive.unwrap_or(0.0),
        shift_time: shift_time.unwrap_or(0.0),
        upshift_speed: up.unwrap_or(0.0),
        downshift_speed: down.unwrap_or(0.0),
    }
}

fn clutch_of(ctx: &mut Ctx, node: Option<Node>, engine: &Engine) -> ClutchBlueprint {
    let default_torque = || engine.torque.map(|t| defaults::CLUTCH_TORQUE_FACTOR * t);
    let default_engage = || {
        engine
            .idle
            .zip(engine.max)
            .map(|(i, m)| i + defaults::CLUTCH_ENGAGE_FRACTION * (m - i))
    };
    let Some(node) = node else {
        return ClutchBlueprint {
            max_torque: default_torque().unwrap_or(0.0),
            engage_speed: default_engage().unwrap_or(0.0),
        };
    };
    ctx.check_attributes(node, &["torque", "engagespeed"]);
    ctx.children(node, &[]);
    let max_torque = ctx
        .opt_f32(node, "torque", Range::Positive)
        .or_else(default_torque);
    let engage = ctx
        .opt_f32(node, "engagespeed", Range::Positive)
        .or_else(default_engage);
    if let (Some(s), Some(i), Some(m)) = (engage, engine.idle, engine.max)
        && (s <= i || s > m)
    {
        ctx.error_at(
            Ctx::at_attr_or_node(node, "engagespeed"),
            format!(
                "`engagespeed` of <Clutch> ({s} rad/s) must lie above the idle speed ({i} rad/s) \
                 and not above `maxspeed` ({m} rad/s)"
            ),
        );
    }
    ClutchBlueprint {
        max_torque: max_torque.unwrap_or(0.0),
        engage_speed: engage.unwrap_or(0.0),
    }
}

fn differential_of(ctx: &mut Ctx, node: Option<Node>) -> DifferentialBlueprint {
    let Some(node) = node else {
        return DifferentialBlueprint::Open;
    };
    ctx.check_attributes(node, &["type", "preload", "lockratio"]);
    ctx.children(node, &[]);
    let preload = ctx.opt_f32(node, "preload", Range::NonNegative);
    let lock_ratio = ctx.opt_f32(node, "lockratio", Range::Within(0.0, 1.0));
    let Some(kind) = ctx.required_attr(node, "type") else {
        return DifferentialBlueprint::Open;
    };
    let plain = match kind.value().trim() {
        "open" => DifferentialBlueprint::Open,
        "locked" => DifferentialBlueprint::Locked,
        "limitedslip" => {
            return DifferentialBlueprint::LimitedSlip {
                preload: preload.or(defaults::LSD_PRELOAD).unwrap_or(0.0),
                lock_ratio: lock_ratio.or(defaults::LSD_LOCK_RATIO).unwrap_or(0.0),
            };
        }
        other => {
            ctx.error_at(
                Ctx::at_value(&kind),
                format!(
                    "`type` of <Differential> must be `open`, `limitedslip` or `locked`, not `{}`",
                    shown(other)
                ),
            );
            return DifferentialBlueprint::Open;
        }
    };
    for name in ["preload", "lockratio"] {
        if let Some(attr) = node.attribute_node(name) {
            ctx.warning_at(
                attr.range().start,
                format!(
                    "`{name}` of <Differential> is ignored for type=\"{}\" (only `limitedslip` \
                     uses it)",
                    kind.value().trim()
                ),
            );
        }
    }
    plain
}

fn aero_of(ctx: &mut Ctx, node: Node) -> AeroBlueprint {
    ctx.check_attributes(node, &["dragarea", "liftarea", "vCentre_VRF", "airdensity"]);
    ctx.children(node, &[]);
    let drag = ctx.req_f32(node, "dragarea", Range::NonNegative);
    let lift = ctx.opt_f32(node, "liftarea", Range::Any).or(0.0);
    let centre = ctx.opt_vec3(node, "vCentre_VRF", Range::Any).or([0.0; 3]);
    let density = ctx
        .opt_f32(node, "airdensity", Range::Positive)
        .or(defaults::AIR_DENSITY);
    AeroBlueprint {
        drag_area: drag.unwrap_or(0.0),
        lift_area: lift.unwrap_or(0.0),
        centre: centre.unwrap_or([0.0; 3]),
        air_density: density.unwrap_or(0.0),
    }
}

fn collider_of(
    ctx: &mut Ctx,
    node: Option<Node>,
    suspensions: &[PrismaticBlueprint],
) -> ColliderBlueprint {
    let widest = |i: usize| {
        suspensions
            .iter()
            .map(|p| p.joint_mount[i].abs())
            .fold(0.0_f32, f32::max)
    };
    let default_half = [widest(0) + 0.1, widest(1) + 0.6, 0.35];
    let default_offset = [0.0, 0.0, 0.15];
    let Some(node) = node else {
        return ColliderBlueprint {
            half_extents: default_half,
            offset: default_offset,
            hull: None,
            friction: defaults::COLLIDER_FRICTION,
            restitution: defaults::COLLIDER_RESTITUTION,
        };
    };
    ctx.check_attributes(
        node,
        &[
            "halfextents",
            "points",
            "vOffset_VRF",
            "friction",
            "restitution",
        ],
    );
    ctx.children(node, &[]);
    let friction = ctx
        .opt_f32(node, "friction", Range::NonNegative)
        .or(defaults::COLLIDER_FRICTION);
    let restitution = ctx
        .opt_f32(node, "restitution", Range::Within(0.0, 1.0))
        .or(defaults::COLLIDER_RESTITUTION);
    let (half_extents, offset, hull) = match node.attribute_node("points") {
        Some(points) => {
            // The points are VRF positions: a box size or a shift would mean nothing.
            for name in ["halfextents", "vOffset_VRF"] {
                if let Some(attr) = node.attribute_node(name) {
                    ctx.error_at(
                        Ctx::at_value(&attr),
                        format!(
                            "<Collider> has `points` (a convex hull in the VRF), so `{name}` \
                             must be left out"
                        ),
                    );
                }
            }
            match hull_points(ctx, &points) {
                Some(hull) => {
                    let (lo, hi) =
                        hull.iter()
                            .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
                                (
                                    std::array::from_fn(|i| lo[i].min(p[i])),
                                    std::array::from_fn(|i| hi[i].max(p[i])),
                                )
                            });
                    (
                        std::array::from_fn(|i| (hi[i] - lo[i]) / 2.0),
                        std::array::from_fn(|i| (hi[i] + lo[i]) / 2.0),
                        Some(hull),
                    )
                }
                None => (default_half, default_offset, None),
            }
        }
        None => {
            let half = ctx.req_vec3(node, "halfextents", Range::Positive);
            let offset = ctx
                .opt_vec3(node, "vOffset_VRF", Range::Any)
                .or(default_offset);
            (
                half.unwrap_or(default_half),
                offset.unwrap_or(default_offset),
                None,
            )
        }
    };
    ColliderBlueprint {
        half_extents,
        offset,
        hull,
        friction: friction.unwrap_or(0.0),
        restitution: restitution.unwrap_or(0.0),
    }
}

/// `points="x y z, x y z, ..."` of a `<Collider>`: at least 4 finite points, comma
/// separated, that span a volume (not all in one plane, within
/// [`defaults::HULL_MIN_THICKNESS`]).
fn hull_points(ctx: &mut Ctx, attr: &roxmltree::Attribute) -> Option<Vec<Vrf>> {
    let value = attr.value();
    let mut points = Vec::new();
    let mut ok = true;
    let mut start = 0;
    for group in value.split(',') {
        let at = start;
        start += group.len() + 1;
        let toks = tokens(group);
        if toks.len() != 3 {
            ctx.error_at(
                ctx.at_value_offset(attr, at + toks.first().map_or(0, |t| t.0)),
                format!(
                    "`points` of <Collider>: a point is 3 numbers `x y z`, found {} in `{}` \
                     (points are separated by commas)",
                    toks.len(),
                    shown(group)
                ),
            );
            ok = false;
            continue;
        }
        let mut p = [0.0; 3];
        for (slot, (offset, tok)) in p.iter_mut().zip(toks) {
            match parse_number(tok) {
                Ok(v) => *slot = v,
                Err(why) => {
                    ctx.error_at(
                        ctx.at_value_offset(attr, at + offset),
                        format!("`points` of <Collider>: {why}"),
                    );
                    ok = false;
                }
            }
        }
        points.push(p);
    }
    if !ok {
        return None;
    }
    if points.len() < 4 {
        ctx.error_at(
            Ctx::at_value(attr),
            format!(
                "`points` of <Collider> needs at least 4 points for a convex hull, found {}",
                points.len()
            ),
        );
        return None;
    }
    let thickness = hull_thickness(&points);
    if thickness < defaults::HULL_MIN_THICKNESS as f64 {
        ctx.error_at(
            Ctx::at_value(attr),
            format!(
                "`points` of <Collider> lie in one plane (they span {thickness:.4} m out of \
                 it); a convex hull needs points that enclose a volume"
            ),
        );
        return None;
    }
    Some(points)
}

/// How far the points reach out of the plane through the widest triangle they make
/// (found greedily: farthest point, then farthest from that line, then from that plane), m.
fn hull_thickness(points: &[Vrf]) -> f64 {
    use glam::DVec3;
    let p: Vec<DVec3> = points
        .iter()
        .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    let farthest = |f: &dyn Fn(DVec3) -> f64| p.iter().copied().map(f).fold(0.0, f64::max);
    let pick = |f: &dyn Fn(DVec3) -> f64| {
        p.iter()
            .copied()
            .max_by(|a, b| f(*a).total_cmp(&f(*b)))
            .unwrap_or(DVec3::ZERO)
    };
    let a = p[0];
    let b = pick(&|q| q.distance(a));
    let line = (b - a).normalize_or_zero();
    let off_line = |q: DVec3| (q - a).reject_from_normalized(line).length();
    let c = pick(&off_line);
    let normal = (b - a).cross(c - a).normalize_or_zero();
    if normal == DVec3::ZERO {
        return 0.0;
    }
    farthest(&|q| (q - a).dot(normal).abs())
}

fn suspension(ctx: &mut Ctx, node: Node) -> Vec<PrismaticBlueprint> {
    ctx.check_attributes(node, &[]);
    let kids = ctx.children(node, &["Prismatic"]);
    if kids.is_empty() {
        ctx.error_at(
            Ctx::at_node(node),
            "<Suspension> has no <Prismatic>; a car needs at least one wheel mount",
        );
        return Vec::new();
    }
    let mut out: Vec<PrismaticBlueprint> = Vec::with_capacity(kids.len());
    let mut drives_known = true;
    for (i, kid) in kids.iter().enumerate() {
        let (prismatic, drive) = prismatic(ctx, *kid);
        drives_known &= drive.is_some();
        if !prismatic.name.is_empty()
            && let Some(j) = out.iter().position(|p| p.name == prismatic.name)
        {
            let line = ctx.line_of(kids[j]);
            ctx.error_at(
                Ctx::at_attr_or_node(kids[i], "name"),
                format!(
                    "a second <Prismatic name=\"{}\"> (the first is on line {line}); mount \
                     names must be unique",
                    shown(&prismatic.name)
                ),
            );
        }
        out.push(prismatic);
    }
    if drives_known && out.iter().all(|p| p.drive <= 0.0) {
        ctx.error_at(
            Ctx::at_node(node),
            "no wheel is driven: every <Prismatic> has Drive=\"0\"; give at least one Drive > 0",
        );
    }
    out
}

fn sub(a: Vrf, b: Vrf) -> Vrf {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: Vrf, b: Vrf) -> Vrf {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: Vrf, b: Vrf) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The lever of the wheel at rest about the roll axis:
/// `roll_axis · ((C - roll_point) × joint_axis)`, `C = joint_mount + spring_length · joint_axis`.
pub(crate) fn roll_lever(p: &PrismaticBlueprint) -> f32 {
    let a = p.joint_axis;
    let c = [
        p.joint_mount[0] + p.spring_length * a[0],
        p.joint_mount[1] + p.spring_length * a[1],
        p.joint_mount[2] + p.spring_length * a[2],
    ];
    dot(p.roll_axis, cross(sub(c, p.roll_point), a))
}

/// One `<Prismatic>`, and its `Drive` (`None` when wrong).
fn prismatic(ctx: &mut Ctx, node: Node) -> (PrismaticBlueprint, Option<f32>) {
    ctx.check_attributes(node, PRISMATIC_ATTRS);
    ctx.children(node, &[]);
    let name = ctx.req_str(node, "name");
    if name.is_some_and(|n| n.is_empty()) {
        ctx.error_at(
            Ctx::at_attr_or_node(node, "name"),
            "`name` of <Prismatic> must not be empty: assemblies mount wheels by it",
        );
    }
    let mount = ctx.req_vec3(node, "vJointMount_VRF", Range::Any);
    let axis = ctx.req_axis(node, "vJointAxis_VRF");
    let roll_point = ctx.req_vec3(node, "vRollPoint_VRF", Range::Any);
    let roll_axis = ctx.req_axis(node, "vRollAxis_VRF");
    let default_rotation = ctx.req_f32(node, "DefaultRotation", Range::Any);
    let max_steer = ctx.req_f32(node, "MaxSteeringRotation", Range::Within(0.0, 1.2));
    let unit = Range::Within(0.0, 1.0);
    let drive = ctx.req_f32(node, "Drive", unit);
    let brake = ctx.req_f32(node, "Brake", unit);
    let hand_brake = ctx.req_f32(node, "HandBrake", unit);
    let brake_torque = ctx.req_f32(node, "BrakeTorque", Range::NonNegative);
    let inertia = ctx.req_f32(node, "Inertia", Range::Positive);
    let mass = ctx.req_f32(node, "Mass", Range::Positive);
    let spring_length = ctx.req_f32(node, "SpringLength", Range::Positive);
    let stiffness = ctx.req_f32(node, "SpringStiffness", Range::Positive);
    let bump = ctx.req_f32(node, "DampingBump", Range::NonNegative);
    let rebound = ctx.req_f32(node, "DampingRebound", Range::NonNegative);
    let min_got = ctx.opt_f32(node, "MinLength", Range::NonNegative);
    let min_explicit = min_got.is_present();
    let min_length = min_got.or_else(|| spring_length.map(|l| defaults::MIN_LENGTH_FRACTION * l));
    let max_got = ctx.opt_f32(node, "MaxLength", Range::Positive);
    let max_explicit = max_got.is_present();
    let max_length = max_got.or_else(|| spring_length);
    if let (Some(lo), Some(hi)) = (min_length, max_length)
        && lo >= hi
    {
        let at = if min_explicit || !max_explicit {
            "MinLength"
        } else {
            "MaxLength"
        };
        let note = |explicit: bool| if explicit { "" } else { ", the default" };
        ctx.error_at(
            Ctx::at_attr_or_node(node, at),
            format!(
                "`MinLength` of <Prismatic> ({lo} m{}) must be below `MaxLength` ({hi} m{})",
                note(min_explicit),
                note(max_explicit)
            ),
        );
    }
    let toe = ctx.opt_f32(node, "Toe", Range::Any).or(0.0);

    let p = PrismaticBlueprint {
        name: name.unwrap_or("").to_string(),
        joint_mount: mount.unwrap_or([0.0; 3]),
        joint_axis: axis.unwrap_or([0.0, 0.0, -1.0]),
        roll_point: roll_point.unwrap_or([0.0; 3]),
        roll_axis: roll_axis.unwrap_or([0.0, 1.0, 0.0]),
        default_rotation: default_rotation.unwrap_or(0.0),
        max_steering_rotation: max_steer.unwrap_or(0.0),
        drive: drive.unwrap_or(0.0),
        brake: brake.unwrap_or(0.0),
        hand_brake: hand_brake.unwrap_or(0.0),
        brake_torque: brake_torque.unwrap_or(0.0),
        inertia: inertia.unwrap_or(0.0),
        mass: mass.unwrap_or(0.0),
        spring_length: spring_length.unwrap_or(0.0),
        spring_stiffness: stiffness.unwrap_or(0.0),
        damping_bump: bump.unwrap_or(0.0),
        damping_rebound: rebound.unwrap_or(0.0),
        min_length: min_length.unwrap_or(0.0),
        max_length: max_length.unwrap_or(0.0),
        toe: toe.unwrap_or(0.0),
    };
    if mount.is_some()
        && axis.is_some()
        && roll_point.is_some()
        && roll_axis.is_some()
        && spring_length.is_some()
    {
        let lever = roll_lever(&p);
        if lever.is_nan() || lever.abs() < MIN_ROLL_LEVER {
            ctx.error_at(
                Ctx::at_attr_or_node(node, "vRollPoint_VRF"),
                format!(
                    "the roll axis passes (nearly) through the wheel of <Prismatic name=\"{}\">: \
                     the wheel's lever about it is {lever:.3} m, below {MIN_ROLL_LEVER} m; \
                     move `vRollPoint_VRF` or turn `vRollAxis_VRF` away from the wheel",
                    shown(&p.name)
                ),
            );
        }
    }
    (p, drive)
}
