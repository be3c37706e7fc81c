//! The fixed simulation clock: one tick is 1/120 s and time is an integer tick count.

/// Physics ticks per second. Rocket League's car physics runs at the same rate.
pub const TICK_HZ: u32 = 120;

/// Length of one tick, seconds.
pub const TICK_DT: f32 = 1.0 / TICK_HZ as f32;

/// Vehicle-model substeps per tick (960 Hz). The stiffest modes are the tyre's torsional
/// spring on the wheel's spin inertia (√(3·10⁴ N·m/rad / 1 kg·m²) ≈ 173 rad/s) and its
/// vertical spring on the unsprung mass (√(2·10⁵ N/m / 30 kg) ≈ 82 rad/s). Semi-implicit
/// Euler is stable for ω·h < 2 and keeps phase error small for ω·h ≲ 0.3: with 8 substeps
/// ω·h = 173/960 ≈ 0.18. Fewer substeps make the ring chatter; more only cost time.
pub const SUBSTEPS: u32 = 8;

/// Length of one vehicle-model substep, seconds.
pub const SUBSTEP_DT: f32 = TICK_DT / SUBSTEPS as f32;

/// Simulation time as a whole number of ticks since the world was created.
pub type Tick = u64;

/// Seconds since the start for a tick count (for reports; never fed back into the physics).
pub fn seconds(tick: Tick) -> f64 {
    tick as f64 / TICK_HZ as f64
}
