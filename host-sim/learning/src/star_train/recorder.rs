//! The firmware STAR attack, wrapped so that the trainer sees what each step decided: the
//! clean normalised state the controller gave it and the [`StarStep`] (mask, logits,
//! probabilities, log-prob, entropy, prior flag). The perturbation is the STAR step's,
//! unchanged.

use firmware::attack::star::{Star, StarStep};
use firmware::attack::{Attack, AttackContext};
use firmware::obs::{NormObs, Perturbation};
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;

/// What one control tick's STAR step saw and decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// The clean normalised observation (victim normaliser).
    pub clean: NormObs,
    /// The step.
    pub step: StarStep,
}

/// A [`Star`] that keeps its latest step for the trainer.
#[derive(Clone, Debug)]
pub struct RecordingStar<'m> {
    /// The attack.
    pub star: Star<'m>,
    /// The latest step, taken by the trainer after each control step.
    pub record: Option<StepRecord>,
}

impl<'m> RecordingStar<'m> {
    /// Wraps `star`.
    pub fn new(star: Star<'m>) -> Self {
        Self { star, record: None }
    }
}

impl Attack for RecordingStar<'_> {
    fn begin_episode(&mut self) {
        self.star.begin_episode();
    }

    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let step = self.star.step(ctx, rng);
        self.record = Some(StepRecord { clean: *ctx.clean, step });
        step.perturbation
    }
}
