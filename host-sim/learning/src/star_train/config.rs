//! The mask trainer's hyper-parameters (Algorithm 1 and the paper's STAR settings).

use firmware::attack::star::{MaskSampling, StarParams, StarTarget};
use firmware::attack::{BudgetSpec, BudgetUnit};

use crate::onpolicy::PpoHyper;
use crate::ppo::gae::GaeParams;
use crate::ppo::PpoError;

/// Everything that fixes a mask-training run (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct StarConfig {
    /// The shared PPO hyperparameters. GAE lambda is 0.95 by default; the paper's 1
    /// (Monte-Carlo returns bootstrapped at the rollout's end) leaves each mask dimension's
    /// gradient too noisy to follow (module docs).
    pub ppo: PpoHyper,
    /// Entropy coefficient alpha (the adversary minimises `alpha (H(nu) + H(mu (+) nu))`).
    pub alpha: f32,
    /// Weight of the value MSE in the loss.
    pub value_coef: f32,
    /// Output scale of the value function: `V(s) = value_scale * v(s)` (return units); the
    /// default `1 / (1 - gamma)` = 500 lets the network predict a mean reward per step, of
    /// order 1, instead of returns of order 100 that Adam at lr 3e-4 would need thousands of
    /// steps to reach.
    pub value_scale: f32,
    /// Adam learning rate.
    pub lr: f32,
    /// Global-norm clip of each part's gradient (mask network, value function).
    pub max_grad_norm: f32,
    /// Budget (L-infinity per dimension), in `eps_unit`.
    pub eps: f32,
    /// The unit of `eps`: raw sensor units or normalised observation units.
    pub eps_unit: BudgetUnit,
    /// Sigmoid temperature T.
    pub temperature: f32,
    /// Weight of the selected dimensions in `M_soft`.
    pub beta: f32,
    /// Scale of the Gaussian offset of the gradient point (normalised units).
    pub noise_scale: f32,
    /// Adversary reward for a victim fall (the victim's terminal reward, negated).
    pub fall_penalty: f32,
    /// Seed of the networks, the attack RNGs and the episode starts.
    pub seed: u64,
}

impl Default for StarConfig {
    /// The paper's values (lr 3e-4, alpha 2e-4, gamma 0.998, T 1, beta 0.75, sigma 1e-4) but
    /// GAE lambda 0.95 (the paper: 1), ANYmal's eps 0.1 in raw sensor units, 16 envs x 400
    /// steps, 4 epochs x 4 minibatches.
    fn default() -> Self {
        Self {
            ppo: PpoHyper::with(16, 0.998),
            alpha: 2e-4,
            value_coef: 0.5,
            value_scale: 500.0,
            lr: 3e-4,
            max_grad_norm: 0.5,
            eps: 0.1,
            eps_unit: BudgetUnit::Raw,
            temperature: 1.0,
            beta: 0.75,
            noise_scale: 1e-4,
            fall_penalty: 10.0,
            seed: 1,
        }
    }
}

fn check(ok: bool, what: &str) -> Result<(), PpoError> {
    if ok {
        Ok(())
    } else {
        Err(PpoError::Config(what.into()))
    }
}

impl StarConfig {
    /// GAE's parameters.
    pub fn gae(&self) -> GaeParams {
        self.ppo.gae()
    }

    /// The firmware STAR step's parameters (sampled masks, as in training).
    pub fn star_params(&self) -> StarParams {
        StarParams {
            temperature: self.temperature,
            beta: self.beta,
            noise_scale: self.noise_scale,
            sampling: MaskSampling::Sample,
            target: StarTarget::MeanAction,
        }
    }

    /// The budget as stated.
    pub fn budget(&self) -> BudgetSpec {
        BudgetSpec::new(self.eps, self.eps_unit)
    }

    /// Checks every value's range (the shared group's: [`PpoHyper::validate`]).
    pub fn validate(&self) -> Result<(), PpoError> {
        self.ppo.validate()?;
        let nonneg = |x: f32| x.is_finite() && x >= 0.0;
        check(nonneg(self.alpha) && nonneg(self.value_coef), "alpha and value_coef must be >= 0")?;
        check(self.value_scale.is_finite() && self.value_scale > 0.0, "value_scale must be > 0")?;
        check(self.lr.is_finite() && self.lr > 0.0, "lr must be > 0")?;
        check(self.max_grad_norm.is_finite() && self.max_grad_norm > 0.0, "max_grad_norm must be > 0")?;
        check(nonneg(self.eps) && nonneg(self.noise_scale), "eps and noise_scale must be >= 0")?;
        check(self.temperature.is_finite() && self.temperature > 0.0, "temperature must be > 0")?;
        check(self.beta.is_finite() && self.beta > 0.5 && self.beta <= 1.0, "beta must be in (0.5, 1]")?;
        check(self.fall_penalty.is_finite(), "fall_penalty must be finite")
    }
}
