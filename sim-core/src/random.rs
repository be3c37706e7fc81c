//! Seeded random numbers for the simulation (steering noise, traffic placement): ChaCha8,
//! whose stream is fixed by its seed on every platform, turned into uniform and normal
//! numbers with `libm`, so a run raced again draws the same numbers to the bit.

pub use rand_chacha::ChaCha8Rng as Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

/// A generator seeded with `seed`.
pub fn seeded(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// A uniform number in [0, 1), of 53 random bits.
pub fn uniform(rng: &mut Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A standard normal number (Box-Muller on two uniform draws).
pub fn gaussian(rng: &mut Rng) -> f64 {
    let (a, b) = (uniform(rng).max(1e-300), uniform(rng));
    libm::sqrt(-2.0 * libm::log(a)) * libm::cos(2.0 * core::f64::consts::PI * b)
}
