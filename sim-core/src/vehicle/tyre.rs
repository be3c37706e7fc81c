//! The tyre (seed 3.11): a rigid ring on damped lateral, torsional and vertical springs,
//! whose forces are clamped by a steady-state slip model.
//!
//! The ring's contact patch sticks to the road; the wheel moving relative to it deflects the
//! lateral and torsional springs. While their force is within what the steady-state model
//! allows at the present slip, the springs rule (transients, standstill); past it the patch
//! slides and the force is the steady-state one. At walking pace the limit becomes the full
//! friction ellipse, so a standing car is held by static friction: no creep, no jitter, and
//! no division by the vanishing speed in the slip ratio.
//!
//! Beyond the seed: the slip stiffnesses depend on load. `StiffnessLat`/`StiffnessLong` are
//! taken at the wheel's nominal load (its static load on the car) and scale degressively,
//! `k(Fz) = k · r (4 − r) / 3` with `r = Fz / Fz₀` (flat from r = 2). Without this the
//! force at a given slip would be affine in load, lateral load transfer would cancel across
//! an axle, and the roll-centre heights could not change the car's balance.

use crate::blueprint::TyreBlueprint;

/// Tuning shared by all tyres.
#[derive(Clone, Copy, Debug)]
pub struct TyreTuning {
    /// Speed floor in the slip definitions, m/s: slip ratio and slip angle divide by
    /// max(|v_x|, this). Raising it softens the slip model at low speed.
    pub slip_speed_floor: f32,
    /// Below this speed (m/s, of hub and of slip) the clamp blends to the static-friction
    /// ellipse. Raising it holds the car more firmly at crawling speeds.
    pub static_speed: f32,
}

impl Default for TyreTuning {
    fn default() -> Self {
        TyreTuning {
            slip_speed_floor: 1.0,
            static_speed: 0.5,
        }
    }
}

/// One direction of the steady-state model (seed figure 8): force over slip rises with slope
/// `stiffness` from zero, peaks at `peak_mu · Fz` at `peak_slip`, falls to `slide_mu · Fz` at
/// `slide_slip` and stays there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlipCurve {
    /// N per unit slip (N/rad laterally).
    pub stiffness: f32,
    pub peak_slip: f32,
    pub peak_mu: f32,
    pub slide_slip: f32,
    pub slide_mu: f32,
}

impl SlipCurve {
    /// Force magnitude, N, at slip magnitude `slip` >= 0 under load `fz` N on a surface of
    /// friction factor `grip`.
    ///
    /// Up to the peak the curve is the cubic Hermite segment from (0, 0) with slope
    /// `stiffness` to (peak_slip, peak) with slope 0; its normalized initial slope
    /// k = stiffness · peak_slip / peak is capped at 3, where the segment would overshoot
    /// the peak, so a lightly loaded tyre saturates earlier. From peak to slide the force
    /// falls along a smoothstep.
    pub fn force(&self, slip: f32, fz: f32, grip: f32, stiffness_scale: f32) -> f32 {
        let peak = self.peak_mu * fz * grip;
        if peak <= 0.0 {
            return 0.0;
        }
        if slip < self.peak_slip {
            let x = slip / self.peak_slip;
            let k = (self.stiffness * stiffness_scale * self.peak_slip / peak).min(3.0);
            let one_minus = 1.0 - x;
            peak * (k * x * one_minus * one_minus + x * x * (3.0 - 2.0 * x))
        } else if slip < self.slide_slip {
            let t = (slip - self.peak_slip) / (self.slide_slip - self.peak_slip);
            let slide = self.slide_mu * fz * grip;
            peak + (slide - peak) * t * t * (3.0 - 2.0 * t)
        } else {
            self.slide_mu * fz * grip
        }
    }
}

/// Tyre constants, from a `<Tyre>` blueprint.
#[derive(Clone, Copy, Debug)]
pub struct Tyre {
    pub radius: f32,
    /// Ring lateral spring, N/m, and damper, N·s/m.
    pub lateral_stiffness: f32,
    pub lateral_damping: f32,
    /// Ring radial spring, N/m, and damper, N·s/m.
    pub vertical_stiffness: f32,
    pub vertical_damping: f32,
    /// Ring torsion about the axle as an equivalent spring at the contact patch,
    /// N/m = (N·m/rad) / R², and damper, N·s/m.
    pub longitudinal_stiffness: f32,
    pub longitudinal_damping: f32,
    pub lateral: SlipCurve,
    pub longitudinal: SlipCurve,
    /// Rolling resistance coefficient.
    pub rolling_resistance: f32,
    /// Load at which the slip stiffnesses hold as given, N (the wheel's static load).
    pub nominal_load: f32,
    pub tuning: TyreTuning,
}

