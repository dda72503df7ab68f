//! The firmware's random numbers: xoshiro128++ (32-bit words, fast on a Cortex-M4) from
//! `rand_xoshiro`, with uniform, Gaussian and Bernoulli samples computed through `libm`
//! so that the host and the MCU draw the same bits. The Gaussian's cosine is
//! `rng::turn_cos`'s: `libm::cosf`'s bits in single precision only (libm's own runs in `f64`,
//! which a Cortex-M4F emulates in software).

use rand_core::{Infallible, Rng, SeedableRng, TryRng};
use rand_xoshiro::Xoshiro128PlusPlus;

mod turn_cos;

/// A seeded generator; its whole state is 16 bytes ([`FirmwareRng::state`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FirmwareRng {
    inner: Xoshiro128PlusPlus,
}

impl FirmwareRng {
    /// A generator seeded from a `u64` (SplitMix64 expansion, as `rand_xoshiro`).
    pub fn seed_from_u64(seed: u64) -> Self {
        Self { inner: Xoshiro128PlusPlus::seed_from_u64(seed) }
    }

    /// The full state, for checkpoints; [`FirmwareRng::from_state`] restores it exactly.
    pub fn state(&self) -> [u8; 16] {
        self.inner.state()
    }

    /// Restores a generator from [`FirmwareRng::state`].
    pub fn from_state(state: [u8; 16]) -> Self {
        Self { inner: Xoshiro128PlusPlus::from_seed(state) }
    }

    /// Uniform in `[0, 1)`, 24 random bits.
    pub fn uniform(&mut self) -> f32 {
        (self.inner.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Uniform in `[-1, 1)`.
    pub fn uniform_symmetric(&mut self) -> f32 {
        2.0 * self.uniform() - 1.0
    }

    /// Standard normal sample (Box-Muller; one sample per two uniforms, no hidden cache so
    /// that the stream position is a pure function of the number of calls).
    pub fn gaussian(&mut self) -> f32 {
        // 1 - u is in (0, 1], so the log is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        libm::sqrtf(-2.0 * libm::logf(u1)) * turn_cos::cos_turn(u2)
    }

    /// `true` with probability `p` (clamped to [0, 1]; NaN counts as 0).
    pub fn bernoulli(&mut self, p: f32) -> bool {
        self.uniform() < p
    }
}

impl TryRng for FirmwareRng {
    type Error = Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.inner.next_u32())
    }
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.inner.next_u64())
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        self.inner.fill_bytes(dst);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trip_continues_the_stream() {
        let mut a = FirmwareRng::seed_from_u64(7);
        a.gaussian();
        let mut b = FirmwareRng::from_state(a.state());
        for _ in 0..100 {
            assert_eq!(a.next_u32(), b.next_u32());
        }
    }

    #[test]
    fn samples_have_the_right_moments() {
        let mut r = FirmwareRng::seed_from_u64(1);
        let n = 20_000;
        let (mut s, mut s2, mut u) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let g = r.gaussian() as f64;
            s += g;
            s2 += g * g;
            u += r.uniform() as f64;
        }
        let n = n as f64;
        assert!((s / n).abs() < 0.03, "mean {}", s / n);
        assert!((s2 / n - 1.0).abs() < 0.05, "var {}", s2 / n);
        assert!((u / n - 0.5).abs() < 0.01);
    }
}
