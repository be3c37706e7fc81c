//! Aerodynamic drag and lift on the body.

use crate::blueprint::AeroBlueprint;
use glam::Vec3;

/// Aero constants.
#[derive(Clone, Copy, Debug)]
pub struct Aero {
    /// ½ ρ Cd A, N/(m/s)².
    pub drag: f32,
    /// ½ ρ Cl A, N/(m/s)²; negative pushes the car down.
    pub lift: f32,
    /// Centre of pressure in the body frame, m.
    pub centre: Vec3,
}

impl Aero {
    pub fn new(bp: &AeroBlueprint) -> Self {
        Aero {
            drag: 0.5 * bp.air_density * bp.drag_area,
            lift: 0.5 * bp.air_density * bp.lift_area,
            centre: Vec3::from_array(bp.centre),
        }
    }

    /// Force on a body moving at `velocity` (world, still air) with its up axis `up`, N.
    pub fn force(&self, velocity: Vec3, up: Vec3) -> Vec3 {
        let v2 = velocity.length_squared();
        -self.drag * libm::sqrtf(v2) * velocity + self.lift * v2 * up
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drag_is_half_rho_cd_a_v_squared_against_the_motion() {
        let a = Aero::new(&AeroBlueprint {
            drag_area: 0.6,
            lift_area: -0.8,
            centre: [0.0; 3],
            air_density: 1.225,
        });
        let f = a.force(Vec3::new(0.0, 50.0, 0.0), Vec3::Z);
        // ½ · 1.225 · 0.6 · 2500 = 918.75 N back; ½ · 1.225 · 0.8 · 2500 = 1225 N down.
        assert!((f.y + 918.75).abs() < 1e-2);
        assert!((f.z + 1225.0).abs() < 1e-2);
    }
}