/// The ring's deflection (the tyre's state) and what it did last substep.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TyreState {
    /// Lateral deflection of the contact patch from under the hub, m (positive to the
    /// wheel's left).
    pub deflection_lat: f32,
    /// Torsional deflection as arc length at the contact patch, m (positive: patch behind).
    pub deflection_long: f32,
    /// Telemetry of the last substep: slip angle, rad; slip ratio; forces, N.
    pub slip_angle: f32,
    pub slip_ratio: f32,
    pub fx: f32,
    pub fy: f32,
    pub fz: f32,
}

/// How the hub moves over the road, in the contact frame, m/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PatchMotion {
    /// Hub velocity along the wheel's heading.
    pub vx: f32,
    /// Hub velocity to the wheel's left.
    pub vy: f32,
    /// Tread speed ω·R.
    pub tread: f32,
}

/// Forces on the wheel in its contact frame (x forward along the road, y left), N.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PatchForce {
    pub fx: f32,
    pub fy: f32,
}

impl Tyre {
    pub fn new(bp: &TyreBlueprint, tuning: TyreTuning) -> Self {
        let r2 = bp.radius * bp.radius;
        Tyre {
            radius: bp.radius,
            lateral_stiffness: bp.lateral_stiffness,
            lateral_damping: bp.lateral_damping,
            vertical_stiffness: bp.vertical_stiffness,
            vertical_damping: bp.vertical_damping,
            longitudinal_stiffness: bp.torsional_stiffness / r2,
            longitudinal_damping: bp.torsional_damping / r2,
            lateral: SlipCurve {
                stiffness: bp.stiffness_lat,
                peak_slip: bp.slip_peak_lat,
                peak_mu: bp.my_lat,
                slide_slip: bp.slip_slide_lat,
                slide_mu: bp.my_slide,
            },
            longitudinal: SlipCurve {
                stiffness: bp.stiffness_long,
                peak_slip: bp.slip_peak_long,
                peak_mu: bp.my_long,
                slide_slip: bp.slip_slide_long,
                slide_mu: bp.my_slide,
            },
            rolling_resistance: bp.rolling_resistance,
            nominal_load: 3000.0,
            tuning,
        }
    }

    /// Slip ratio and slip angle (rad) for hub velocity (`vx` forward, `vy` left, m/s) and
    /// tread speed `omega_r` = ω·R (m/s). Positive values ask for a forward / leftward force.
    pub fn slip(&self, vx: f32, vy: f32, omega_r: f32) -> (f32, f32) {
        let denom = vx.abs().max(self.tuning.slip_speed_floor);
        ((omega_r - vx) / denom, libm::atan2f(-vy, denom))
    }

    /// Steady-state force (fx, fy) for a slip, combined by normalized slip: both directions
    /// use the same fraction of their peak slip, so pure slip gives each curve exactly and
    /// combined slip stays inside the friction ellipse.
    pub fn steady_state(&self, slip_ratio: f32, slip_angle: f32, fz: f32, grip: f32) -> PatchForce {
        let sx = slip_ratio / self.longitudinal.peak_slip;
        let sy = slip_angle / self.lateral.peak_slip;
        let s = libm::sqrtf(sx * sx + sy * sy);
        if s < 1e-9 {
            return PatchForce::default();
        }
        let k = self.stiffness_scale(fz);
        let fx = self
            .longitudinal
            .force(s * self.longitudinal.peak_slip, fz, grip, k)
            * sx
            / s;
        let fy = self.lateral.force(s * self.lateral.peak_slip, fz, grip, k) * sy / s;
        PatchForce { fx, fy }
    }

    /// Factor on the slip stiffnesses at load `fz`: 1 at the nominal load, degressive.
    pub fn stiffness_scale(&self, fz: f32) -> f32 {
        let r = (fz / self.nominal_load.max(1.0)).max(0.0);
        if r < 2.0 {
            r * (4.0 - r) / 3.0
        } else {
            4.0 / 3.0
        }
    }

