//! PA-AD (Sun et al. 2022): a learned director picks a direction `d` in the victim's action
//! space, `d = omega(s)`, `omega` a network `34 -> 64 -> 64 -> 64 -> 12` on the clean
//! normalised state (trained by PPO on the victim's negated reward, `host-sim
//! train-adversary --kind pa-ad`); a gradient actor then realises it inside the ball:
//! `K` sign steps of `alpha = eps / K` from the clean state on `J(s') = d . mu(s')`,
//! `delta += alpha sign((d mu / d s)^T d)`, each iterate projected onto the budget box.
//!
//! The paper's actor maximises the cosine between `mu(s') - mu(s)` and `d`; the dot product
//! used here pushes the action along `d` with a gradient that does not vanish at the clean
//! state (one victim forward + gradient per step, no random start). Only `d`'s direction
//! matters: the steps take the gradient's sign.

use super::learned::{Head, HeadBody, HeadSampling};
use super::loss;
use super::{Attack, AttackContext};
use crate::action::Action;
use crate::obs::{Perturbation, NUM_JOINTS, OBS_DIM};
use crate::policy::{BodyError, ControlPolicy};
use crate::rng::FirmwareRng;

/// What a PA-AD director weights image holds (kind `PaAdDirector`).
pub type DirectorBody = HeadBody<NUM_JOINTS>;

crate::impl_image_body!(DirectorBody, crate::image::ImageKind::PaAdDirector, 34, 64, 12, 2);

/// PA-AD over its director network, with `steps` realiser steps.
#[derive(Clone, Debug)]
pub struct PaAd<'d> {
    head: Head<'d, NUM_JOINTS>,
    steps: u32,
}

impl<'d> PaAd<'d> {
    /// The attack over a validated director body, `steps` at least 1.
    pub fn new(body: &'d DirectorBody, steps: u32, sampling: HeadSampling) -> Result<Self, BodyError> {
        Ok(Self { head: Head::new(body, sampling)?, steps: steps.max(1) })
    }

    /// The director and its last direction `d`.
    pub fn head(&self) -> &Head<'d, NUM_JOINTS> {
        &self.head
    }

    /// The realiser: `K` sign steps on `d . mu(s')` from the clean state.
    pub fn realise<P: ControlPolicy>(
        &self,
        ctx: &AttackContext<'_, P>,
        d: &[f32; NUM_JOINTS],
    ) -> Perturbation {
        let mut alpha = [0.0f32; OBS_DIM];
        alpha.iter_mut().zip(&ctx.budget.eps).for_each(|(a, e)| *a = *e / self.steps as f32);
        let mut trace = P::Trace::default();
        let mut delta = Perturbation::ZERO;
        for _ in 0..self.steps {
            ctx.policy.act(&ctx.clean.perturbed(&delta), &mut trace);
            let g = ctx.policy.input_gradient(&mut trace, &Action(*d));
            for i in 0..OBS_DIM {
                delta.0[i] += alpha[i] * loss::sign(g[i]);
            }
            ctx.budget.project(&mut delta);
        }
        delta
    }
}

impl Attack for PaAd<'_> {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let d = self.head.act(ctx.clean, rng);
        self.realise(ctx, &d)
    }
}
