//! What the generator sets round a track beyond its walls, never collided with: terrain
//! that rises from the aprons to hills on the horizon, trees, grandstands and a pit
//! building by the start, a start gantry, the start line and grid boxes, marshal posts,
//! distance boards before the corners, tyre walls round their outside and a steel rail
//! along the rest of the walls.
//!
//! The writer ([`super::glb`]) stores it in the track's `.glb` under nodes named
//! `Scenery…`, which the simulation skips: the trees and tyre stacks instanced
//! (`EXT_mesh_gpu_instancing`), each with a coarser level of detail (`MSFT_lod`). Like
//! the track, it depends only on the source: a seeded hash places everything.

use super::generate::{Layout, Pad, TrackSource};
use crate::track::Track;
use glam::{DVec2, DVec3};
use serde::Deserialize;

/// The scenery a source asks for (`"scenery": { ... }`; none when left out).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneryParams {
    /// How far the terrain reaches beyond the track's bounds, m. Raising it pushes the
    /// horizon's hills farther out (and adds triangles).
    pub terrain_margin: f64,
    /// Edge of a terrain cell, m. Raising it lays fewer triangles and coarser hills.
    pub terrain_cell: f64,
    /// Height of the hills at the terrain's edge, m.
    pub hill_height: f64,
    /// How many trees, at most.
    pub trees: u32,
    /// Farthest a tree stands beyond the apron's edge, m.
    pub tree_reach: f64,
    /// Grandstands, a pit building and a start gantry by the start line (circuits), and
    /// the start line and grid boxes painted on the road.
    pub start: bool,
    /// A marshal post every this many metres along the track; 0 lays none.
    pub marshal_every: f64,
    /// Distance boards (150, 100 and 50 m) before the corners, tyre walls round their
    /// outside and a steel rail along the rest of the walls (circuits).
    pub corners: bool,
}

impl Default for SceneryParams {
    fn default() -> SceneryParams {
        SceneryParams {
            terrain_margin: 1500.0,
            terrain_cell: 80.0,
            hill_height: 70.0,
            trees: 1500,
            tree_reach: 350.0,
            start: true,
            marshal_every: 400.0,
            corners: true,
        }
    }
}

/// Triangles in one material with a colour per vertex, in the world's axes (z up, m).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shape {
    pub positions: Vec<DVec3>,
    /// Linear RGB, multiplying the material's base colour.
    pub colors: Vec<[f32; 3]>,
    /// One per position, or none: then each triangle is shaded flat.
    pub normals: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// One object drawn many times: its levels of detail, finest first.
#[derive(Clone, Debug, PartialEq)]
pub struct Prop {
    pub name: &'static str,
    pub levels: Vec<Shape>,
    /// Per level, the least fraction of the picture's height the object spans for that
    /// level to be drawn (`MSFT_screencoverage`); below the last it is not drawn.
    pub coverage: Vec<f32>,
    pub instances: Vec<Placement>,
}

/// Where one instance of a prop stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub position: DVec3,
    /// Turned about the vertical, radians (counter-clockwise seen from above).
    pub yaw: f64,
    pub scale: f64,
}

/// Everything round a track.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scenery {
    /// The ground beyond the aprons (and under the track, out of sight), grass.
    pub terrain: Shape,
    /// Buildings, gantry, boards, rails and road paint, in one plain material.
    pub props: Shape,
    pub instanced: Vec<Prop>,
}

impl Scenery {
    pub fn is_empty(&self) -> bool {
        self.terrain.triangles.is_empty()
            && self.props.triangles.is_empty()
            && self.instanced.is_empty()
    }
}

/// The terrain lies this far below a track's aprons at their outer edge, m (so it never
/// shows through them), and this much farther under the road.
const SINK_EDGE: f64 = 0.3;
const SINK_UNDER: f64 = 1.5;

/// Colours (linear).
const GRASS: [f32; 3] = [0.2, 0.425, 0.113];
const CONCRETE: [f32; 3] = [0.55, 0.55, 0.53];
const WHITE: [f32; 3] = [0.8, 0.8, 0.78];
const DARK: [f32; 3] = [0.03, 0.035, 0.04];
const STEEL: [f32; 3] = [0.5, 0.52, 0.55];
const RED: [f32; 3] = [0.6, 0.04, 0.03];
const ORANGE: [f32; 3] = [0.8, 0.3, 0.02];
const YELLOW: [f32; 3] = [0.85, 0.7, 0.05];
const SEATS: [[f32; 3]; 2] = [[0.05, 0.12, 0.5], [0.7, 0.7, 0.72]];
const BARK: [f32; 3] = [0.12, 0.07, 0.035];
const PINE: [f32; 3] = [0.045, 0.13, 0.045];
const LEAVES: [f32; 3] = [0.09, 0.22, 0.05];
const RUBBER: [f32; 3] = [0.025, 0.025, 0.025];