    /// One substep of the ring: deflect the springs by the patch's motion relative to the
    /// hub over `h` seconds, compute their force, clamp it, and let the patch slide where
    /// it was clamped. Returns the force on the wheel.
    pub fn ring_step(
        &self,
        s: &mut TyreState,
        h: f32,
        m: PatchMotion,
        fz: f32,
        grip: f32,
    ) -> PatchForce {
        let (vx, vy, omega_r) = (m.vx, m.vy, m.tread);
        let rate_long = omega_r - vx;
        let rate_lat = -vy;
        s.deflection_long += rate_long * h;
        s.deflection_lat += rate_lat * h;
        let spring = PatchForce {
            fx: self.longitudinal_stiffness * s.deflection_long
                + self.longitudinal_damping * rate_long,
            fy: self.lateral_stiffness * s.deflection_lat + self.lateral_damping * rate_lat,
        };
        let (slip_ratio, slip_angle) = self.slip(vx, vy, omega_r);
        let ss = self.steady_state(slip_ratio, slip_angle, fz, grip);
        let boxed = PatchForce {
            fx: spring.fx.clamp(-ss.fx.abs(), ss.fx.abs()),
            fy: spring.fy.clamp(-ss.fy.abs(), ss.fy.abs()),
        };
        let crawl = vx.abs().max(vy.abs()).max(omega_r.abs());
        let w = (1.0 - crawl / self.tuning.static_speed).clamp(0.0, 1.0);
        let force = if w > 0.0 {
            let ex = spring.fx / (self.longitudinal.peak_mu * fz * grip).max(1e-6);
            let ey = spring.fy / (self.lateral.peak_mu * fz * grip).max(1e-6);
            let scale = 1.0 / libm::sqrtf(ex * ex + ey * ey).max(1.0);
            PatchForce {
                fx: boxed.fx + w * (spring.fx * scale - boxed.fx),
                fy: boxed.fy + w * (spring.fy * scale - boxed.fy),
            }
        } else {
            boxed
        };
        // Where clamped the patch slides: the spring keeps no more deflection than the force
        // it may pass. Only ever shrinking the deflection keeps the clamp dissipative; setting
        // it to force/stiffness outright can grow it when damping dominates, and that pumps
        // energy into a standing car (the regression `car_at_rest_stays_at_rest` guards).
        if force.fx != spring.fx {
            let limit = force.fx.abs() / self.longitudinal_stiffness;
            s.deflection_long = s.deflection_long.clamp(-limit, limit);
        }
        if force.fy != spring.fy {
            let limit = force.fy.abs() / self.lateral_stiffness;
            s.deflection_lat = s.deflection_lat.clamp(-limit, limit);
        }
        s.slip_ratio = slip_ratio;
        s.slip_angle = slip_angle;
        s.fx = force.fx;
        s.fy = force.fy;
        s.fz = fz;
        force
    }

