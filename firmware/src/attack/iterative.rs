//! The iterative sign-gradient attacks (torchattacks v3.5.1 update rules), N steps of size
//! `alpha = eps / N` per dimension, each iterate projected onto the budget box:
//!
//! | method | start `delta_0` | gradient at | update |
//! |---|---|---|---|
//! | PGD | `U(-eps, eps)` | `s + delta` | `delta += alpha sign(g)` |
//! | TPGD | `0.001 N(0, I)` | `s + delta`, KL loss | as PGD |
//! | EOT-PGD | `U(-eps, eps)` | mean over 2 draws of the victim's action noise | as PGD |
//! | R+FGSM (iterated) | `alpha sign(N(0, I))` | `s + delta` | as PGD |
//! | MI-FGSM | `0.001 N(0, I)` | `s + delta` | `m = g / mean|g| + m`, `delta += alpha sign(m)` |
//! | NI-FGSM | `0.001 N(0, I)` | `s + delta + alpha m` | `m = m + g / mean|g|` |
//! | DI2-FGSM | `0.001 N(0, I)` | `T(s + delta)`, T: with p = 0.5 scale each dimension by `U[0.9, 1.1]` | `g / mean|g|`, decay 0: sign step |
//! | MAD | `alpha sign(N(0, I))` | `s + delta`, loss `sum_j ((mu_j(s') - mu_j(s)) / sigma~_j)^2` | `delta += alpha sign(g + sqrt(2 alpha) / (k + 2) N(0, I))` at step k |
//!
//! torchattacks starts MI/NI/DI from the clean input; our objective has a zero gradient
//! there, so they start from the tiny Gaussian offset instead (momentum decay is 1.0).
//! EOT-PGD's randomness is the victim's own Gaussian action noise `xi ~ N(0, std^2)` added to
//! `mu(s')` in the objective: with a deterministic objective it would be PGD.
//!
//! MAD (maximal action difference, Zhang et al. 2020, SA-MDP; beyond the paper's baselines)
//! is SA-PPO's `action` attack: the Gaussian KL with the std held fixed, relative to its
//! mean (`sigma~ = sigma / mean sigma`), climbed by SGLD-style sign steps whose noise decays
//! with the step index.

use super::loss::{self, Objective};
use super::single_step::TINY_START;
use super::{Attack, AttackContext};
use crate::action::Action;
use crate::obs::{NormObs, Perturbation, NUM_JOINTS, OBS_DIM};
use crate::policy::ControlPolicy;
use crate::rng::FirmwareRng;

/// Momentum decay of MI-FGSM and NI-FGSM.
pub const MOMENTUM_DECAY: f32 = 1.0;
/// Gradient draws per EOT-PGD step.
pub const EOT_ITER: u32 = 2;
/// DI2-FGSM: probability of applying the diversity transform.
pub const DIVERSITY_PROB: f32 = 0.5;
/// DI2-FGSM: per-dimension scale range `[1 - r, 1 + r]`.
pub const DIVERSITY_RANGE: f32 = 0.1;

/// Which iterative attack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Projected gradient descent (ascent) with a uniform random start.
    Pgd,
    /// TRADES-PGD: KL loss between the victim's clean and perturbed action Gaussians.
    Tpgd,
    /// Expectation over transformation: gradients averaged over the victim's action noise.
    EotPgd,
    /// Iterated R+FGSM: random signed start of size alpha, then PGD steps.
    RFgsm,
    /// Momentum iterative FGSM.
    MiFgsm,
    /// Nesterov iterative FGSM.
    NiFgsm,
    /// Diverse-input iterative FGSM (1-D per-dimension scaling as the diversity transform).
    Di2Fgsm,
    /// Maximal action difference (SA-MDP): SGLD-style sign steps on the relative-std KL.
    Mad,
}

impl Method {
    /// Gradient evaluations per step.
    pub const fn evaluations_per_step(self) -> u32 {
        match self {
            Method::EotPgd => EOT_ITER,
            _ => 1,
        }
    }
}

/// An iterative attack with its step count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Iterative {
    /// The update rule.
    pub method: Method,
    /// Number of steps N (step size eps / N).
    pub steps: u32,
}

fn mean_abs(g: &[f32; OBS_DIM]) -> f32 {
    g.iter().map(|v| libm::fabsf(*v)).sum::<f32>() / OBS_DIM as f32
}

/// `g / mean|g|`, or `g` unchanged when it is all zeros.
fn normalise_l1(g: &mut [f32; OBS_DIM]) {
    let m = mean_abs(g);
    if m > 0.0 {
        g.iter_mut().for_each(|v| *v /= m);
    }
}