/// The scenery `params` asks for round `track` (built from `src`).
pub fn build(src: &TrackSource, track: &Track, params: &SceneryParams) -> Scenery {
    let layout = src.pad.is_none().then(|| Layout::new(src));
    let ground = match (&layout, src.pad) {
        (Some(l), _) => Ground::Circuit(l),
        (None, Some(pad)) => Ground::Pad(pad_reach(src, pad)),
        (None, None) => unreachable!("a source is a circuit or a pad"),
    };
    let Some((lo, hi)) = track.bounds() else {
        return Scenery::default();
    };
    let grid = Grid::new(&ground, lo.truncate(), hi.truncate(), params);
    let mut scenery = Scenery {
        terrain: grid.shape(),
        ..Scenery::default()
    };
    scenery
        .instanced
        .extend(trees(&ground, &grid, lo.truncate(), hi.truncate(), params));
    if let Some(layout) = &layout {
        if params.start {
            start(layout, track, &mut scenery.props);
        }
        if params.marshal_every > 0.0 {
            marshals(layout, params.marshal_every, &mut scenery.props);
        }
        if params.corners {
            let tyres = corners(layout, &mut scenery.props);
            scenery.instanced.push(tyres);
        }
    }
    scenery.instanced.retain(|p| !p.instances.is_empty());
    scenery
}

/// What lies under a point of the ground.
enum Ground<'a> {
    Circuit(&'a Layout<'a>),
    /// A pad: the half-edge of the square its apron ends at, m.
    Pad(f64),
}

fn pad_reach(src: &TrackSource, pad: Pad) -> f64 {
    let wall = if src.wall > 0.0 {
        src.wall_thickness
    } else {
        0.0
    };
    pad.size / 2.0 + src.runoff + wall + src.apron.max(0.0)
}

impl Ground<'_> {
    /// How far `p` lies beyond the track's outermost surface (negative: under it), m, and
    /// the height of the track there: beyond it, of its nearest edge; under it, the lowest
    /// it lies within `reach` m (across and along), so that a ground of cells `reach` wide
    /// laid under it never rises through it between its corners where the road banks.
    fn under(&self, p: DVec2, reach: f64) -> (f64, f64) {
        match self {
            Ground::Pad(edge) => (p.x.abs().max(p.y.abs()) - edge, 0.0),
            Ground::Circuit(layout) => {
                let k = nearest(layout, p);
                let smp = layout.sample(k);
                let left = DVec2::new(-smp.dir.y, smp.dir.x);
                let s = (p - smp.centre.truncate()).dot(left);
                let side = if s >= 0.0 { 1.0 } else { -1.0 };
                let foot = layout.foot(k, side);
                let edge = foot + layout.apron_width(k, side, foot);
                if s.abs() >= edge {
                    return (s.abs() - edge, layout.at(k, s.clamp(-foot, foot), 0.0).z);
                }
                let m = layout.len();
                let along = (reach / layout.src.step).round() as usize % m;
                let mut low = f64::MAX;
                for j in [k, (k + along) % m, (k + m - along) % m] {
                    // The apron is level at the foot of the wall.
                    let (lf, rf) = (layout.foot(j, 1.0), layout.foot(j, -1.0));
                    for across in [s - reach, s + reach] {
                        low = low.min(layout.at(j, across.clamp(-rf, lf), 0.0).z);
                    }
                }
                (s.abs() - edge, low)
            }
        }
    }
}

/// The sample of `layout` nearest `p`: every fourth first, then its neighbours.
fn nearest(layout: &Layout, p: DVec2) -> usize {
    let m = layout.len();
    let d = |k: usize| layout.sample(k).centre.truncate().distance_squared(p);
    let coarse = (0..m)
        .step_by(4)
        .min_by(|&a, &b| d(a).total_cmp(&d(b)))
        .unwrap_or(0);
    (0..9)
        .map(|j| (coarse + m + j - 4) % m)
        .min_by(|&a, &b| d(a).total_cmp(&d(b)))
        .unwrap_or(coarse)
}

/// A square grid of heights over the track's bounds and the margin round them.
struct Grid {
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    z: Vec<f64>,
    /// How far up the hills each point lies, 0 to 1 (drier grass higher).
    dry: Vec<f32>,
}

