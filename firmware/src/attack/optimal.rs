//! The optimal attack (Zhang et al. 2021, ATLA): a learned adversary whose action is the
//! perturbation itself, `eta = eps * tanh(nu(s))` per dimension, `nu` a network
//! `34 -> 64 -> 64 -> 64 -> 34` on the clean normalised state, trained by PPO on the
//! victim's negated reward (`host-sim train-adversary --kind optimal`). One small forward
//! pass per tick, no victim gradient: the cheapest attack on the MCU.

use super::learned::{Head, HeadBody, HeadSampling};
use super::{Attack, AttackContext};
use crate::obs::{Perturbation, OBS_DIM};
use crate::policy::{BodyError, ControlPolicy};
use crate::rng::FirmwareRng;

/// What an optimal-attack weights image holds (kind `OptimalAdversary`): a head of 34
/// outputs. A type of its own, since STAR's mask body has the same shape.
#[repr(transparent)]
#[derive(Clone, Debug, PartialEq)]
pub struct AdversaryBody(pub HeadBody<OBS_DIM>);

// SAFETY: a transparent wrapper of an `F32Pod` type.
#[allow(unsafe_code)]
unsafe impl crate::pod::F32Pod for AdversaryBody {
    const LEN: usize = <HeadBody<OBS_DIM> as crate::pod::F32Pod>::LEN;
}

impl core::ops::Deref for AdversaryBody {
    type Target = HeadBody<OBS_DIM>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl core::ops::DerefMut for AdversaryBody {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

crate::impl_image_body!(AdversaryBody, crate::image::ImageKind::OptimalAdversary, 34, 64, 34, 2);

/// The optimal attack over its adversary network.
#[derive(Clone, Debug)]
pub struct OptimalAttack<'a> {
    head: Head<'a, OBS_DIM>,
}

impl<'a> OptimalAttack<'a> {
    /// The attack over a validated adversary network (an [`AdversaryBody`]'s head, or a
    /// trainer's).
    pub fn new(body: &'a HeadBody<OBS_DIM>, sampling: HeadSampling) -> Result<Self, BodyError> {
        Ok(Self { head: Head::new(body, sampling)? })
    }

    /// The adversary network and its last action `u` (before the tanh).
    pub fn head(&self) -> &Head<'a, OBS_DIM> {
        &self.head
    }
}

impl Attack for OptimalAttack<'_> {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let u = self.head.act(ctx.clean, rng);
        let mut eta = Perturbation::ZERO;
        for i in 0..OBS_DIM {
            eta.0[i] = ctx.budget.eps[i] * libm::tanhf(u[i]);
        }
        ctx.budget.project(&mut eta);
        eta
    }
}
