//! A 64-bit FNV-1a digest of `f32` bit patterns: equal digests mean bit-identical outputs
//! (host vs MCU parity, same-seed determinism).

/// Running FNV-1a (64-bit) over the little-endian bytes of the values fed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}

impl Digest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// An empty digest.
    pub const fn new() -> Self {
        Self(Self::OFFSET)
    }

    /// Feeds bytes.
    pub fn bytes(&mut self, data: &[u8]) {
        for b in data {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(Self::PRIME);
        }
    }

    /// Feeds the bit patterns of `values` (so -0.0 and 0.0, or two NaNs, differ).
    pub fn f32s(&mut self, values: &[f32]) {
        for v in values {
            self.bytes(&v.to_bits().to_le_bytes());
        }
    }

    /// The digest so far.
    pub const fn value(&self) -> u64 {
        self.0
    }
}