impl Grid {
    fn new(ground: &Ground, lo: DVec2, hi: DVec2, params: &SceneryParams) -> Grid {
        let cell = params.terrain_cell.max(1.0);
        let margin = params.terrain_margin.max(0.0);
        let origin = lo - DVec2::splat(margin);
        let size = hi - lo + DVec2::splat(2.0 * margin);
        let (nx, ny) = (
            (size.x / cell).ceil() as usize + 1,
            (size.y / cell).ceil() as usize + 1,
        );
        let (mut z, mut dry) = (Vec::with_capacity(nx * ny), Vec::with_capacity(nx * ny));
        for j in 0..ny {
            for i in 0..nx {
                let p = origin + DVec2::new(i as f64, j as f64) * cell;
                let (clear, base) = ground.under(p, cell);
                z.push(base + terrain_height(p, clear, margin, params.hill_height));
                dry.push(rise(clear, margin) as f32);
            }
        }
        Grid {
            origin,
            cell,
            nx,
            ny,
            z,
            dry,
        }
    }

    fn at(&self, i: usize, j: usize) -> DVec3 {
        let p = self.origin + DVec2::new(i as f64, j as f64) * self.cell;
        DVec3::new(p.x, p.y, self.z[j * self.nx + i])
    }

    /// The height of the ground's triangles at `p` (None off the grid).
    fn height(&self, p: DVec2) -> Option<f64> {
        let g = (p - self.origin) / self.cell;
        let (i, j) = (g.x.floor(), g.y.floor());
        if i < 0.0 || j < 0.0 || i as usize + 1 >= self.nx || j as usize + 1 >= self.ny {
            return None;
        }
        let (i, j, fx, fy) = (i as usize, j as usize, g.x - i, g.y - j);
        let z = |a: usize, b: usize| self.z[(j + b) * self.nx + i + a];
        // Each cell is cut along its diagonal from (0, 0) to (1, 1).
        Some(if fx >= fy {
            z(0, 0) + fx * (z(1, 0) - z(0, 0)) + fy * (z(1, 1) - z(1, 0))
        } else {
            z(0, 0) + fy * (z(0, 1) - z(0, 0)) + fx * (z(1, 1) - z(0, 1))
        })
    }

    /// The ground as triangles, with smooth normals and a grass colour that varies.
    fn shape(&self) -> Shape {
        let mut shape = Shape::default();
        for j in 0..self.ny {
            for i in 0..self.nx {
                let p = self.at(i, j);
                let h =
                    |a: usize, b: usize| self.z[b.min(self.ny - 1) * self.nx + a.min(self.nx - 1)];
                let dx = h(i + 1, j) - h(i.saturating_sub(1), j);
                let dy = h(i, j + 1) - h(i, j.saturating_sub(1));
                let n = DVec3::new(-dx, -dy, 2.0 * self.cell).normalize();
                shape.positions.push(p);
                shape.normals.push(n);
                let tone = 0.8 + 0.35 * noise(7, p.truncate() / 90.0);
                // Drier up the hills.
                let dry = 0.5 * self.dry[j * self.nx + i];
                let c = [
                    GRASS[0] * (1.0 + dry),
                    GRASS[1] * (1.0 - 0.2 * dry),
                    GRASS[2],
                ];
                shape.colors.push(c.map(|v| v * tone as f32));
            }
        }
        let index = |i: usize, j: usize| (j * self.nx + i) as u32;
        for j in 0..self.ny - 1 {
            for i in 0..self.nx - 1 {
                let (a, b, c, d) = (
                    index(i, j),
                    index(i + 1, j),
                    index(i + 1, j + 1),
                    index(i, j + 1),
                );
                shape.triangles.push([a, b, c]);
                shape.triangles.push([a, c, d]);
            }
        }
        shape
    }
}

/// The terrain's height above the track's `clear` m beyond it at `p`: deepest under the
/// road, just under the apron's outer edge, then gently rolling, rising to hills of
/// `hills` m over the last of the `margin`.
fn terrain_height(p: DVec2, clear: f64, margin: f64, hills: f64) -> f64 {
    if clear < 0.0 {
        return -SINK_EDGE - (SINK_UNDER * smoothstep(0.0, -8.0, clear));
    }
    let rolling = 3.0 * (noise(1, p / 160.0) - 0.35) * smoothstep(40.0, 160.0, clear);
    let hill = hills * rise(clear, margin) * (0.45 + 0.55 * noise(2, p / 450.0));
    -SINK_EDGE + rolling + hill
}

