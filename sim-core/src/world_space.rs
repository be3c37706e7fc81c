//! The world space system (seed 3.9): a position is a cell index plus an `f32` offset inside
//! the cell, so precision does not depend on the distance from the world origin.
//!
//! The physics runs in the local frame of one *origin cell* (see `World::origin`); when the
//! cars move far from it, the world is rebased by whole cells. [`CELL_SIZE`] is a power of
//! two, so moving an `f32` coordinate by whole cells is exact.

use glam::{DVec3, IVec3, Vec3};

/// Edge length of a cell, metres. Inside ±[`CELL_SIZE`] an `f32` resolves 0.06 mm, better
/// than the tyre model needs.
pub const CELL_SIZE: f32 = 1024.0;

/// A point in the world: the cell it lies in and its offset from that cell's centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldPosition {
    pub cell: IVec3,
    /// Offset from the centre of `cell`, metres, each component in [-CELL_SIZE/2, CELL_SIZE/2).
    pub local: Vec3,
}

impl WorldPosition {
    /// The cell containing `p` (world metres) and the offset within it.
    pub fn from_world(p: DVec3) -> Self {
        let size = CELL_SIZE as f64;
        let cell = (p / size + 0.5).floor();
        let local = p - cell * size;
        WorldPosition {
            cell: cell.as_ivec3(),
            local: local.as_vec3(),
        }
    }

    /// World metres, as `f64` (exact for any cell within ±2²⁰ cells).
    pub fn to_world(self) -> DVec3 {
        self.cell.as_dvec3() * CELL_SIZE as f64 + self.local.as_dvec3()
    }

    /// The same point expressed relative to the centre of cell `origin` (for the physics).
    pub fn relative_to(self, origin: IVec3) -> Vec3 {
        (self.cell - origin).as_vec3() * CELL_SIZE + self.local
    }

    /// A point given relative to the centre of `origin`, re-expressed in its own cell.
    pub fn from_relative(origin: IVec3, p: Vec3) -> Self {
        let shift = (p / CELL_SIZE + 0.5).floor();
        WorldPosition {
            cell: origin + shift.as_ivec3(),
            local: p - shift * CELL_SIZE,
        }
    }
}

/// Where a body turned by `rotation` points, rad anticlockwise from +y, seen from above.
pub fn heading(rotation: glam::Quat) -> f32 {
    let f = rotation * glam::Vec3::Y;
    libm::atan2f(-f.x, f.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_1000_km_out_keeps_sub_millimetre_precision() {
        let p = DVec3::new(1_000_000.123_456, -2_500.5, 12.25);
        let wp = WorldPosition::from_world(p);
        assert!((wp.to_world() - p).length() < 1e-4);
        assert!(wp.local.abs().max_element() <= CELL_SIZE / 2.0);
        // A plain f32 at 1000 km is only good to 6 cm.
        assert!((p.x as f32 as f64 - p.x).abs() > 1e-3);
    }

    #[test]
    fn relative_coordinates_round_trip_across_cells() {
        let origin = IVec3::new(976, 0, 0);
        let wp = WorldPosition::from_world(DVec3::new(1_000_600.0, 3.0, 0.5));
        let rel = wp.relative_to(origin);
        assert_eq!(WorldPosition::from_relative(origin, rel), wp);
        assert!((rel.x - (1_000_600.0 - 976.0 * 1024.0) as f32).abs() < 1e-3);
    }
}
