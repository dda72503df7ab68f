//! RaiSim's running observation normaliser (`VectorizedEnvironment.hpp`): initial count
//! 1e-4, mean 0, var 1; each batch of observations is merged in (parallel-variance formula).
//! The firmware's `Policy::normalise` applies them (`(o - mean) / sqrt(var + 1e-8)`), in
//! the rollouts' controllers as in evaluation. Statistics are kept in f64 and frozen, as f32, into the
//! weights image's `obs_mean` / `obs_var` at export.

use firmware::obs::OBS_DIM;

/// Running mean and (population) variance of raw observations, in sensor units.
#[derive(Clone, Debug, PartialEq)]
pub struct RunningNorm {
    /// Number of observations merged so far (starts at 1e-4).
    pub count: f64,
    /// Running mean.
    pub mean: [f64; OBS_DIM],
    /// Running variance.
    pub var: [f64; OBS_DIM],
}

impl Default for RunningNorm {
    fn default() -> Self {
        Self { count: 1e-4, mean: [0.0; OBS_DIM], var: [1.0; OBS_DIM] }
    }
}

impl RunningNorm {
    /// Merges a batch (no-op when empty): `delta = m_b - m`, `n = n_a + n_b`,
    /// `m += delta n_b / n`, `var = (var n_a + var_b n_b + delta^2 n_a n_b / n) / n`.
    pub fn update(&mut self, batch: &[[f32; OBS_DIM]]) {
        if batch.is_empty() {
            return;
        }
        let nb = batch.len() as f64;
        for d in 0..OBS_DIM {
            let bm = batch.iter().map(|o| o[d] as f64).sum::<f64>() / nb;
            let bv = batch.iter().map(|o| (o[d] as f64 - bm).powi(2)).sum::<f64>() / nb;
            let delta = bm - self.mean[d];
            let tot = self.count + nb;
            let m2 = self.var[d] * self.count + bv * nb + delta * delta * self.count * nb / tot;
            self.mean[d] += delta * nb / tot;
            self.var[d] = m2 / tot;
        }
        self.count += nb;
    }

    /// The statistics as the firmware stores them (f32 mean and variance).
    pub fn frozen(&self) -> ([f32; OBS_DIM], [f32; OBS_DIM]) {
        (self.mean.map(|m| m as f32), self.var.map(|v| v as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_batch_by_hand() {
        // Batch [1, 3] in dim 0: batch mean 2, var 1; prior count 1e-4, mean 0, var 1.
        // n = 2.0001; mean = 2 * 2 / 2.0001; M2 = 1e-4 + 2 + 4 * 1e-4 * 2 / 2.0001.
        let mut a = [0.0f32; OBS_DIM];
        let mut b = [0.0f32; OBS_DIM];
        a[0] = 1.0;
        b[0] = 3.0;
        let mut n = RunningNorm::default();
        n.update(&[a, b]);
        let tot = 2.0001f64;
        assert!((n.mean[0] - 4.0 / tot).abs() < 1e-12);
        let var = (1e-4 + 2.0 + 4.0 * 1e-4 * 2.0 / tot) / tot;
        assert!((n.var[0] - var).abs() < 1e-12);
        assert!((n.count - tot).abs() < 1e-12);
    }

    #[test]
    fn merging_batches_equals_one_big_batch() {
        let obs: Vec<[f32; OBS_DIM]> =
            (0..10).map(|i| core::array::from_fn(|d| ((i * 7 + d * 3) % 11) as f32 * 0.3 - 1.0)).collect();
        let mut one = RunningNorm::default();
        one.update(&obs);
        let mut two = RunningNorm::default();
        two.update(&obs[..4]);
        two.update(&obs[4..]);
        for d in 0..OBS_DIM {
            assert!((one.mean[d] - two.mean[d]).abs() < 1e-12);
            assert!((one.var[d] - two.var[d]).abs() < 1e-12);
        }
    }
}