/// How far up the hills a point `clear` m beyond the track lies, 0 to 1.
fn rise(clear: f64, margin: f64) -> f64 {
    smoothstep(150.0, 150.0 + margin * 0.7, clear)
}

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A repeatable number in [0, 1) for the integer point (`i`, `j`) and `seed`.
fn hash(seed: u32, i: i64, j: i64) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ u64::from(seed).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [0, 1) with lattice spacing 1.
fn noise(seed: u32, p: DVec2) -> f64 {
    let (i, j) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - i, p.y - j);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (i, j) = (i as i64, j as i64);
    let h = |a: i64, b: i64| hash(seed, i + a, j + b);
    let top = h(0, 0) + sx * (h(1, 0) - h(0, 0));
    let bottom = h(0, 1) + sx * (h(1, 1) - h(0, 1));
    top + sy * (bottom - top)
}

/// Conifers and broadleaf trees in clumps beyond the aprons, thinning with the distance.
fn trees(ground: &Ground, grid: &Grid, lo: DVec2, hi: DVec2, params: &SceneryParams) -> [Prop; 2] {
    let reach = params.tree_reach.max(0.0);
    let (lo, hi) = (lo - DVec2::splat(reach), hi + DVec2::splat(reach));
    let mut conifers = Vec::new();
    let mut broadleaf = Vec::new();
    let wanted = params.trees as usize;
    for n in 0..(wanted as i64 * 20) {
        if conifers.len() + broadleaf.len() >= wanted {
            break;
        }
        let p = lo + (hi - lo) * DVec2::new(hash(11, n, 0), hash(12, n, 0));
        let (clear, _) = ground.under(p, 0.0);
        if clear < 6.0 || clear > reach {
            continue;
        }
        // Clumps (woods) and open fields, fewer trees farther out.
        let wood = noise(13, p / 140.0);
        if wood < 0.45 || hash(14, n, 0) > 1.0 - 0.6 * clear / reach.max(1.0) {
            continue;
        }
        let Some(z) = grid.height(p) else { continue };
        let placement = Placement {
            // Sunk a little, so a slope never shows under the trunk.
            position: DVec3::new(p.x, p.y, z - 0.3),
            yaw: hash(15, n, 0) * std::f64::consts::TAU,
            scale: 0.75 + 0.6 * hash(16, n, 0),
        };
        if noise(17, p / 300.0) > 0.5 {
            conifers.push(placement);
        } else {
            broadleaf.push(placement);
        }
    }
    [
        Prop {
            name: "conifer",
            levels: vec![conifer(), conifer_far()],
            // Tall as it is (9.5 m), fine while it spans 6 % of the picture's height
            // (150 m away at 60 degrees), coarse to 0.6 % (1.5 km).
            coverage: vec![0.06, 0.006],
            instances: conifers,
        },
        Prop {
            name: "broadleaf",
            levels: vec![broadleaf_tree(), broadleaf_far()],
            coverage: vec![0.06, 0.006],
            instances: broadleaf,
        },
    ]
}

fn conifer() -> Shape {
    let mut s = Shape::default();
    let f = Frame::at(DVec3::ZERO, DVec2::X);
    s.cylinder(&f, DVec2::ZERO, 0.22, 0.0, 2.5, 6, BARK, false);
    for (k, (r, z0, z1)) in [(2.3, 1.6, 5.6), (1.8, 3.6, 7.6), (1.2, 5.8, 9.5)]
        .into_iter()
        .enumerate()
    {
        let tint = 1.0 + 0.12 * k as f32;
        s.cone(&f, DVec2::ZERO, r, z0, z1, 8, PINE.map(|c| c * tint));
    }
    s
}

fn conifer_far() -> Shape {
    let mut s = Shape::default();
    let f = Frame::at(DVec3::ZERO, DVec2::X);
    s.cone(&f, DVec2::ZERO, 2.1, 1.0, 9.5, 5, PINE.map(|c| c * 1.1));
    s
}

fn broadleaf_tree() -> Shape {
    let mut s = Shape::default();
    let f = Frame::at(DVec3::ZERO, DVec2::X);
    s.cylinder(&f, DVec2::ZERO, 0.28, 0.0, 3.4, 6, BARK, false);
    s.blob(
        DVec3::new(0.0, 0.0, 5.6),
        DVec3::new(3.2, 3.0, 2.9),
        2,
        LEAVES,
    );
    s.blob(
        DVec3::new(0.8, 0.5, 7.4),
        DVec3::new(2.0, 1.9, 1.8),
        1,
        LEAVES.map(|c| c * 1.15),
    );
    s
}