impl Iterative {
    fn start<P: ControlPolicy>(
        &self,
        ctx: &AttackContext<'_, P>,
        alpha: &[f32; OBS_DIM],
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let mut d = Perturbation::ZERO;
        for i in 0..OBS_DIM {
            d.0[i] = match self.method {
                Method::Pgd | Method::EotPgd => ctx.budget.eps[i] * rng.uniform_symmetric(),
                Method::RFgsm | Method::Mad => alpha[i] * loss::sign(rng.gaussian()),
                _ => TINY_START * rng.gaussian(),
            };
        }
        ctx.budget.project(&mut d);
        d
    }

    fn objective<P: ControlPolicy>(&self, ctx: &AttackContext<'_, P>) -> Objective {
        match self.method {
            Method::Tpgd => Objective::gaussian_kl(ctx.policy.out_std()),
            Method::Mad => Objective::relative_std(ctx.policy.out_std()),
            _ => Objective::SQUARED_ERROR,
        }
    }

    /// The step's gradient with respect to `delta` (chain rule through DI's transform).
    fn step_gradient<P: ControlPolicy>(
        &self,
        ctx: &AttackContext<'_, P>,
        point: &NormObs,
        clean: &Action,
        rng: &mut FirmwareRng,
        trace: &mut P::Trace,
    ) -> [f32; OBS_DIM] {
        let objective = self.objective(ctx);
        match self.method {
            Method::EotPgd => {
                let std = ctx.policy.out_std();
                let mut sum = [0.0f32; OBS_DIM];
                for _ in 0..EOT_ITER {
                    let mut noisy = objective;
                    for k in 0..NUM_JOINTS {
                        noisy.noise[k] = std[k] * rng.gaussian();
                    }
                    let (_, g) = loss::gradient(ctx.policy, point, clean, &noisy, trace);
                    sum.iter_mut().zip(&g).for_each(|(s, v)| *s += *v);
                }
                sum.iter_mut().for_each(|s| *s /= EOT_ITER as f32);
                sum
            }
            Method::Di2Fgsm if rng.bernoulli(DIVERSITY_PROB) => {
                let mut scale = [1.0f32; OBS_DIM];
                let mut x = *point;
                for i in 0..OBS_DIM {
                    scale[i] = 1.0 + DIVERSITY_RANGE * rng.uniform_symmetric();
                    x.0[i] *= scale[i];
                }
                let (_, mut g) = loss::gradient(ctx.policy, &x, clean, &objective, trace);
                g.iter_mut().zip(&scale).for_each(|(v, s)| *v *= *s);
                g
            }
            _ => loss::gradient(ctx.policy, point, clean, &objective, trace).1,
        }
    }
}

impl Attack for Iterative {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let steps = self.steps.max(1);
        let mut alpha = [0.0f32; OBS_DIM];
        alpha.iter_mut().zip(&ctx.budget.eps).for_each(|(a, e)| *a = *e / steps as f32);
        let mut trace = P::Trace::default();
        let clean = ctx.policy.act(ctx.clean, &mut trace);
        let mut delta = self.start(ctx, &alpha, rng);
        let mut momentum = [0.0f32; OBS_DIM];
        // MAD's SGLD noise scale per dimension, sqrt(2 alpha_i), before its 1 / (k + 2) decay.
        let mut sgld = [0.0f32; OBS_DIM];
        if self.method == Method::Mad {
            sgld.iter_mut().zip(&alpha).for_each(|(s, a)| *s = libm::sqrtf(2.0 * a));
        }
        for k in 0..steps {
            let mut at = delta;
            if self.method == Method::NiFgsm {
                for i in 0..OBS_DIM {
                    at.0[i] += MOMENTUM_DECAY * alpha[i] * momentum[i];
                }
            }
            let point = ctx.clean.perturbed(&at);
            let mut g = self.step_gradient(ctx, &point, &clean, rng, &mut trace);
            let direction = match self.method {
                Method::MiFgsm | Method::NiFgsm => {
                    normalise_l1(&mut g);
                    for i in 0..OBS_DIM {
                        momentum[i] = MOMENTUM_DECAY * momentum[i] + g[i];
                    }
                    &momentum
                }
                Method::Di2Fgsm => {
                    normalise_l1(&mut g);
                    &g
                }
                Method::Mad => {
                    let decay = (k + 2) as f32;
                    for i in 0..OBS_DIM {
                        g[i] += sgld[i] / decay * rng.gaussian();
                    }
                    &g
                }
                _ => &g,
            };
            for i in 0..OBS_DIM {
                delta.0[i] += alpha[i] * loss::sign(direction[i]);
            }
            ctx.budget.project(&mut delta);
        }
        delta
    }
}
