//! Builds tracks from small source files (`assets/tracks/src/*.json`): a closed centreline
//! through control points, each with its width, elevation and banking, becomes an asphalt
//! ribbon with kerbs in the corners, grass run-off and walls; or a flat proving-ground pad
//! with painted markings, framed by the same run-off and wall. Outside every wall lies a
//! grass apron, so a car that gets over one lands on ground. `cargo xtask tracks` writes
//! the results to `assets/tracks/`.
//!
//! The output depends only on the source: the same file gives the same bytes (all
//! transcendental functions come from `libm`, not the platform's C library).

use crate::track::{StartSlot, SurfaceKind, SurfaceMesh, Track};
use glam::{DVec2, DVec3};
use serde::Deserialize;

/// The narrowest apron laid where a corner leaves no room, m (keeps its triangles sound).
const MIN_APRON: f64 = 2.0;

/// A track source file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSource {
    pub name: String,
    /// A circuit (closed centreline) or a proving-ground pad.
    #[serde(default)]
    pub pad: Option<Pad>,
    /// Centreline control points, driven in this order and closed back to the first.
    #[serde(default)]
    pub points: Vec<ControlPoint>,
    /// Spacing of the generated centreline samples, m.
    #[serde(default = "default_step")]
    pub step: f64,
    /// Start slots (in a staggered two-wide grid behind the line).
    #[serde(default = "default_grid")]
    pub grid: u32,
    /// Width of the grass run-off each side, beyond the kerb where one is laid (round a
    /// pad: all round it), m.
    #[serde(default = "default_runoff")]
    pub runoff: f64,
    /// Height of the walls beyond the run-off, m. 0 lays none: then nothing stops a car at
    /// the apron's outer edge, and the race rules have to catch it falling off the world.
    #[serde(default = "default_wall")]
    pub wall: f64,
    /// Thickness of the walls, m: a closed prism (inner face, top, outer face), so the
    /// chassis meets a solid and not a single sheet it can slip through. Default 0.5.
    #[serde(default = "default_wall_thickness")]
    pub wall_thickness: f64,
    /// Width of the level grass laid outside each wall (or outside the run-off where there
    /// is no wall), m, so that a car that does get over lands on ground instead of falling
    /// forever. Narrowed on the inside of tight corners so it never folds over itself.
    /// Default 30.
    #[serde(default = "default_apron")]
    pub apron: f64,
    /// Kerbs are laid where the centreline's curvature exceeds this, 1/m.
    #[serde(default = "default_kerb_curvature")]
    pub kerb_curvature: f64,
    /// Kerb width, m.
    #[serde(default = "default_kerb_width")]
    pub kerb_width: f64,
    /// Lines painted on a circuit's road (none when left out).
    #[serde(default)]
    pub markings: Option<Markings>,
    /// Lay-bys: the road widened on its right (in the direction of travel) for a stretch.
    #[serde(default)]
    pub laybys: Vec<Layby>,
    /// What stands round the track (none when left out).
    #[serde(default)]
    pub scenery: Option<super::scenery::SceneryParams>,
}

/// A lay-by: asphalt beside the road's right edge where a car can stop off the lane.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layby {
    /// Where it begins, m along the centreline from its first point.
    pub at_m: f64,
    /// Its length at full width, m (it widens and narrows over [`LAYBY_TAPER`] each end).
    pub length_m: f64,
    /// How much wider the road is there, m.
    pub width_m: f64,
}

/// A lay-by widens and narrows over this distance each end, m.
pub const LAYBY_TAPER: f64 = 20.0;

/// A two-lane road's markings: a dashed centre line and a solid line at each lane's outer
/// edge.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Markings {
    /// Width of a lane, m: the edge lines begin this far either side of the centreline
    /// (raising it moves them out; where the road is narrower than two lanes and their
    /// lines there are none).
    pub lane_width: f64,
    /// Width of a painted line, m. Default 0.12.
    #[serde(default = "default_line_width")]
    pub line_width: f64,
    /// The centre line is painted along one centreline step in this many (raising it
    /// lengthens the gaps). Default 3: 8 m lines and 16 m gaps at an 8 m step.
    #[serde(default = "default_dash_every")]
    pub dash_every: usize,
}

fn default_line_width() -> f64 {
    0.12
}
fn default_dash_every() -> usize {
    3
}