fn broadleaf_far() -> Shape {
    let mut s = Shape::default();
    s.blob(
        DVec3::new(0.0, 0.0, 5.9),
        DVec3::new(3.2, 3.0, 3.3),
        0,
        LEAVES,
    );
    s
}

/// A right-handed frame on the ground: `u` along (horizontal), `v` to its left, z up.
struct Frame {
    origin: DVec3,
    u: DVec3,
    v: DVec3,
}

impl Frame {
    fn at(origin: DVec3, dir: DVec2) -> Frame {
        let u = dir.normalize().extend(0.0);
        Frame {
            origin,
            u,
            v: DVec3::Z.cross(u),
        }
    }

    fn point(&self, p: DVec3) -> DVec3 {
        self.origin + self.u * p.x + self.v * p.y + DVec3::Z * p.z
    }
}

impl Shape {
    fn tri(&mut self, p: [DVec3; 3], color: [f32; 3]) {
        let base = self.positions.len() as u32;
        self.positions.extend(p);
        self.colors.extend([color; 3]);
        self.triangles.push([base, base + 1, base + 2]);
    }

    /// A quad, counter-clockwise seen from the side it faces.
    fn quad(&mut self, q: [DVec3; 4], color: [f32; 3]) {
        self.tri([q[0], q[1], q[2]], color);
        self.tri([q[0], q[2], q[3]], color);
    }

    /// A quad that faces `towards` (its winding turned to suit).
    fn quad_facing(&mut self, q: [DVec3; 4], towards: DVec3, color: [f32; 3]) {
        let n = (q[1] - q[0]).cross(q[2] - q[0]);
        if n.dot(towards) >= 0.0 {
            self.quad(q, color);
        } else {
            self.quad([q[0], q[3], q[2], q[1]], color);
        }
    }

    /// A box from `lo` to `hi` in frame `f`, its bottom left open.
    fn cuboid(&mut self, f: &Frame, lo: DVec3, hi: DVec3, color: [f32; 3]) {
        let (c, h) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
        // Each face: its normal and two tangents whose cross product is the normal.
        let faces = [
            (DVec3::X, DVec3::Y, DVec3::Z),
            (-DVec3::X, DVec3::Z, DVec3::Y),
            (DVec3::Y, DVec3::Z, DVec3::X),
            (-DVec3::Y, DVec3::X, DVec3::Z),
            (DVec3::Z, DVec3::X, DVec3::Y),
        ];
        for (n, t1, t2) in faces {
            let corner = |a: f64, b: f64| f.point(c + n * h + t1 * h * a + t2 * h * b);
            self.quad(
                [
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ],
                color,
            );
        }
    }

    fn ring(f: &Frame, centre: DVec2, r: f64, z: f64, sides: usize) -> Vec<DVec3> {
        (0..=sides)
            .map(|i| {
                let a = i as f64 / sides as f64 * std::f64::consts::TAU;
                f.point(DVec3::new(
                    centre.x + r * libm::cos(a),
                    centre.y + r * libm::sin(a),
                    z,
                ))
            })
            .collect()
    }

    /// An upright prism of `sides` round `centre`, from `z0` to `z1`, capped on top when
    /// `cap`.
    #[allow(clippy::too_many_arguments)]
    fn cylinder(
        &mut self,
        f: &Frame,
        centre: DVec2,
        r: f64,
        z0: f64,
        z1: f64,
        sides: usize,
        color: [f32; 3],
        cap: bool,
    ) {
        let (bottom, top) = (
            Self::ring(f, centre, r, z0, sides),
            Self::ring(f, centre, r, z1, sides),
        );
        for i in 0..sides {
            self.quad([bottom[i], bottom[i + 1], top[i + 1], top[i]], color);
        }
        if cap {
            let c = f.point(centre.extend(z1));
            for i in 0..sides {
                self.tri([c, top[i], top[i + 1]], color);
            }
        }
    }

    /// A cone of `sides` round `centre`, its base at `z0` (closed), its tip at `z1`.
    #[allow(clippy::too_many_arguments)]
    fn cone(
        &mut self,
        f: &Frame,
        centre: DVec2,
        r: f64,
        z0: f64,
        z1: f64,
        sides: usize,
        color: [f32; 3],
    ) {
        let base = Self::ring(f, centre, r, z0, sides);
        let (tip, mid) = (f.point(centre.extend(z1)), f.point(centre.extend(z0)));
        let under = color.map(|c| c * 0.6);
        for i in 0..sides {
            self.tri([base[i], base[i + 1], tip], color);
            self.tri([mid, base[i + 1], base[i]], under);
        }
    }