    /// Relax the ring when the wheel leaves the ground.
    pub fn lift_off(&self, s: &mut TyreState) {
        *s = TyreState {
            slip_angle: 0.0,
            slip_ratio: 0.0,
            ..TyreState::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed's front tyre (appendix 7.5.3).
    pub(crate) fn seed_front() -> Tyre {
        let tyre = Tyre::new(
            &TyreBlueprint {
                name: "A Front Tyre".into(),
                radius: 0.3,
                lateral_stiffness: 2.3e5,
                vertical_stiffness: 2.0e5,
                torsional_stiffness: 3.0e4,
                my_lat: 1.4,
                my_long: 1.5,
                my_slide: 1.2,
                slip_peak_lat: 0.2,
                slip_slide_lat: 0.5,
                stiffness_lat: 3.5e4,
                slip_peak_long: 0.15,
                slip_slide_long: 0.5,
                stiffness_long: 8.0e4,
                lateral_damping: 0.03 * 2.3e5,
                vertical_damping: 0.0015 * 2.0e5,
                torsional_damping: 0.005 * 3.0e4,
                rolling_resistance: 0.012,
            },
            TyreTuning::default(),
        );
        Tyre {
            nominal_load: 2500.0,
            ..tyre
        }
    }

    #[test]
    fn steady_state_curve_rises_with_its_stiffness_peaks_and_falls_to_sliding() {
        let t = seed_front();
        let fz = 2500.0;
        let c = t.lateral;
        // Initial slope is StiffnessLat: k = 3.5e4 · 0.2 / (1.4 · 2500) = 2 < 3.
        let small = c.force(1e-4, fz, 1.0, 1.0);
        assert!(
            (small / 1e-4 - 3.5e4).abs() / 3.5e4 < 1e-3,
            "slope {}",
            small / 1e-4
        );
        // Peak µ·Fz exactly at the peak slip, and nowhere higher.
        assert!((c.force(0.2, fz, 1.0, 1.0) - 1.4 * fz).abs() < 1e-2);
        let max = (0..1000)
            .map(|i| c.force(i as f32 * 1e-3, fz, 1.0, 1.0))
            .fold(0.0, f32::max);
        assert!(max <= 1.4 * fz + 1e-2);
        // Monotone up to the peak, then down to MySlide·Fz at SlipSlide and flat after.
        let mut last = 0.0;
        for i in 1..=200 {
            let f = c.force(i as f32 * 1e-3, fz, 1.0, 1.0);
            assert!(f >= last - 1e-3);
            last = f;
        }
        assert!((c.force(0.5, fz, 1.0, 1.0) - 1.2 * fz).abs() < 1e-2);
        assert!(
            (c.force(0.35, fz, 1.0, 1.0) - 1.3 * fz).abs() < 1e-2,
            "half way by smoothstep"
        );
        assert_eq!(c.force(2.0, fz, 1.0, 1.0), 1.2 * fz);
        // A surface friction factor scales the forces.
        assert!((c.force(0.2, fz, 0.5, 1.0) - 0.7 * fz).abs() < 1e-2);
    }

    #[test]
    fn slip_stiffness_is_degressive_in_load() {
        let t = Tyre {
            nominal_load: 2500.0,
            ..seed_front()
        };
        assert_eq!(t.stiffness_scale(2500.0), 1.0);
        assert_eq!(t.stiffness_scale(0.0), 0.0);
        // r = 0.7 and 1.3: 0.7·3.3/3 = 0.77 and 1.3·2.7/3 = 1.17; their mean is below 1, so
        // moving load across an axle costs it cornering stiffness.
        let (lo, hi) = (t.stiffness_scale(1750.0), t.stiffness_scale(3250.0));
        assert!((lo - 0.77).abs() < 1e-5 && (hi - 1.17).abs() < 1e-5);
        assert!((lo + hi) / 2.0 < 0.98);
        assert_eq!(t.stiffness_scale(9000.0), 4.0 / 3.0);
    }

    #[test]
    fn combined_slip_stays_inside_the_friction_ellipse() {
        let t = seed_front();
        let fz = 3000.0;
        for i in 0..40 {
            for j in 0..40 {
                let (sr, sa) = (i as f32 * 0.02 - 0.4, j as f32 * 0.03 - 0.6);
                let f = t.steady_state(sr, sa, fz, 1.0);
                let e = (f.fx / (1.5 * fz)).powi(2) + (f.fy / (1.4 * fz)).powi(2);
                assert!(e <= 1.0 + 1e-4, "({sr}, {sa}) gives {e}");
            }
        }
        // Pure slip reproduces each curve.
        let pure = t.steady_state(0.15, 0.0, fz, 1.0);
        assert!((pure.fx - 1.5 * fz).abs() < 1e-2 && pure.fy == 0.0);
    }

    #[test]
    fn ring_springs_are_clamped_to_the_steady_state_force() {
        let t = seed_front();
        let mut s = TyreState::default();
        // 30 m/s with 1 m/s sideways: α = atan(1/30) = 0.0333 rad.
        let expected = t
            .steady_state(0.0, libm::atan2f(-1.0, 30.0), 2500.0, 1.0)
            .fy;
        let mut f = PatchForce::default();
        for _ in 0..2000 {
            f = t.ring_step(
                &mut s,
                1e-3,
                PatchMotion {
                    vx: 30.0,
                    vy: 1.0,
                    tread: 30.0,
                },
                2500.0,
                1.0,
            );
            assert!(f.fy.abs() <= expected.abs() + 1e-3);
        }
        assert!(
            (f.fy - expected).abs() < 1e-2,
            "settles on the slip model: {} vs {expected}",
            f.fy
        );
        assert!(f.fy < 0.0, "pushes back against the sideways motion");
        // The spring holds exactly what the clamp allows.
        assert!((s.deflection_lat * t.lateral_stiffness - f.fy).abs() < 1e-2);
    }

    #[test]
    fn standing_tyre_holds_a_small_force_by_static_friction() {
        let t = seed_front();
        let mut s = TyreState {
            deflection_lat: 0.004,
            ..TyreState::default()
        };
        let f = t.ring_step(
            &mut s,
            1e-3,
            PatchMotion {
                vx: 0.0,
                vy: 0.0,
                tread: 0.0,
            },
            2500.0,
            1.0,
        );
        // 4 mm of a 2.3e5 N/m spring: 920 N, well inside µ·Fz = 3500 N: held, unclamped.
        assert!((f.fy - 920.0).abs() < 1e-2);
        assert_eq!(s.deflection_lat, 0.004);
        // 2 cm would be 4600 N: more than friction can hold, so it is cut to µ·Fz.
        let mut s = TyreState {
            deflection_lat: 0.02,
            ..TyreState::default()
        };
        let f = t.ring_step(
            &mut s,
            1e-3,
            PatchMotion {
                vx: 0.0,
                vy: 0.0,
                tread: 0.0,
            },
            2500.0,
            1.0,
        );
        assert!((f.fy - 3500.0).abs() < 1e-1);
    }

    #[test]
    fn slip_is_finite_at_standstill() {
        let t = seed_front();
        let (sr, sa) = t.slip(0.0, 0.0, 0.0);
        assert_eq!((sr, sa), (0.0, 0.0));
        let (sr, _) = t.slip(0.0, 0.0, 5.0);
        assert_eq!(
            sr, 5.0,
            "spinning from rest divides by the 1 m/s floor, not by zero"
        );
    }
}