/// One centreline control point.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlPoint {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub z: f64,
    /// Road width, m.
    #[serde(default = "default_width")]
    pub width: f64,
    /// Banking, degrees; positive raises the right-hand edge (for left-hand corners).
    #[serde(default)]
    pub bank: f64,
}

/// A flat proving ground.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pad {
    /// Edge of the square pad, m.
    pub size: f64,
    /// Radius of the painted skidpad circle (also the drive line), m.
    pub circle_radius: f64,
    /// Width of the car the ISO 3888-2 double lane change is marked for, m.
    pub car_width: f64,
}

fn default_step() -> f64 {
    4.0
}
fn default_grid() -> u32 {
    16
}
fn default_runoff() -> f64 {
    12.0
}
fn default_wall() -> f64 {
    1.2
}
fn default_wall_thickness() -> f64 {
    0.5
}
fn default_apron() -> f64 {
    30.0
}
fn default_kerb_curvature() -> f64 {
    1.0 / 250.0
}
fn default_kerb_width() -> f64 {
    1.2
}
fn default_width() -> f64 {
    12.0
}

/// Parses a source file's JSON.
pub fn parse(file: &str, text: &str) -> Result<TrackSource, String> {
    let src: TrackSource = serde_json::from_str(text)
        .map_err(|e| format!("{file}:{}:{}: error: {e}", e.line(), e.column()))?;
    if src.pad.is_none() && src.points.len() < 3 {
        return Err(format!(
            "{file}: error: a circuit needs at least 3 control points"
        ));
    }
    if src.step.is_nan() || src.step <= 0.1 {
        return Err(format!("{file}: error: step must be above 0.1 m"));
    }
    Ok(src)
}

/// Builds the track a source describes.
pub fn build(src: &TrackSource) -> Track {
    match src.pad {
        Some(pad) => build_pad(src, pad),
        None => build_circuit(src),
    }
}

/// The scenery the source asks for round `track` (built from it by [`build`]).
pub fn scenery(src: &TrackSource, track: &Track) -> super::scenery::Scenery {
    src.scenery
        .map(|params| super::scenery::build(src, track, &params))
        .unwrap_or_default()
}

/// A centreline sample.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sample {
    pub centre: DVec3,
    /// Unit horizontal direction of travel.
    pub dir: DVec2,
    pub width: f64,
    /// Banking, degrees.
    pub bank: f64,
    /// Signed, 1/m (positive turning left).
    pub curvature: f64,
}

/// Catmull-Rom through the control points (closed), resampled every `step` metres.
fn centreline(points: &[ControlPoint], step: f64) -> Vec<Sample> {
    let n = points.len();
    let p = |i: usize| points[i % n];
    let mut dense: Vec<(DVec3, f64, f64)> = Vec::new();
    const SUB: usize = 32;
    for i in 0..n {
        let (a, b, c, d) = (p(i + n - 1), p(i), p(i + 1), p(i + 2));
        for k in 0..SUB {
            let t = k as f64 / SUB as f64;
            let cr = |a: f64, b: f64, c: f64, d: f64| {
                0.5 * ((2.0 * b)
                    + (-a + c) * t
                    + (2.0 * a - 5.0 * b + 4.0 * c - d) * t * t
                    + (-a + 3.0 * b - 3.0 * c + d) * t * t * t)
            };
            let pos = DVec3::new(
                cr(a.x, b.x, c.x, d.x),
                cr(a.y, b.y, c.y, d.y),
                cr(a.z, b.z, c.z, d.z),
            );
            dense.push((
                pos,
                b.width + (c.width - b.width) * t,
                b.bank + (c.bank - b.bank) * t,
            ));
        }
    }
    // Arc-length resampling.
    let mut out = Vec::new();
    let total: f64 = (0..dense.len())
        .map(|i| dense[i].0.distance(dense[(i + 1) % dense.len()].0))
        .sum();
    let count = (total / step).round().max(3.0) as usize;
    let spacing = total / count as f64;
    let (mut i, mut along) = (0usize, 0.0f64);
    for k in 0..count {
        let target = k as f64 * spacing;
        loop {
            let seg = dense[i % dense.len()]
                .0
                .distance(dense[(i + 1) % dense.len()].0);
            if along + seg >= target || i > dense.len() * 2 {
                let (a, b) = (dense[i % dense.len()], dense[(i + 1) % dense.len()]);
                let f = if seg > 0.0 {
                    (target - along) / seg
                } else {
                    0.0
                };
                out.push(Sample {
                    centre: a.0.lerp(b.0, f),
                    dir: DVec2::ZERO,
                    width: a.1 + (b.1 - a.1) * f,
                    bank: a.2 + (b.2 - a.2) * f,
                    curvature: 0.0,
                });
                break;
            }
            along += seg;
            i += 1;
        }
    }
    let m = out.len();
    for k in 0..m {
        let (prev, next) = (out[(k + m - 1) % m].centre, out[(k + 1) % m].centre);
        out[k].dir = (next - prev).truncate().normalize();
    }
    for k in 0..m {
        let (d0, d1) = (out[(k + m - 1) % m].dir, out[(k + 1) % m].dir);
        let turn = libm::atan2(d0.perp_dot(d1), d0.dot(d1));
        out[k].curvature = turn / (2.0 * spacing);
    }
    out
}

