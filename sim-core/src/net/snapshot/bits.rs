//! The bit stream snapshots are packed into, and its zigzag Exp-Golomb codes.

/// Writes bits into bytes, least significant first.
#[derive(Clone, Debug, Default)]
pub struct BitWriter {
    bytes: Vec<u8>,
    bits: u32,
}

impl BitWriter {
    /// Appends the low `n` bits of `value` (n ≤ 32).
    pub fn write(&mut self, value: u32, n: u32) {
        debug_assert!(n <= 32 && (n == 32 || value < (1 << n)));
        for k in 0..n {
            if self.bits.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if value >> k & 1 == 1 {
                *self.bytes.last_mut().expect("pushed") |= 1 << (self.bits % 8);
            }
            self.bits += 1;
        }
    }

    /// Appends `value` as an Exp-Golomb code of order `k`: small values in few bits, any
    /// value in at most 2·(32 − k) + k + 1 bits.
    pub fn write_golomb(&mut self, value: u32, k: u32) {
        let m = (u64::from(value) >> k) + 1;
        let p = 63 - m.leading_zeros();
        self.write(0, p);
        self.write(1, 1);
        self.write((m & ((1 << p) - 1)) as u32, p);
        self.write(value & ((1u64 << k) - 1) as u32, k);
    }

    /// A signed value as a zigzag Exp-Golomb code (0, -1, 1, -2, ... in increasing length).
    pub fn write_signed(&mut self, value: i32, k: u32) {
        self.write_golomb(((value << 1) ^ (value >> 31)) as u32, k);
    }

    /// Bits written so far.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads what a [`BitWriter`] wrote; reading past the end is an error, not a panic.
#[derive(Clone, Debug)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    bit: usize,
}

impl<'a> BitReader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        BitReader { bytes, bit: 0 }
    }

    pub fn read(&mut self, n: u32) -> Option<u32> {
        let mut value = 0;
        for k in 0..n {
            let byte = *self.bytes.get(self.bit / 8)?;
            value |= u32::from(byte >> (self.bit % 8) & 1) << k;
            self.bit += 1;
        }
        Some(value)
    }

    /// Reads a [`BitWriter::write_golomb`] code; `None` past the end or for a code no
    /// 32-bit value has.
    pub fn read_golomb(&mut self, k: u32) -> Option<u32> {
        let mut p = 0;
        while self.read(1)? == 0 {
            p += 1;
            if p > 32 - k {
                return None;
            }
        }
        let m = (1u64 << p) | u64::from(self.read(p)?);
        let value = ((m - 1) << k) | u64::from(self.read(k)?);
        u32::try_from(value).ok()
    }

    pub fn read_signed(&mut self, k: u32) -> Option<i32> {
        let z = self.read_golomb(k)?;
        Some((z >> 1) as i32 ^ -((z & 1) as i32))
    }
}
