//! CSimpleEngine (seed 3.8.4): output torque from a full-throttle and a zero-throttle curve,
//! interpolated by throttle, with an idle governor and a rev limiter.

use crate::blueprint::EngineBlueprint;
use crate::curve::Curve;

/// Engine constants, built from an `<Engine>` blueprint.
#[derive(Clone, Debug)]
pub struct Engine {
    full: Curve,
    zero: Curve,
    /// Spin inertia of crank and flywheel, kg·m².
    pub inertia: f32,
    /// Target speed of the idle governor, rad/s.
    pub idle_speed: f32,
    /// Rev limiter: fuel is cut above this speed, rad/s.
    pub max_speed: f32,
    /// Throttle the governor needs to hold idle speed unloaded.
    idle_throttle: f32,
    /// Idle governor gain, throttle per rad/s below idle. Raising it holds idle more tightly
    /// under load; too high and the idle hunts.
    pub governor_gain: f32,
}

impl Engine {
    pub fn new(bp: &EngineBlueprint) -> Self {
        let full = Curve::new(bp.full_throttle.clone());
        let zero = Curve::new(bp.zero_throttle.clone());
        let (f, z) = (full.eval(bp.idle_speed), zero.eval(bp.idle_speed));
        let idle_throttle = if f > z {
            (-z / (f - z)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Engine {
            full,
            zero,
            inertia: bp.inertia,
            idle_speed: bp.idle_speed,
            max_speed: bp.max_speed,
            idle_throttle,
            governor_gain: 0.02,
        }
    }

    /// Torque at `speed` (rad/s) and `throttle` in [0, 1]: the zero-throttle curve plus
    /// `throttle` of the way to the full-throttle curve (seed 3.8.4).
    pub fn torque(&self, speed: f32, throttle: f32) -> f32 {
        let z = self.zero.eval(speed);
        z + throttle * (self.full.eval(speed) - z)
    }

    /// The throttle the engine actually gets: the driver's, raised by the idle governor
    /// below idle and cut to zero above the rev limiter.
    pub fn effective_throttle(&self, speed: f32, driver: f32) -> f32 {
        if speed >= self.max_speed {
            return 0.0;
        }
        let governor =
            (self.idle_throttle + self.governor_gain * (self.idle_speed - speed)).clamp(0.0, 1.0);
        driver.max(governor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blueprint::{default_full_curve, default_zero_curve};

    fn seed_engine() -> Engine {
        Engine::new(&EngineBlueprint {
            torque: 700.0,
            max_speed: 700.0,
            idle_speed: 84.0,
            inertia: 0.2,
            full_throttle: default_full_curve(700.0, 700.0),
            zero_throttle: default_zero_curve(700.0, 700.0),
        })
    }

    #[test]
    fn torque_interpolates_between_the_two_curves_by_throttle() {
        let e = seed_engine();
        // At 0.6 · maxspeed the full curve peaks at 700 N·m; the zero curve is
        // -0.04·700 + (0.6-0.12)/(1-0.12) · (-0.12·700) = -28 - 45.82 = -73.82 N·m.
        let zero = -28.0 - (0.48 / 0.88) * 84.0;
        assert!((e.torque(420.0, 1.0) - 700.0).abs() < 1e-3);
        assert!((e.torque(420.0, 0.0) - zero).abs() < 1e-3);
        assert!((e.torque(420.0, 0.25) - (zero + 0.25 * (700.0 - zero))).abs() < 1e-3);
    }

    #[test]
    fn governor_holds_idle_and_limiter_cuts_fuel() {
        let e = seed_engine();
        // Unloaded at idle the governor's throttle makes zero net torque.
        let u = e.effective_throttle(84.0, 0.0);
        assert!(e.torque(84.0, u).abs() < 1e-3);
        // Below idle it opens further; above the limiter nothing gets through.
        assert!(e.effective_throttle(70.0, 0.0) > u);
        assert_eq!(e.effective_throttle(701.0, 1.0), 0.0);
        assert_eq!(e.effective_throttle(300.0, 0.7), 0.7);
    }
}
