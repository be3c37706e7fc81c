//! Clutch, differential and the wheels' spin: the rotating parts between engine and tyres.
//!
//! Each substep the free spin of every part is advanced by its own torques, then the
//! couplings (clutch, brakes, limited-slip differential) are solved as velocity constraints
//! whose impulses are capped by their friction torque, a few projected Gauss-Seidel passes
//! in all. A closed clutch or a held brake therefore locks exactly, with no chatter and no
//! creep at standstill, and slips as soon as its torque is exceeded.

use crate::blueprint::{ClutchBlueprint, DifferentialBlueprint};

/// Gauss-Seidel passes over the couplings per substep. Three converge a locked clutch plus
/// four brakes to well under 0.1 % in the cases tested; raising it costs time linearly.
pub const SOLVER_PASSES: u32 = 4;

/// The automatic clutch.
#[derive(Clone, Debug)]
pub struct Clutch {
    /// Friction torque when fully closed, N·m.
    pub max_torque: f32,
    /// Engine speed of full engagement, rad/s.
    pub engage_speed: f32,
}

impl Clutch {
    pub fn new(bp: &ClutchBlueprint) -> Self {
        Clutch {
            max_torque: bp.max_torque,
            engage_speed: bp.engage_speed,
        }
    }

    /// How far the automatic clutch is closed, in [0, 1]: open at idle (so the car can stand
    /// in gear with the engine idling), closing linearly up to `engage_speed`.
    pub fn engagement(&self, engine_speed: f32, idle_speed: f32) -> f32 {
        ((engine_speed - idle_speed) / (self.engage_speed - idle_speed).max(1.0)).clamp(0.0, 1.0)
    }
}

/// The differential on the driven wheels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Differential {
    Open,
    LimitedSlip { preload: f32, lock_ratio: f32 },
    Locked,
}

impl Differential {
    pub fn new(bp: &DifferentialBlueprint) -> Self {
        match *bp {
            DifferentialBlueprint::Open => Differential::Open,
            DifferentialBlueprint::LimitedSlip {
                preload,
                lock_ratio,
            } => Differential::LimitedSlip {
                preload,
                lock_ratio,
            },
            DifferentialBlueprint::Locked => Differential::Locked,
        }
    }
}

/// A differential's locking law as the spin solver's passes read it, with the limited-slip
/// constants as plain numbers (zero for the other kinds). Read from the enum inside the
/// loop, the law was evaluated whatever the kind (the optimizer's speculation), on an open
/// differential's undefined payload: as a subnormal, that sent every pass through
/// microcode, a third of a race tick.
#[derive(Clone, Copy)]
struct Locking {
    preload: f32,
    lock_ratio: f32,
    open: bool,
    locked: bool,
}

impl Locking {
    fn of(differential: Differential) -> Self {
        let (preload, lock_ratio) = match differential {
            Differential::LimitedSlip {
                preload,
                lock_ratio,
            } => (preload, lock_ratio),
            Differential::Open | Differential::Locked => (0.0, 0.0),
        };
        Locking {
            preload,
            lock_ratio,
            open: differential == Differential::Open,
            locked: differential == Differential::Locked,
        }
    }

    /// Torque the differential can pass from one side to the other, N·m, with `input`
    /// N·m coming in from the gearbox. `None`: unlimited (locked).
    fn torque(&self, input: f32) -> Option<f32> {
        if self.locked {
            None
        } else if self.open {
            Some(0.0)
        } else {
            Some(self.preload + self.lock_ratio * input.abs())
        }
    }
}

/// One wheel as the spin solver sees it.
#[derive(Clone, Copy, Debug, Default)]
pub struct SpinWheel {
    /// Spin speed, rad/s, positive rolling forward.
    pub omega: f32,
    /// Spin inertia, kg·m².
    pub inertia: f32,
    /// Torque from the tyre and anything else that is not a coupling, N·m.
    pub torque: f32,
    /// Friction torque of brakes and rolling resistance, N·m (acts toward zero spin).
    pub brake: f32,
    /// Share of the drive torque, normalized over the driven wheels (0: not driven).
    pub drive_share: f32,
}

/// What the clutch passed this substep, for telemetry and the gearbox.
#[derive(Clone, Copy, Debug, Default)]
pub struct SpinResult {
    /// Mean torque through the clutch, N·m (positive drives the car forward in gear).
    pub clutch_torque: f32,
}

