//! The PPO hyperparameters every on-policy learner shares ([`PpoHyper`]): the rollout's
//! shape, the update's passes, GAE's discount and lambda, and the ratio clip. Each
//! learner's configuration holds them as its field `ppo` and adds its own (learning rate,
//! loss weights, budget, ...); each checkpoint stores them first, in the order
//! [`PpoHyper::write`] gives.

use super::Passes;
use crate::ppo::checkpoint::{Reader, Res, Writer};
use crate::ppo::gae::GaeParams;
use crate::ppo::PpoError;

/// The hyperparameters every on-policy learner's configuration holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PpoHyper {
    /// Parallel environments.
    pub envs: usize,
    /// Control steps (10 ms) per env per iteration.
    pub steps: usize,
    /// Passes over an iteration's samples.
    pub epochs: usize,
    /// Minibatches per pass (contiguous blocks of time steps over all envs, unshuffled).
    pub minibatches: usize,
    /// Discount per control step.
    pub gamma: f32,
    /// GAE lambda.
    pub lambda: f32,
    /// PPO ratio clip.
    pub clip: f32,
}

impl PpoHyper {
    /// `envs` envs and discount `gamma`, with the values all the learners default to: 400
    /// steps (4 s), 4 epochs x 4 minibatches, lambda 0.95, clip 0.2.
    pub fn with(envs: usize, gamma: f32) -> Self {
        Self { envs, steps: 400, epochs: 4, minibatches: 4, gamma, lambda: 0.95, clip: 0.2 }
    }

    /// GAE's parameters.
    pub fn gae(&self) -> GaeParams {
        GaeParams { gamma: self.gamma, lambda: self.lambda }
    }

    /// How an update passes over `samples` samples of `envs` envs.
    pub fn passes(&self, samples: usize, envs: usize) -> Passes {
        Passes { samples, envs, epochs: self.epochs, minibatches: self.minibatches }
    }

    /// Checks ranges: envs, steps and epochs at least 1, minibatches in `1..=steps`, gamma
    /// and lambda in [0, 1], clip finite and positive.
    pub fn validate(&self) -> Result<(), PpoError> {
        let check = |ok: bool, what: &str| if ok { Ok(()) } else { Err(PpoError::Config(what.into())) };
        check(self.envs >= 1 && self.steps >= 1 && self.epochs >= 1, "envs, steps and epochs must be >= 1")?;
        check(self.minibatches >= 1 && self.minibatches <= self.steps, "minibatches must be in 1..=steps")?;
        let unit = |x: f32| x.is_finite() && (0.0..=1.0).contains(&x);
        check(unit(self.gamma) && unit(self.lambda), "gamma and lambda must be in [0, 1]")?;
        check(self.clip.is_finite() && self.clip > 0.0, "clip must be > 0")
    }

    /// Stores them as every checkpoint does: envs, steps, epochs and minibatches as u64,
    /// then gamma, lambda and clip as f32.
    pub(crate) fn write(&self, w: &mut Writer) {
        for v in [self.envs, self.steps, self.epochs, self.minibatches] {
            w.u64(v as u64);
        }
        for v in [self.gamma, self.lambda, self.clip] {
            w.f32(v);
        }
    }

    /// [`PpoHyper::write`]'s inverse (unchecked: the configuration's `validate` checks).
    pub(crate) fn read(r: &mut Reader<'_>) -> Res<Self> {
        let (envs, steps, epochs, minibatches) = (r.usize()?, r.usize()?, r.usize()?, r.usize()?);
        let (gamma, lambda, clip) = (r.f32()?, r.f32()?, r.f32()?);
        Ok(Self { envs, steps, epochs, minibatches, gamma, lambda, clip })
    }
}
