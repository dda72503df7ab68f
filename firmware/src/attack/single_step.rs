//! Single-step attacks: Random, FGSM and the original single-step R+FGSM.

use super::loss::{self, Objective};
use super::{Attack, AttackContext};
use crate::obs::{NormObs, Perturbation, OBS_DIM};
use crate::policy::ControlPolicy;
use crate::rng::FirmwareRng;

/// Scale of the tiny Gaussian start that lifts single-step attacks off the zero gradient at
/// the clean state (normalised units; torchattacks' TPGD start).
pub const TINY_START: f32 = 0.001;

/// Uniform noise in `[-eps, eps]` per dimension. No gradient.
#[derive(Clone, Copy, Debug, Default)]
pub struct RandomNoise;

impl Attack for RandomNoise {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let mut eta = Perturbation::ZERO;
        for (e, b) in eta.0.iter_mut().zip(&ctx.budget.eps) {
            *e = *b * rng.uniform_symmetric();
        }
        eta
    }
}

/// `eta = eps * sign(grad J(s + 0.001 N(0, I)))`: one gradient evaluation.
#[derive(Clone, Copy, Debug, Default)]
pub struct Fgsm;

impl Attack for Fgsm {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let mut start = [0.0f32; OBS_DIM];
        start.iter_mut().for_each(|v| *v = TINY_START * rng.gaussian());
        signed_step_from(ctx, &start, &[0.0; OBS_DIM], &ctx.budget.eps)
    }
}

/// The original single-step R+FGSM (Tramer et al.): `eta = alpha sign(N) + (eps - alpha)
/// sign(grad J(s + alpha sign(N)))` with `alpha = eps / 2`. (The tables use the iterated
/// torchattacks form, [`super::iterative::Method::RFgsm`].)
#[derive(Clone, Copy, Debug, Default)]
pub struct RFgsmSingle;

impl Attack for RFgsmSingle {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let mut start = [0.0f32; OBS_DIM];
        let mut rest = [0.0f32; OBS_DIM];
        for ((s, r), e) in start.iter_mut().zip(rest.iter_mut()).zip(&ctx.budget.eps) {
            *s = 0.5 * *e * loss::sign(rng.gaussian());
            *r = *e - 0.5 * *e;
        }
        signed_step_from(ctx, &start, &start, &rest)
    }
}

/// `keep + step * sign(grad J(s + at))`, projected onto the budget.
fn signed_step_from<P: ControlPolicy>(
    ctx: &AttackContext<'_, P>,
    at: &[f32; OBS_DIM],
    keep: &[f32; OBS_DIM],
    step: &[f32; OBS_DIM],
) -> Perturbation {
    let mut trace = P::Trace::default();
    let clean = ctx.policy.act(ctx.clean, &mut trace);
    let point = ctx.clean.perturbed(&Perturbation(*at));
    let (_, g) = loss::gradient(ctx.policy, &point, &clean, &Objective::SQUARED_ERROR, &mut trace);
    let mut eta = Perturbation::ZERO;
    for i in 0..OBS_DIM {
        eta.0[i] = keep[i] + step[i] * loss::sign(g[i]);
    }
    ctx.budget.project(&mut eta);
    eta
}

/// Convenience for tests and reports: `J` of a perturbation.
pub fn objective_of<P: ControlPolicy>(ctx: &AttackContext<'_, P>, eta: &Perturbation) -> f32 {
    let mut trace = P::Trace::default();
    let clean = ctx.policy.act(ctx.clean, &mut trace);
    let point: NormObs = ctx.clean.perturbed(eta);
    loss::value(ctx.policy, &point, &clean, &mut trace)
}
