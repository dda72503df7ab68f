//! PPO hyperparameters (raisimGymTorch `rsg_anymal` runner and `ppo.py`; deviations noted).

use super::adaptive_lr::KlSchedule;
use super::error::PpoError;
use super::gae::GaeParams;
use crate::onpolicy::PpoHyper;

/// Everything that fixes a training run (the checkpoint stores it; `--resume` reuses it).
#[derive(Clone, Debug, PartialEq)]
pub struct PpoConfig {
    /// The shared PPO hyperparameters: 100 envs x 400 steps, 4 epochs x 4 minibatches,
    /// lambda 0.95, clip 0.2 (also the value clip), and gamma 0.996 (raisimGymTorch's
    /// runner), not the paper's 0.998: its horizon 1/(1-gamma) = 250 steps (2.5 s) fits
    /// inside the 400-step rollout, so the bootstrap at the rollout cut carries less weight;
    /// `--gamma 0.998` gives the paper's.
    pub ppo: PpoHyper,
    /// Value loss coefficient (0.5).
    pub value_coef: f32,
    /// Global gradient-norm limit (0.5).
    pub max_grad_norm: f32,
    /// Initial Adam learning rate (5e-4).
    pub lr: f32,
    /// Adaptive learning-rate schedule (desired KL 0.01).
    pub schedule: KlSchedule,
    /// Initial action std, network output units (1.0).
    pub init_std: f32,
    /// Floor of the action std after each update (0.2).
    pub min_std: f32,
    /// Added to the reward of a step that ends in a fall (-10).
    pub terminal_reward: f32,
    /// Seed of the initial weights, the action noise and the episode starts.
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            ppo: PpoHyper::with(100, 0.996),
            value_coef: 0.5,
            max_grad_norm: 0.5,
            lr: 5e-4,
            schedule: KlSchedule::default(),
            init_std: 1.0,
            min_std: 0.2,
            terminal_reward: -10.0,
            seed: 1,
        }
    }
}

impl PpoConfig {
    /// GAE's parameters.
    pub fn gae(&self) -> GaeParams {
        self.ppo.gae()
    }

    /// Checks ranges: the shared group's ([`PpoHyper::validate`]), rates in range.
    pub fn validate(&self) -> Result<(), PpoError> {
        self.ppo.validate()?;
        let bad = |m: &str| Err(PpoError::Config(m.to_string()));
        let positive = [self.max_grad_norm, self.lr, self.init_std, self.min_std];
        if positive.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return bad("max_grad_norm, lr, init_std and min_std must be positive");
        }
        if !self.value_coef.is_finite() || !self.terminal_reward.is_finite() {
            return bad("value_coef and terminal_reward must be finite");
        }
        Ok(())
    }
}
