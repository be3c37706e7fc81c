//! Driver aids, as a car's electronics would apply them between the driver's pedals and the
//! car: anti-lock brakes ease a wheel's brake as it locks, traction control eases the
//! throttle as a driven wheel spins, and the automatic picks the gear.
//!
//! Each reads only the car's own state: ABS each wheel's slip ratio each substep, traction
//! control the driven wheels' at the start of the tick, the automatic the gearbox; so the
//! aids are as deterministic as the rest of the model: a replay of a car with aids, or a
//! server predicting one, gets the same tick. Which
//! aids a car has is a setting changed between ticks (a race notes it as a change, see
//! [`crate::race::CarChange::Aids`]).

use serde::{Deserialize, Serialize};

/// Which aids a car drives with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Aids {
    /// Anti-lock brakes: a wheel locking under the foot brake has its brake eased (the
    /// handbrake is left alone).
    pub abs: bool,
    /// Traction control: the throttle is eased while a driven wheel spins.
    pub traction: bool,
    /// The gearbox shifts by itself (as a blueprint's `autogears` says when no one chose).
    pub automatic: bool,
}

impl Aids {
    /// Every aid on: what a player on a keyboard starts with.
    pub const ALL: Aids = Aids {
        abs: true,
        traction: true,
        automatic: true,
    };
}

/// How the aids act. Slips are in units of the tyre's own longitudinal peak slip (its
/// `SlipPeakLong`), so one tuning suits tyres of any stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AidTuning {
    /// Braking slip at which ABS begins to ease a wheel's brake, in peak slips. Raising it
    /// lets the tyre slide further past its peak before the brake eases.
    pub abs_from: f32,
    /// Further braking slip over which ABS eases the brake to nothing, in peak slips.
    /// Raising it eases more gently (the wheel slides further).
    pub abs_band: f32,
    /// Driven wheel slip at which traction control begins to ease the throttle, in peak
    /// slips. Raising it allows more wheelspin.
    pub traction_from: f32,
    /// Further slip over which traction control closes the throttle, in peak slips.
    pub traction_band: f32,
    /// Below this speed over the road ABS lets the wheels lock, m/s, so that a car can be
    /// held still on its brakes.
    pub abs_min_speed: f32,
}

impl Default for AidTuning {
    fn default() -> Self {
        AidTuning {
            abs_from: 1.0,
            abs_band: 1.0,
            traction_from: 1.0,
            traction_band: 1.0,
            abs_min_speed: 2.0,
        }
    }
}

impl AidTuning {
    /// The share of its foot brake (0 to 1) a wheel keeps under ABS at `slip` (its slip
    /// ratio, negative braking) with a tyre peaking at `peak`, the car at `speed` m/s.
    pub fn brake_share(&self, slip: f32, peak: f32, speed: f32) -> f32 {
        if speed.abs() < self.abs_min_speed {
            return 1.0;
        }
        let past = -slip / peak.max(1e-3) - self.abs_from;
        (1.0 - past / self.abs_band.max(1e-3)).clamp(0.0, 1.0)
    }

    /// The share of the driver's throttle (0 to 1) traction control keeps with its most
    /// spinning driven wheel at `slip`, its tyre peaking at `peak`.
    pub fn throttle_share(&self, slip: f32, peak: f32) -> f32 {
        let past = slip / peak.max(1e-3) - self.traction_from;
        (1.0 - past / self.traction_band.max(1e-3)).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abs_eases_a_locking_wheel_and_leaves_a_rolling_one() {
        let t = AidTuning::default();
        // A tyre peaking at 0.15 slip: up to it the brake is whole, at twice it nothing.
        assert_eq!(t.brake_share(-0.05, 0.15, 20.0), 1.0);
        assert_eq!(t.brake_share(-0.15, 0.15, 20.0), 1.0);
        assert!((t.brake_share(-0.225, 0.15, 20.0) - 0.5).abs() < 1e-5);
        assert_eq!(t.brake_share(-0.3, 0.15, 20.0), 0.0);
        assert_eq!(t.brake_share(-1.0, 0.15, 20.0), 0.0);
        // Wheelspin is not ABS's business; nor a locked wheel of a car almost stopped.
        assert_eq!(t.brake_share(0.5, 0.15, 20.0), 1.0);
        assert_eq!(t.brake_share(-1.0, 0.15, 1.0), 1.0);
    }

    #[test]
    fn traction_control_closes_the_throttle_as_the_wheel_spins() {
        let t = AidTuning::default();
        assert_eq!(t.throttle_share(0.1, 0.12), 1.0);
        assert!((t.throttle_share(0.18, 0.12) - 0.5).abs() < 1e-5);
        assert_eq!(t.throttle_share(0.5, 0.12), 0.0);
        assert_eq!(t.throttle_share(-0.5, 0.12), 1.0);
    }
}
