//! The adversary trainer's hyper-parameters.

use firmware::attack::{BudgetSpec, BudgetUnit};

use super::kind::AdversaryKind;
use crate::onpolicy::PpoHyper;
use crate::ppo::gae::GaeParams;
use crate::ppo::PpoError;

/// Everything that fixes an adversary-training run (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct AdvConfig {
    /// Which learned attack.
    pub kind: AdversaryKind,
    /// PA-AD's realiser steps per tick (unused by the optimal attack).
    pub realiser_steps: u32,
    /// The shared PPO hyperparameters.
    pub ppo: PpoHyper,
    /// Weight of the Gaussian's entropy bonus (`- entropy_coef * sum ln sigma` in the loss).
    pub entropy_coef: f32,
    /// Weight of the value MSE in the loss.
    pub value_coef: f32,
    /// Output scale of the value function, `V = value_scale * v` (return units).
    pub value_scale: f32,
    /// Adam learning rate.
    pub lr: f32,
    /// Global-norm clip of each part's gradient (head and std; value function).
    pub max_grad_norm: f32,
    /// The head's initial std (network output units).
    pub init_std: f32,
    /// Floor of the std after each update.
    pub min_std: f32,
    /// Budget (L-infinity per dimension), in `eps_unit`.
    pub eps: f32,
    /// The unit of `eps`.
    pub eps_unit: BudgetUnit,
    /// Adversary reward for a victim fall (the victim's terminal reward, negated).
    pub fall_penalty: f32,
    /// Seed of the networks, the attack RNGs and the episode starts.
    pub seed: u64,
}

impl AdvConfig {
    /// The defaults for `kind`: 16 envs x 400 steps, 4 epochs x 4 minibatches, lr 3e-4,
    /// gamma 0.99, lambda 0.95, clip 0.2, no entropy bonus, std 0.5 floored at 0.05, fall
    /// penalty 10 (the victim's terminal reward), ANYmal's eps 0.1 in raw units, PA-AD with
    /// 10 realiser steps.
    pub fn new(kind: AdversaryKind) -> Self {
        Self {
            kind,
            realiser_steps: 10,
            ppo: PpoHyper::with(16, 0.99),
            entropy_coef: 0.0,
            value_coef: 0.5,
            value_scale: 100.0,
            lr: 3e-4,
            max_grad_norm: 0.5,
            init_std: 0.5,
            min_std: 0.05,
            eps: 0.1,
            eps_unit: BudgetUnit::Raw,
            fall_penalty: 10.0,
            seed: 1,
        }
    }

    /// GAE's parameters.
    pub fn gae(&self) -> GaeParams {
        self.ppo.gae()
    }

    /// The budget as stated.
    pub fn budget(&self) -> BudgetSpec {
        BudgetSpec::new(self.eps, self.eps_unit)
    }

    /// Checks every value's range (the shared group's: [`PpoHyper::validate`]).
    pub fn validate(&self) -> Result<(), PpoError> {
        let check = |ok: bool, what: &str| if ok { Ok(()) } else { Err(PpoError::Config(what.into())) };
        self.ppo.validate()?;
        let max = firmware::attack::MAX_ATTACK_STEPS;
        check((1..=max).contains(&self.realiser_steps), "realiser steps must be in 1..=100")?;
        let positive = |x: f32| x.is_finite() && x > 0.0;
        let nonneg = |x: f32| x.is_finite() && x >= 0.0;
        check(positive(self.lr), "lr must be > 0")?;
        check(
            positive(self.value_scale) && positive(self.max_grad_norm),
            "value_scale and max_grad_norm must be > 0",
        )?;
        check(positive(self.init_std) && positive(self.min_std), "init_std and min_std must be > 0")?;
        check(
            nonneg(self.entropy_coef) && nonneg(self.value_coef),
            "entropy_coef and value_coef must be >= 0",
        )?;
        check(nonneg(self.eps), "eps must be >= 0")?;
        check(self.fall_penalty.is_finite(), "fall_penalty must be finite")
    }
}
