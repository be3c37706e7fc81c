//! A state digest: FNV-1a (64 bit) over the exact bits of the simulation state.
//!
//! Two runs agree bit for bit exactly when their digests agree (up to hash collisions), so
//! tests compare digests across runs, across offsets and between native and WASM builds.

/// FNV-1a accumulator. Floats are hashed by their bit patterns, so -0.0 and 0.0 differ and
/// any NaN payload shows up.
#[derive(Clone, Copy, Debug)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }
}

impl Digest {
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.bytes(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    pub fn f32s(&mut self, vs: &[f32]) {
        for &v in vs {
            self.f32(v);
        }
    }
    pub fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digest_matches_the_published_fnv1a_vectors() {
        // Reference values of FNV-1a 64 for "" and "a".
        assert_eq!(Digest::default().finish(), 0xcbf2_9ce4_8422_2325);
        let mut d = Digest::default();
        d.bytes(b"a");
        assert_eq!(d.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn digest_tells_negative_zero_from_zero() {
        let (mut a, mut b) = (Digest::default(), Digest::default());
        a.f32(0.0);
        b.f32(-0.0);
        assert_ne!(a.finish(), b.finish());
    }
}
