//! Tracks: glTF 2.0 binaries following the seed's export conventions (4.6).
//!
//! 1 unit = 1 m. A closed polyline node `DriveLine` (a `LINE_LOOP` primitive) whose first
//! knot lies just after the start; point nodes `startpos00`..`startposNN` for the grid (the
//! car faces the node's local +Z, glTF's "front"); a `Sky` node; triangle meshes whose
//! material names pick the surface (`asphalt`, `kerb`, `grass`, `gravel`, `wall`, matched as
//! a prefix so `asphalt_worn` is asphalt).
//!
//! glTF is y-up; the simulation is z-up with +y north, so a glTF point (x, y, z) is the
//! world point (x, -z, y).

pub mod authoring;
mod builtin;
pub mod check;
pub mod glb;

pub use builtin::{BUILTIN_TRACKS, builtin_track};

use glam::DVec3;

/// A road surface: what a tyre finds under it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// Friction factor on the tyre's µ values (dry asphalt 1).
    pub grip: f32,
    /// Factor on the tyre's rolling resistance (asphalt 1).
    pub rolling: f32,
    /// Whether this counts as the road (asphalt, kerbs) for track limits.
    pub road: bool,
}

impl Surface {
    pub const ASPHALT: Surface = Surface {
        grip: 1.0,
        rolling: 1.0,
        road: true,
    };
}

/// The road surfaces a track can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SurfaceKind {
    Asphalt,
    Kerb,
    Grass,
    Gravel,
    Wall,
    /// Road markings: drawn a few millimetres over the road, never collided with (the
    /// tyres roll on the road under them).
    Paint,
}

impl SurfaceKind {
    pub const ALL: [SurfaceKind; 6] = [
        SurfaceKind::Asphalt,
        SurfaceKind::Kerb,
        SurfaceKind::Grass,
        SurfaceKind::Gravel,
        SurfaceKind::Wall,
        SurfaceKind::Paint,
    ];

    /// The material-name prefix that selects this surface.
    pub fn name(self) -> &'static str {
        match self {
            SurfaceKind::Asphalt => "asphalt",
            SurfaceKind::Kerb => "kerb",
            SurfaceKind::Grass => "grass",
            SurfaceKind::Gravel => "gravel",
            SurfaceKind::Wall => "wall",
            SurfaceKind::Paint => "paint",
        }
    }

    /// The surface a material name selects (case-insensitive prefix).
    pub fn from_material(name: &str) -> Option<SurfaceKind> {
        let lower = name.to_ascii_lowercase();
        SurfaceKind::ALL
            .into_iter()
            .find(|k| lower.starts_with(k.name()))
    }

    /// Tyre friction and rolling-resistance factors on this surface. Grass and gravel
    /// hold about half of asphalt's grip and roll many times harder (gravel traps stop cars).
    pub fn surface(self) -> Surface {
        let (grip, rolling) = match self {
            SurfaceKind::Asphalt => (1.0, 1.0),
            SurfaceKind::Kerb => (0.9, 1.5),
            SurfaceKind::Grass => (0.55, 5.0),
            SurfaceKind::Gravel => (0.5, 12.0),
            SurfaceKind::Wall => (0.6, 1.0),
            SurfaceKind::Paint => (1.0, 1.0),
        };
        Surface {
            grip,
            rolling,
            road: self.is_road(),
        }
    }

    /// How the chassis meets this surface when a car hits or scrapes it (the tyres use
    /// [`SurfaceKind::surface`]). Walls are slippery and dead, so a car glances off one
    /// and slides along it instead of being caught or thrown back; the ground keeps the
    /// friction it always had.
    pub fn contact(self) -> Contact {
        match self {
            SurfaceKind::Wall => Contact {
                friction: 0.3,
                restitution: 0.2,
            },
            _ => Contact {
                friction: 0.8,
                restitution: 0.0,
            },
        }
    }

    /// Whether a car is "on the road" over this surface.
    pub fn is_road(self) -> bool {
        matches!(self, SurfaceKind::Asphalt | SurfaceKind::Kerb)
    }
}

/// Contact coefficients of a surface's collider against a car's body (rapier's; combined
/// with the body's by the smaller value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Coulomb friction coefficient, unit-less.
    pub friction: f32,
    /// Restitution, unit-less, in [0, 1]: the fraction of the closing speed returned.
    pub restitution: f32,
}

/// A grid slot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartSlot {
    /// World metres.
    pub position: DVec3,
    /// Heading, rad, counter-clockwise from +y (as [`crate::world::Spawn`]).
    pub heading: f32,
}

/// Triangles of one surface, world metres.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceMesh {
    pub surface: SurfaceKind,
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// A loaded track.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Track {
    /// Knots of the closed drive line, world metres, in driving order; the segment from the
    /// last knot back to the first closes it.
    pub drive_line: Vec<DVec3>,
    /// False when the file's drive line was an open strip (an error for `check`).
    pub drive_line_closed: bool,
    /// `startpos00`, `startpos01`, ... in number order.
    pub start_slots: Vec<StartSlot>,
    pub has_sky: bool,
    pub meshes: Vec<SurfaceMesh>,
}

impl Track {
    /// The box (min, max) round every mesh vertex and drive-line knot, world m; None for a
    /// track with neither. Beyond it nothing holds a car up (the race rules' bounds).
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        self.meshes
            .iter()
            .flat_map(|m| &m.vertices)
            .chain(&self.drive_line)
            .fold(None, |b, &p| match b {
                None => Some((p, p)),
                Some((lo, hi)) => Some((p.min(lo), p.max(hi))),
            })
    }
}

/// The mesh of `surface` in `meshes`, added empty if there is none yet.
pub(crate) fn surface_mesh(
    meshes: &mut Vec<SurfaceMesh>,
    surface: SurfaceKind,
) -> &mut SurfaceMesh {
    match meshes.iter().position(|m| m.surface == surface) {
        Some(i) => &mut meshes[i],
        None => {
            meshes.push(SurfaceMesh {
                surface,
                vertices: Vec::new(),
                triangles: Vec::new(),
            });
            meshes.last_mut().expect("just pushed")
        }
    }
}

/// The digest of a track file's bytes: a replay names the exact track it was raced on by it.
pub fn file_digest(bytes: &[u8]) -> u64 {
    let mut d = crate::digest::Digest::default();
    d.bytes(bytes);
    d.finish()
}

/// glTF (y-up) to world (z-up, +y north).
pub fn from_gltf(p: [f32; 3]) -> DVec3 {
    DVec3::new(p[0] as f64, -(p[2] as f64), p[1] as f64)
}

/// World to glTF.
pub fn to_gltf(p: DVec3) -> [f32; 3] {
    [p.x as f32, p.z as f32, -p.y as f32]
}