/// Collects triangles per surface.
#[derive(Default)]
struct Meshes {
    meshes: Vec<SurfaceMesh>,
}

impl Meshes {
    fn quad(&mut self, surface: SurfaceKind, q: [DVec3; 4]) {
        let mesh = crate::track::surface_mesh(&mut self.meshes, surface);
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(q);
        // Counter-clockwise seen from above for a quad given as a0, a1, b1, b0.
        mesh.triangles.push([base, base + 1, base + 2]);
        mesh.triangles.push([base, base + 2, base + 3]);
    }

    fn finish(mut self) -> Vec<SurfaceMesh> {
        self.meshes.sort_by_key(|m| m.surface);
        self.meshes
    }
}

/// A circuit's centreline samples and the rules that lay its cross-section at each: shared
/// by the track and the scenery round it.
pub(super) struct Layout<'a> {
    pub src: &'a TrackSource,
    pub samples: Vec<Sample>,
}

impl<'a> Layout<'a> {
    pub fn new(src: &'a TrackSource) -> Layout<'a> {
        Layout {
            src,
            samples: centreline(&src.points, src.step),
        }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn sample(&self, k: usize) -> Sample {
        self.samples[k % self.samples.len()]
    }

    /// Lateral offset `s` (positive left) at sample k to a world point on the banked
    /// cross-section, `lift` above it.
    pub fn at(&self, k: usize, s: f64, lift: f64) -> DVec3 {
        let smp = self.sample(k);
        let left = DVec2::new(-smp.dir.y, smp.dir.x);
        let p = smp.centre.truncate() + left * s;
        DVec3::new(
            p.x,
            p.y,
            smp.centre.z - s * libm::tan(smp.bank.to_radians()) + lift,
        )
    }

    /// Kerbs on the step from sample k to the next, where the line curves hard at either end.
    pub fn kerbed(&self, k: usize) -> bool {
        let m = self.len();
        self.samples[k % m].curvature.abs() > self.src.kerb_curvature
            || self.samples[(k + 1) % m].curvature.abs() > self.src.kerb_curvature
    }

    /// The run-off's outer edge at sample k, whose road half-width is `w`.
    pub fn edge(&self, k: usize, w: f64) -> f64 {
        let m = self.len();
        let kw = if self.kerbed(k + m - 1) || self.kerbed(k) {
            self.src.kerb_width
        } else {
            0.0
        };
        w + kw + self.src.runoff
    }

    /// How much wider than its half-width the road is on its right at sample k (lay-bys).
    pub fn right_extra(&self, k: usize) -> f64 {
        let d = (k % self.len()) as f64 * self.src.step;
        self.src
            .laybys
            .iter()
            .map(|l| {
                let up = ((d - l.at_m) / LAYBY_TAPER + 1.0).clamp(0.0, 1.0);
                let down = ((l.at_m + l.length_m - d) / LAYBY_TAPER + 1.0).clamp(0.0, 1.0);
                l.width_m * up.min(down)
            })
            .fold(0.0, f64::max)
    }

    /// The road's half-width on `side` (1 left, -1 right) at sample k, lay-bys included.
    pub fn half_width(&self, k: usize, side: f64) -> f64 {
        let w = self.sample(k).width / 2.0;
        if side < 0.0 {
            w + self.right_extra(k)
        } else {
            w
        }
    }

    /// Where the apron begins on `side` at sample k (the wall's outer face, or the
    /// run-off's edge where there is no wall), m from the centreline.
    pub fn foot(&self, k: usize, side: f64) -> f64 {
        let edge = self.edge(k, self.half_width(k, side));
        if self.src.wall > 0.0 {
            edge + self.src.wall_thickness
        } else {
            edge
        }
    }

    /// The apron's width on `side` at sample k from `from` m out: on the inside of a
    /// corner no wider than reaches 90 % of the way to its centre, so it never folds.
    pub fn apron_width(&self, k: usize, side: f64, from: f64) -> f64 {
        let c = self.sample(k).curvature * side;
        let room = if c > 0.0 {
            0.9 / c - from
        } else {
            f64::INFINITY
        };
        self.src.apron.min(room).max(MIN_APRON)
    }
}

fn build_circuit(src: &TrackSource) -> Track {
    let layout = Layout::new(src);
    let samples = &layout.samples;
    let m = samples.len();
    let at = |k: usize, s: f64, lift: f64| layout.at(k, s, lift);
    let kerbed = |k: usize| layout.kerbed(k);
    let edge = |k: usize, w: f64| layout.edge(k, w);
    let right_extra = |k: usize| layout.right_extra(k);
    let mut out = Meshes::default();
    for k in 0..m {
        let (a, b) = (k, k + 1);
        let (wa, wb) = (samples[a].width / 2.0, samples[b % m].width / 2.0);
        // The road's right edge, lay-bys included.
        let (ra, rb) = (wa + right_extra(a), wb + right_extra(b));
        out.quad(
            SurfaceKind::Asphalt,
            [
                at(a, -ra, 0.0),
                at(b, -rb, 0.0),
                at(b, wb, 0.0),
                at(a, wa, 0.0),
            ],
        );
        if let Some(mk) = src.markings {
            // 3 mm over the road (and never collided with: see `SurfaceKind::Paint`).
            let paint = |out: &mut Meshes, s0: f64, s1: f64| {
                out.quad(
                    SurfaceKind::Paint,
                    [
                        at(a, s0, 0.003),
                        at(b, s0, 0.003),
                        at(b, s1, 0.003),
                        at(a, s1, 0.003),
                    ],
                );
            };
            let (lane, line) = (mk.lane_width, mk.line_width);
            if lane + line <= wa.min(wb) {
                paint(&mut out, lane, lane + line);
                paint(&mut out, -lane - line, -lane);
            }
            if k % mk.dash_every.max(1) == 0 {
                paint(&mut out, -line / 2.0, line / 2.0);
            }
        }
        let kerb = kerbed(k);
        let kw = if kerb { src.kerb_width } else { 0.0 };
        for side in [-1.0, 1.0] {
            let (wa, wb) = if side < 0.0 { (ra, rb) } else { (wa, wb) };
            // Each strip runs outward from the road edge; order the quad so it faces up.
            let strip =
                |out: &mut Meshes, surface, from_a: f64, to_a: f64, from_b: f64, to_b: f64| {
                    let q = [
                        at(a, side * from_a, 0.0),
                        at(b, side * from_b, 0.0),
                        at(b, side * to_b, 0.0),
                        at(a, side * to_a, 0.0),
                    ];
                    out.quad(
                        surface,
                        if side > 0.0 {
                            q
                        } else {
                            [q[0], q[3], q[2], q[1]]
                        },
                    );
                };
            if kerb {
                strip(&mut out, SurfaceKind::Kerb, wa, wa + kw, wb, wb + kw);
            }
            // The run-off's outer edge, and the wall on it, lie one kerb farther out at
            // every sample next to a kerb: the first and last step of a kerbed stretch
            // taper them in and out. Pushed out per step, the wall jogged where a kerb
            // began or ended, leaving a slit between its two pieces.
            let (ga, gb) = (wa + kw, wb + kw);
            let (oa, ob) = (edge(a, wa), edge(b, wb));
            strip(&mut out, SurfaceKind::Grass, ga, oa, gb, ob);
            // The foot of the apron: the wall's outer face, or the run-off's edge.
            let (mut fa, mut fb) = (oa, ob);
            let (mut qa, mut qb) = (at(a, side * oa, 0.0), at(b, side * ob, 0.0));
            if src.wall > 0.0 {
                let t = src.wall_thickness;
                let (pa, pb) = (qa, qb);
                (qa, qb) = (at(a, side * (oa + t), 0.0), at(b, side * (ob + t), 0.0));
                (fa, fb) = (oa + t, ob + t);
                // The top is level across the wall, at its height above the inner foot.
                let top = |p: DVec3, q: DVec3| DVec3::new(q.x, q.y, p.z + src.wall);
                let (ta, tb) = (pa + DVec3::Z * src.wall, pb + DVec3::Z * src.wall);
                let (ua, ub) = (top(pa, qa), top(pb, qb));
                // Each face listed so that it faces out of the wall (the left wall's
                // inner face looks right, toward the road): flip them for the right wall.
                let faces = [[pa, pb, tb, ta], [ta, tb, ub, ua], [ua, ub, qb, qa]];
                for q in faces {
                    out.quad(
                        SurfaceKind::Wall,
                        if side > 0.0 {
                            q
                        } else {
                            [q[0], q[3], q[2], q[1]]
                        },
                    );
                }
            }
            if src.apron > 0.0 {
                // Level, at the foot of the wall (or the run-off's edge); on the inside of a
                // corner no wider than reaches 90 % of the way to its centre, so it never
                // folds.
                let width = |k: usize, from: f64| layout.apron_width(k, side, from);
                let level = |k: usize, s: f64, z: f64| {
                    let p = at(k, side * s, 0.0);
                    DVec3::new(p.x, p.y, z)
                };
                let q = [
                    qa,
                    qb,
                    level(b, fb + width(b, fb), qb.z),
                    level(a, fa + width(a, fa), qa.z),
                ];
                out.quad(
                    SurfaceKind::Grass,
                    if side > 0.0 {
                        q
                    } else {
                        [q[0], q[3], q[2], q[1]]
                    },
                );
            }
        }
    }
    // The start line is at sample 0; the drive line's first knot lies just after it.
    let drive_line = (1..=m).map(|k| samples[k % m].centre).collect();
    let start_slots = (0..src.grid)
        .map(|n| {
            let back = 8.0 + 8.0 * (n / 2) as f64 + if n % 2 == 1 { 4.0 } else { 0.0 };
            let k = (m - ((back / src.step).round() as usize % m)) % m;
            let side = if n % 2 == 0 { 0.25 } else { -0.25 } * samples[k].width;
            let dir = samples[k].dir;
            StartSlot {
                position: at(k, side, 0.0),
                heading: libm::atan2(-dir.x, dir.y) as f32,
            }
        })
        .collect();
    Track {
        drive_line,
        drive_line_closed: true,
        start_slots,
        has_sky: true,
        meshes: out.finish(),
    }
}

/// Round the square pad of half-edge `half` (its edges cut into `cells`): the circuit's
/// grass run-off, wall and apron, so a car driven off the pad meets a wall instead of the
/// edge of the world. Each band is a square frame, mitred at the corners, cut as the pad's
/// edge is so the run-off meets the pad's vertices.
fn pad_frame(out: &mut Meshes, src: &TrackSource, half: f64, cells: usize) {
    // The pad's corners walked clockwise seen from above, so the frame lies to the left of
    // each side (the circuit's left-hand strips and wall, unflipped).
    let corners = [
        DVec2::new(-1.0, 1.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(1.0, -1.0),
        DVec2::new(-1.0, -1.0),
    ];
    // Point k of side `side`'s cut, `beyond` metres outside the pad's edge, `z` high.
    let at = |side: usize, k: usize, beyond: f64, z: f64| {
        let (a, b) = (corners[side], corners[(side + 1) % 4]);
        let p = a.lerp(b, k as f64 / cells as f64) * (half + beyond);
        DVec3::new(p.x, p.y, z)
    };
    let band = |out: &mut Meshes, surface, from: f64, to: f64| {
        for side in 0..4 {
            for k in 0..cells {
                out.quad(
                    surface,
                    [
                        at(side, k, from, 0.0),
                        at(side, k + 1, from, 0.0),
                        at(side, k + 1, to, 0.0),
                        at(side, k, to, 0.0),
                    ],
                );
            }
        }
    };
    band(out, SurfaceKind::Grass, 0.0, src.runoff);
    let mut foot = src.runoff;
    if src.wall > 0.0 {
        let (inner, outer, h) = (src.runoff, src.runoff + src.wall_thickness, src.wall);
        for side in 0..4 {
            for k in 0..cells {
                let (pa, pb) = (at(side, k, inner, 0.0), at(side, k + 1, inner, 0.0));
                let (ta, tb) = (at(side, k, inner, h), at(side, k + 1, inner, h));
                let (ua, ub) = (at(side, k, outer, h), at(side, k + 1, outer, h));
                let (qa, qb) = (at(side, k, outer, 0.0), at(side, k + 1, outer, 0.0));
                for q in [[pa, pb, tb, ta], [ta, tb, ub, ua], [ua, ub, qb, qa]] {
                    out.quad(SurfaceKind::Wall, q);
                }
            }
        }
        foot = outer;
    }
    if src.apron > 0.0 {
        band(out, SurfaceKind::Grass, foot, foot + src.apron);
    }
}

fn build_pad(src: &TrackSource, pad: Pad) -> Track {
    let mut out = Meshes::default();
    let half = pad.size / 2.0;
    let cells = (pad.size / 20.0).ceil() as usize;
    let cell = pad.size / cells as f64;
    for j in 0..cells {
        for i in 0..cells {
            let (x0, y0) = (-half + i as f64 * cell, -half + j as f64 * cell);
            let p = |x: f64, y: f64| DVec3::new(x, y, 0.0);
            out.quad(
                SurfaceKind::Asphalt,
                [
                    p(x0, y0),
                    p(x0 + cell, y0),
                    p(x0 + cell, y0 + cell),
                    p(x0, y0 + cell),
                ],
            );
        }
    }
    // Paint 2 mm proud of the pad: a 15 cm line, still asphalt to the tyres.
    let paint = |out: &mut Meshes, a: DVec2, b: DVec2| {
        let n = (b - a).normalize().perp() * 0.075;
        let p = |v: DVec2| DVec3::new(v.x, v.y, 0.002);
        out.quad(
            SurfaceKind::Asphalt,
            [p(a - n), p(b - n), p(b + n), p(a + n)],
        );
    };
    let r = pad.circle_radius;
    let centre = DVec2::new(0.0, half / 2.0);
    let ring: Vec<DVec2> = (0..96)
        .map(|k| centre + DVec2::from_angle(k as f64 / 96.0 * std::f64::consts::TAU) * r)
        .collect();
    for k in 0..ring.len() {
        paint(&mut out, ring[k], ring[(k + 1) % ring.len()]);
    }
    // ISO 3888-2 double lane change for a car b wide, driven north along x = 0 from
    // y = -half/2: entry lane 12 m long, 1.1·b + 0.25 wide; 13.5 m gap; side lane 11 m long,
    // b + 1 wide, shifted left by the entry lane's width plus 1 m; 12.5 m gap; exit lane
    // 12 m long, 1.3·b + 0.25 wide.
    let b = pad.car_width;
    let y0 = -half / 2.0;
    let lanes = [
        (0.0, 12.0, 1.1 * b + 0.25, 0.0),
        (25.5, 11.0, b + 1.0, 1.1 * b + 0.25 + 1.0),
        (49.0, 12.0, 1.3 * b + 0.25, 0.0),
    ];
    for (start, length, width, shift) in lanes {
        for edge in [-0.5, 0.5] {
            let x = -shift + edge * width;
            paint(
                &mut out,
                DVec2::new(x, y0 + start),
                DVec2::new(x, y0 + start + length),
            );
        }
    }
    pad_frame(&mut out, src, half, cells);
    let drive_line = ring.iter().map(|v| DVec3::new(v.x, v.y, 0.0)).collect();
    let start_slots = (0..src.grid)
        .map(|n| {
            let (row, col) = (n / 4, n % 4);
            StartSlot {
                position: DVec3::new(
                    -30.0 + col as f64 * 20.0,
                    -half + 20.0 + row as f64 * 10.0,
                    0.0,
                ),
                heading: 0.0,
            }
        })
        .collect();
    Track {
        drive_line,
        drive_line_closed: true,
        start_slots,
        has_sky: true,
        meshes: out.finish(),
    }
}
