//! raisimGymTorch's adaptive learning rate: per minibatch, before the gradient step, from
//! the mean KL between the rollout policy and the current one.

/// Bounds and target of the schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KlSchedule {
    /// Desired mean KL per sample (0.01).
    pub desired_kl: f32,
    /// Smallest learning rate (1e-5).
    pub min_lr: f32,
    /// Largest learning rate (1e-2).
    pub max_lr: f32,
    /// Factor of each change (1.2).
    pub factor: f32,
}

impl Default for KlSchedule {
    fn default() -> Self {
        Self { desired_kl: 0.01, min_lr: 1e-5, max_lr: 1e-2, factor: 1.2 }
    }
}

impl KlSchedule {
    /// `kl > 2 d`: `lr / 1.2` (at least `min_lr`); `0 < kl < d / 2`: `lr * 1.2` (at most
    /// `max_lr`); otherwise unchanged (a non-finite KL changes nothing).
    pub fn adapt(&self, lr: f32, kl: f32) -> f32 {
        if kl > self.desired_kl * 2.0 {
            (lr / self.factor).max(self.min_lr)
        } else if kl < self.desired_kl / 2.0 && kl > 0.0 {
            (lr * self.factor).min(self.max_lr)
        } else {
            lr
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_by_hand() {
        let s = KlSchedule::default();
        assert!((s.adapt(1.2e-3, 0.03) - 1e-3).abs() < 1e-9);
        assert!((s.adapt(1e-3, 0.001) - 1.2e-3).abs() < 1e-9);
        assert_eq!(s.adapt(1e-3, 0.01), 1e-3);
        assert_eq!(s.adapt(1e-3, 0.0), 1e-3);
        assert_eq!(s.adapt(1e-3, f32::NAN), 1e-3);
        assert_eq!(s.adapt(1e-5, 1.0), 1e-5);
        assert_eq!(s.adapt(1e-2, 1e-4), 1e-2);
    }
}