/// Advances engine and wheel spin by `h` seconds.
///
/// `engine_torque` is the engine's own torque; `ratio` the overall gearbox ratio (0 in
/// neutral); `clutch_capacity` the clutch's present friction torque; `pairs` the driven
/// wheels joined by the differential (indices into `wheels`).
#[allow(clippy::too_many_arguments)]
pub fn solve_spin(
    h: f32,
    engine_omega: &mut f32,
    engine_inertia: f32,
    engine_torque: f32,
    ratio: f32,
    clutch_capacity: f32,
    differential: Differential,
    pairs: &[(usize, usize)],
    wheels: &mut [SpinWheel],
) -> SpinResult {
    *engine_omega += h * engine_torque / engine_inertia;
    for w in wheels.iter_mut() {
        w.omega += h * w.torque / w.inertia;
    }
    let locking = Locking::of(differential);
    let clutch_on = ratio != 0.0 && clutch_capacity > 0.0;
    let inv_mass_clutch = 1.0 / engine_inertia
        + ratio
            * ratio
            * wheels
                .iter()
                .map(|w| w.drive_share * w.drive_share / w.inertia)
                .sum::<f32>();
    let mut clutch_impulse = 0.0f32;
    let mut brake_impulse = [0.0f32; 8];
    let mut diff_impulse = [0.0f32; 4];
    for _ in 0..SOLVER_PASSES {
        if clutch_on {
            let shaft: f32 = wheels.iter().map(|w| w.drive_share * w.omega).sum();
            let error = *engine_omega - ratio * shaft;
            let limit = h * clutch_capacity;
            let total = (clutch_impulse + error / inv_mass_clutch).clamp(-limit, limit);
            let delta = total - clutch_impulse;
            clutch_impulse = total;
            *engine_omega -= delta / engine_inertia;
            for w in wheels.iter_mut() {
                w.omega += ratio * w.drive_share * delta / w.inertia;
            }
        }
        let input = (clutch_impulse / h * ratio).abs();
        for (k, &(a, b)) in pairs.iter().enumerate().take(diff_impulse.len()) {
            let limit = locking.torque(input).map_or(f32::INFINITY, |t| h * t);
            if limit == 0.0 {
                continue;
            }
            let (wa, wb) = (wheels[a], wheels[b]);
            let m = 1.0 / (1.0 / wa.inertia + 1.0 / wb.inertia);
            let total = (diff_impulse[k] + (wa.omega - wb.omega) * m).clamp(-limit, limit);
            let delta = total - diff_impulse[k];
            diff_impulse[k] = total;
            wheels[a].omega -= delta / wa.inertia;
            wheels[b].omega += delta / wb.inertia;
        }
        for (w, acc) in wheels.iter_mut().zip(brake_impulse.iter_mut()) {
            let limit = h * w.brake;
            let total = (*acc + w.omega * w.inertia).clamp(-limit, limit);
            let delta = total - *acc;
            *acc = total;
            w.omega -= delta / w.inertia;
        }
    }
    *engine_omega = engine_omega.max(0.0);
    SpinResult {
        clutch_torque: clutch_impulse / h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wheel(omega: f32, share: f32) -> SpinWheel {
        SpinWheel {
            omega,
            inertia: 1.0,
            torque: 0.0,
            brake: 0.0,
            drive_share: share,
        }
    }

    #[test]
    fn closed_clutch_locks_engine_to_the_wheels_through_the_ratio() {
        // Engine 0.2 kg·m² at 300 rad/s, two free wheels of 1 kg·m² at rest, ratio 10.
        // Angular momentum seen at the engine is kept: the wheels weigh Σ I / r² there.
        let mut e = 300.0;
        let mut ws = [wheel(0.0, 0.5), wheel(0.0, 0.5)];
        solve_spin(
            1e-3,
            &mut e,
            0.2,
            0.0,
            10.0,
            1e9,
            Differential::Open,
            &[(0, 1)],
            &mut ws,
        );
        // Effective inertia of the wheels at the engine: Σ I / r² = 2 / 100 = 0.02.
        let expected = 0.2 * 300.0 / (0.2 + 0.02);
        assert!((e - expected).abs() < 1e-2, "{e} vs {expected}");
        assert!((ws[0].omega - expected / 10.0).abs() < 1e-3);
    }

    #[test]
    fn slipping_clutch_passes_only_its_capacity() {
        let mut e = 300.0;
        let mut ws = [wheel(0.0, 0.5), wheel(0.0, 0.5)];
        let h = 1e-3;
        let r = solve_spin(
            h,
            &mut e,
            0.2,
            0.0,
            10.0,
            100.0,
            Differential::Open,
            &[(0, 1)],
            &mut ws,
        );
        assert!((r.clutch_torque - 100.0).abs() < 1e-3);
        // 100 N·m for 1 ms slows the engine by 0.5 rad/s and gives each wheel
        // 10 · 0.5 · 0.1 N·m·s = 0.5 rad/s.
        assert!((e - 299.5).abs() < 1e-4);
        assert!((ws[0].omega - 0.5).abs() < 1e-4);
    }

    #[test]
    fn brake_stops_a_wheel_exactly_and_holds_it_without_reversing() {
        let mut e = 0.0;
        let mut ws = [SpinWheel {
            omega: 0.05,
            brake: 1000.0,
            torque: 30.0,
            ..wheel(0.0, 0.0)
        }];
        for _ in 0..100 {
            solve_spin(
                1e-3,
                &mut e,
                0.2,
                0.0,
                0.0,
                0.0,
                Differential::Open,
                &[],
                &mut ws,
            );
            assert_eq!(ws[0].omega, 0.0);
        }
        // A torque above the brake's capacity turns the wheel: (1200 - 1000) N·m for 1 ms.
        ws[0].torque = 1200.0;
        solve_spin(
            1e-3,
            &mut e,
            0.2,
            0.0,
            0.0,
            0.0,
            Differential::Open,
            &[],
            &mut ws,
        );
        assert!((ws[0].omega - 0.2).abs() < 1e-5);
    }

    #[test]
    fn open_differential_lets_the_sides_differ_and_locked_one_does_not() {
        for (diff, same) in [(Differential::Open, false), (Differential::Locked, true)] {
            let mut e = 0.0;
            let mut ws = [wheel(10.0, 0.5), wheel(20.0, 0.5)];
            solve_spin(1e-3, &mut e, 0.2, 0.0, 0.0, 0.0, diff, &[(0, 1)], &mut ws);
            assert_eq!((ws[0].omega - ws[1].omega).abs() < 1e-4, same, "{diff:?}");
            assert!(
                (ws[0].omega + ws[1].omega - 30.0).abs() < 1e-4,
                "momentum kept"
            );
        }
    }

    #[test]
    fn limited_slip_differential_passes_its_preload_plus_lock_ratio() {
        // No drive input: only the 50 N·m preload acts between sides 10 rad/s apart, for
        // 1 ms on 1 kg·m² wheels: each side moves 0.05 rad/s toward the other.
        let lsd = Differential::LimitedSlip {
            preload: 50.0,
            lock_ratio: 0.3,
        };
        let mut e = 0.0;
        let mut ws = [wheel(10.0, 0.5), wheel(20.0, 0.5)];
        solve_spin(1e-3, &mut e, 0.2, 0.0, 0.0, 0.0, lsd, &[(0, 1)], &mut ws);
        assert!((ws[0].omega - 10.05).abs() < 1e-4 && (ws[1].omega - 19.95).abs() < 1e-4);
        // With 100 N·m coming through a slipping clutch at ratio 10, the input is 1000 N·m
        // and the locking torque 50 + 0.3 · 1000 = 350 N·m: 0.35 rad/s of the gap closes
        // per side; an open differential closes none of it.
        for (diff, closed) in [(lsd, 0.35), (Differential::Open, 0.0)] {
            let mut e = 1000.0;
            let mut ws = [wheel(10.0, 0.5), wheel(20.0, 0.5)];
            solve_spin(
                1e-3,
                &mut e,
                0.2,
                0.0,
                10.0,
                100.0,
                diff,
                &[(0, 1)],
                &mut ws,
            );
            let gap = ws[1].omega - ws[0].omega;
            assert!(
                (gap - (10.0 - 2.0 * closed)).abs() < 1e-3,
                "{diff:?}: gap {gap}"
            );
        }
    }

    #[test]
    fn automatic_clutch_is_open_at_idle_and_closed_at_engage_speed() {
        let c = Clutch {
            max_torque: 1000.0,
            engage_speed: 270.0,
        };
        assert_eq!(c.engagement(84.0, 84.0), 0.0);
        assert!((c.engagement(177.0, 84.0) - 0.5).abs() < 1e-6);
        assert_eq!(c.engagement(400.0, 84.0), 1.0);
    }
}