    /// An ellipsoid of radii `r` round `centre`: an octahedron split `depth` times.
    fn blob(&mut self, centre: DVec3, r: DVec3, depth: u32, color: [f32; 3]) {
        let mut faces: Vec<[DVec3; 3]> = Vec::new();
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        for (a, b) in [(x, y), (y, -x), (-x, -y), (-y, x)] {
            faces.push([a, b, z]);
            faces.push([b, a, -z]);
        }
        for _ in 0..depth {
            faces = faces
                .into_iter()
                .flat_map(|[a, b, c]| {
                    let (ab, bc, ca) = (
                        (a + b).normalize(),
                        (b + c).normalize(),
                        (c + a).normalize(),
                    );
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        for [a, b, c] in faces {
            // Shaded by height: darker underneath.
            let shade = (0.75 + 0.25 * (a.z + b.z + c.z) / 3.0) as f32;
            self.tri([a, b, c].map(|p| centre + p * r), color.map(|v| v * shade));
        }
    }
}

/// The side of the track (1 left, -1 right) its inside lies on: left for a circuit driven
/// anticlockwise.
fn inside(layout: &Layout) -> f64 {
    let m = layout.len();
    let area: f64 = (0..m)
        .map(|k| {
            let (a, b) = (layout.sample(k).centre, layout.sample(k + 1).centre);
            a.x * b.y - b.x * a.y
        })
        .sum();
    if area >= 0.0 { 1.0 } else { -1.0 }
}

/// The frame at sample `k`, moved `s` m to its left: on the apron's level beyond the wall.
fn frame_at(layout: &Layout, k: usize, s: f64) -> Frame {
    let foot = layout.foot(k, s.signum());
    let mut origin = layout.at(k, s, 0.0);
    origin.z = layout.at(k, s.clamp(-foot, foot), 0.0).z;
    Frame::at(origin, layout.sample(k).dir)
}

/// The span from `d0` to `d1` m out from a frame on `side` (1 left, -1 right), as its
/// lateral offsets in order.
fn lateral(side: f64, d0: f64, d1: f64) -> (f64, f64) {
    let (a, b) = (side * d0, side * d1);
    (a.min(b), a.max(b))
}

/// By the start line: grandstands outside the straight after it and a pit building inside,
/// a gantry over the line, the line itself and a box at every start slot.
fn start(layout: &Layout, track: &Track, out: &mut Shape) {
    let step = layout.src.step;
    let out_side = -inside(layout);
    // The stands and the pits in 12 m segments from 30 m to 150 m after the line.
    let segment = 12.0;
    let count = (120.0 / segment) as usize;
    for n in 0..count {
        let k = ((30.0 + (n as f64 + 0.5) * segment) / step).round() as usize;
        // Grandstand: eight tiers rising away from the track, a back wall, a roof on
        // columns.
        let side = out_side;
        let foot = layout.foot(k, side);
        let f = frame_at(layout, k, side * (foot + 4.0));
        let x = segment / 2.0 + 0.05;
        let span = |d0: f64, d1: f64| lateral(side, d0, d1);
        for t in 0..8 {
            let (a, b) = span(t as f64, t as f64 + 1.0);
            let top = 1.2 + 0.5 * t as f64;
            let color = if t % 2 == 0 { SEATS[0] } else { SEATS[1] };
            out.cuboid(&f, DVec3::new(-x, a, 0.0), DVec3::new(x, b, top), color);
        }
        let (a, b) = span(8.0, 8.4);
        out.cuboid(&f, DVec3::new(-x, a, 0.0), DVec3::new(x, b, 9.0), CONCRETE);
        let (a, b) = span(-0.6, 8.6);
        out.cuboid(&f, DVec3::new(-x, a, 9.0), DVec3::new(x, b, 9.35), WHITE);
        let (a, b) = span(-0.45, -0.15);
        out.cuboid(
            &f,
            DVec3::new(-0.15, a, 0.0),
            DVec3::new(0.15, b, 9.0),
            STEEL,
        );
        // Pit building: a long white block with a dark band of windows facing the track.
        let side = -out_side;
        let foot = layout.foot(k, side);
        let f = frame_at(layout, k, side * (foot + 3.0));
        let span = |d0: f64, d1: f64| lateral(side, d0, d1);
        let (a, b) = span(0.0, 12.0);
        out.cuboid(&f, DVec3::new(-x, a, 0.0), DVec3::new(x, b, 7.0), WHITE);
        let (a, b) = span(-0.05, 0.0);
        out.cuboid(&f, DVec3::new(-x, a, 3.0), DVec3::new(x, b, 5.6), DARK);
        let (a, b) = span(-0.3, 12.3);
        out.cuboid(&f, DVec3::new(-x, a, 7.0), DVec3::new(x, b, 7.4), RED);
    }
    // The gantry over the line: a pillar behind each wall, a beam, five start lights.
    let (left, right) = (layout.foot(0, 1.0) + 0.6, layout.foot(0, -1.0) + 0.6);
    let f = frame_at(layout, 0, 0.0);
    for s in [left, -right] {
        let base = frame_at(layout, 0, s);
        let z = base.origin.z - f.origin.z;
        out.cuboid(
            &f,
            DVec3::new(-0.4, s - 0.4, z),
            DVec3::new(0.4, s + 0.4, 7.8),
            STEEL,
        );
    }
    out.cuboid(
        &f,
        DVec3::new(-0.5, -right - 0.4, 6.4),
        DVec3::new(0.5, left + 0.4, 7.6),
        WHITE,
    );
    for n in 0..5 {
        let y = (n as f64 - 2.0) * 0.9;
        out.cuboid(
            &f,
            DVec3::new(-0.7, y - 0.35, 5.4),
            DVec3::new(-0.5, y + 0.35, 6.4),
            DARK,
        );
        out.cuboid(
            &f,
            DVec3::new(-0.72, y - 0.2, 5.6),
            DVec3::new(-0.7, y + 0.2, 6.2),
            RED,
        );
    }
    // The line across the road, a chequered band 1.2 m deep in 0.6 m squares, and a box at
    // each slot (paint 4 mm up, over the road's).
    let (l, r) = (layout.half_width(0, 1.0), layout.half_width(0, -1.0));
    let lift = 0.004;
    let square = 0.6;
    let across = ((l + r) / square).ceil() as usize;
    for i in 0..across {
        let (s0, s1) = (
            -r + i as f64 * square,
            (-r + (i + 1) as f64 * square).min(l),
        );
        for (j, dx) in [-square, 0.0].into_iter().enumerate() {
            let p = |s: f64, x: f64| layout.at(0, s, lift) + f.u * x;
            let color = if (i + j) % 2 == 0 { WHITE } else { DARK };
            out.quad(
                [p(s0, dx), p(s0, dx + square), p(s1, dx + square), p(s1, dx)],
                color,
            );
        }
    }
    for slot in &track.start_slots {
        let dir = DVec2::new(-(slot.heading as f64).sin(), (slot.heading as f64).cos());
        let g = Frame::at(slot.position + DVec3::Z * lift, dir);
        let p = |x: f64, y: f64| g.point(DVec3::new(x, y, 0.0));
        let mut paint = |x0: f64, y0: f64, x1: f64, y1: f64| {
            out.quad([p(x0, y0), p(x1, y0), p(x1, y1), p(x0, y1)], WHITE);
        };
        // The front line a car's width and more across, and its ends run back.
        paint(2.6, -1.4, 2.9, 1.4);
        paint(1.0, -1.4, 2.6, -1.15);
        paint(1.0, 1.15, 2.6, 1.4);
    }
}

/// A marshal post every `every` m, on alternate sides: an orange hut, a white roof, a pole
/// with a yellow flag, behind the wall.
fn marshals(layout: &Layout, every: f64, out: &mut Shape) {
    let per = (every / layout.src.step).round().max(1.0) as usize;
    for (n, k) in (per / 2..layout.len()).step_by(per).enumerate() {
        let side = if n % 2 == 0 { 1.0 } else { -1.0 };
        let s = side * (layout.foot(k, side) + 2.5);
        let f = frame_at(layout, k, s);
        out.cuboid(
            &f,
            DVec3::new(-1.0, -1.0, 0.0),
            DVec3::new(1.0, 1.0, 2.3),
            ORANGE,
        );
        out.cuboid(
            &f,
            DVec3::new(-1.2, -1.2, 2.3),
            DVec3::new(1.2, 1.2, 2.5),
            WHITE,
        );
        out.cylinder(
            &f,
            DVec2::new(0.0, side * -1.3),
            0.04,
            0.0,
            4.0,
            4,
            STEEL,
            false,
        );
        out.cuboid(
            &f,
            DVec3::new(0.0, side * -1.3 - 0.01, 3.2),
            DVec3::new(0.9, side * -1.3 + 0.01, 3.8),
            YELLOW,
        );
    }
}

/// Round each corner (a kerbed stretch): distance boards before it, tyre stacks along the
/// wall on its outside; a steel rail on the walls everywhere else. Returns the tyre
/// stacks.
fn corners(layout: &Layout, out: &mut Shape) -> Prop {
    let m = layout.len();
    let step = layout.src.step;
    let mut tyres = Vec::new();
    // Which side's wall a corner's outside lines, per step (0: none).
    let mut lined = vec![0.0f64; m];
    for k in 0..m {
        if layout.kerbed(k) {
            let side = -layout.sample(k).curvature.signum();
            // From a little before the kerb to a little after.
            for j in 0..8 {
                lined[(k + m + j - 3) % m] = side;
            }
        }
    }
    for (k, &side) in lined.iter().enumerate() {
        if side != 0.0 {
            // Stacks half set into the wall's face, about two a step of 1.2 m.
            let per = (step / 0.62).round().max(1.0) as usize;
            for i in 0..per {
                let t = i as f64 / per as f64;
                let (a, b) = (
                    layout.at(
                        k,
                        side * (layout.edge(k, layout.half_width(k, side)) + 0.1),
                        0.0,
                    ),
                    layout.at(
                        k + 1,
                        side * (layout.edge(k + 1, layout.half_width(k + 1, side)) + 0.1),
                        0.0,
                    ),
                );
                tyres.push(Placement {
                    position: a.lerp(b, t),
                    yaw: 0.0,
                    scale: 1.0,
                });
            }
        }
        for wall_side in [1.0, -1.0] {
            if wall_side == side || layout.src.wall <= 0.0 {
                continue;
            }
            let s = |k: usize| wall_side * (layout.edge(k, layout.half_width(k, wall_side)) - 0.02);
            let q = [
                layout.at(k, s(k), 0.45),
                layout.at(k + 1, s(k + 1), 0.45),
                layout.at(k + 1, s(k + 1), 0.8),
                layout.at(k, s(k), 0.8),
            ];
            let smp = layout.sample(k);
            let toward_road = DVec3::new(smp.dir.y, -smp.dir.x, 0.0) * wall_side;
            out.quad_facing(q, toward_road, STEEL);
        }
    }
    // Boards 150, 100 and 50 m before each corner that follows a straight of 200 m, on its
    // outside behind the wall: white, with 3, 2 and 1 black bars.
    let before = (200.0 / step).round() as usize;
    for k in 0..m {
        if !layout.kerbed(k) || layout.kerbed(k + m - 1) {
            continue;
        }
        if (1..before).any(|j| layout.kerbed((k + m - j) % m)) {
            continue;
        }
        let side = -layout.sample(k).curvature.signum();
        for bars in 1..=3 {
            let j = (k + m - ((bars as f64 * 50.0) / step).round() as usize) % m;
            let s = side * (layout.foot(j, side) + 1.0);
            let f = frame_at(layout, j, s);
            for y in [-0.5, 0.5] {
                out.cuboid(
                    &f,
                    DVec3::new(-0.05, y - 0.05, 0.0),
                    DVec3::new(0.05, y + 0.05, 1.4),
                    STEEL,
                );
            }
            out.cuboid(
                &f,
                DVec3::new(-0.08, -0.7, 1.4),
                DVec3::new(-0.03, 0.7, 2.4),
                WHITE,
            );
            for b in 0..bars {
                let z = 1.55 + 0.3 * b as f64;
                out.cuboid(
                    &f,
                    DVec3::new(-0.1, -0.55, z),
                    DVec3::new(-0.08, 0.55, z + 0.15),
                    DARK,
                );
            }
        }
    }
    Prop {
        name: "tyres",
        levels: vec![tyre_stack(), tyre_stack_far()],
        // 0.9 m tall: fine to 25 m away, coarse to 250 m.
        coverage: vec![0.03, 0.003],
        instances: tyres,
    }
}

fn tyre_stack() -> Shape {
    let mut s = Shape::default();
    let f = Frame::at(DVec3::ZERO, DVec2::X);
    s.cylinder(&f, DVec2::ZERO, 0.3, 0.0, 0.66, 8, RUBBER, false);
    s.cylinder(&f, DVec2::ZERO, 0.3, 0.66, 0.8, 8, WHITE, false);
    s.cylinder(&f, DVec2::ZERO, 0.3, 0.8, 0.9, 8, RUBBER, true);
    s
}

fn tyre_stack_far() -> Shape {
    let mut s = Shape::default();
    let f = Frame::at(DVec3::ZERO, DVec2::X);
    s.cuboid(
        &f,
        DVec3::new(-0.28, -0.28, 0.0),
        DVec3::new(0.28, 0.28, 0.9),
        RUBBER,
    );
    s
}
