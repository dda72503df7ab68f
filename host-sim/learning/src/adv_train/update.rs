//! The adversary's update: `epochs` passes of `minibatches` contiguous blocks of time steps;
//! per minibatch one Adam step on the clipped surrogate of the head's Gaussian log-prob
//! minus `entropy_coef * sum ln sigma` over the active samples, plus `value_coef` times the
//! squared error of `V` to the returns, all divided by the minibatch size (the loss of the
//! module docs, [`super`]).
//!
//! Gradients are computed in parallel over fixed chunks of [`CHUNK`] samples and summed in
//! chunk order: the result does not depend on the thread count.

use rayon::prelude::*;

use firmware::attack::learned::HeadTrace;
use firmware::mlp::Trace;
use firmware::obs::OBS_DIM;

use super::config::AdvConfig;
use super::model::HeadModel;
use super::rollout::AdvRollout;
use crate::onpolicy::{check_finite, Targets};
use crate::ppo::adam::Adam;
use crate::ppo::gaussian::{log_prob, log_prob_grad};
use crate::ppo::grad_clip::clip_global_norm;
use crate::ppo::surrogate::clipped_surrogate;
use crate::ppo::PpoError;
use crate::star_train::model::VALUE_HIDDEN;

/// Samples per gradient chunk (a fixed split: the sum order is independent of threads).
pub const CHUNK: usize = 250;

/// What one update did (means over its minibatch steps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdvUpdateStats {
    /// Mean clipped surrogate loss (per sample).
    pub surrogate: f32,
    /// Mean squared error of `V` to the returns.
    pub value_loss: f32,
    /// Mean head gradient norm before clipping.
    pub grad_norm: f32,
}

struct ChunkSum<const D: usize> {
    grad: HeadModel<D>,
    surrogate: f64,
    value_loss: f64,
}

fn chunk_grad<const D: usize>(
    cfg: &AdvConfig,
    model: &HeadModel<D>,
    ro: &AdvRollout<D>,
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
    n: usize,
) -> ChunkSum<D> {
    let mut out = ChunkSum { grad: HeadModel::zeroed(), surrogate: 0.0, value_loss: 0.0 };
    let inv_n = 1.0 / n as f32;
    let sigma = *model.std();
    let mut tr = HeadTrace::default();
    let mut tr_v: Trace<VALUE_HIDDEN, 2> = Trace::default();
    let mut dx = [0.0f32; OBS_DIM];
    for i in range {
        let s = &ro.states[i];
        let g = out.grad.parts_mut();
        if ro.active[i] {
            let mu = model.mean(s, &mut tr);
            let ratio = (log_prob(&ro.actions[i], &mu, &sigma) - ro.log_probs[i]).exp();
            let (sl, d_ratio) = clipped_surrogate(ratio, tg.advantages[i], cfg.ppo.clip);
            let (mut d_mu, mut d_sigma) = ([0.0f32; D], [0.0f32; D]);
            log_prob_grad(&ro.actions[i], &mu, &sigma, d_ratio * ratio * inv_n, &mut d_mu, &mut d_sigma);
            for (ds, sg) in d_sigma.iter_mut().zip(&sigma) {
                *ds -= cfg.entropy_coef / sg * inv_n;
            }
            model.head().accumulate_grad(s, &tr, &d_mu, g.head, &mut dx);
            g.std.iter_mut().zip(&d_sigma).for_each(|(a, b)| *a += *b);
            out.surrogate += f64::from(sl);
        }
        let mut v = [0.0f32; 1];
        model.value().forward(s, &mut tr_v, &mut v);
        let err = cfg.value_scale * v[0] - tg.returns[i];
        out.value_loss += f64::from(err * err);
        let dv = cfg.value_coef * 2.0 * err * cfg.value_scale * inv_n;
        model.value().accumulate_grad(s, &tr_v, &[dv], g.value, &mut dx);
    }
    out
}

/// The minibatch loss's gradient over samples `range` (chunks summed in order), with the
/// sums of the surrogate and value losses.
fn gradient<const D: usize>(
    cfg: &AdvConfig,
    model: &HeadModel<D>,
    ro: &AdvRollout<D>,
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
) -> (HeadModel<D>, f64, f64) {
    let n = range.len();
    let starts: Vec<usize> = range.clone().step_by(CHUNK).collect();
    let end = range.end;
    let sums: Vec<ChunkSum<D>> =
        starts.par_iter().map(|&a| chunk_grad(cfg, model, ro, tg, a..(a + CHUNK).min(end), n)).collect();
    let mut total = HeadModel::<D>::zeroed();
    let (mut s_sum, mut v_sum) = (0.0f64, 0.0f64);
    for c in &sums {
        total.add(&c.grad);
        s_sum += c.surrogate;
        v_sum += c.value_loss;
    }
    (total, s_sum, v_sum)
}

/// The gradient of the loss over the whole rollout as one minibatch (tests).
#[cfg(test)]
pub(crate) fn gradient_for_tests<const D: usize>(
    cfg: &AdvConfig,
    model: &HeadModel<D>,
    ro: &AdvRollout<D>,
    tg: &Targets<'_>,
) -> HeadModel<D> {
    gradient(cfg, model, ro, tg, 0..ro.states.len()).0
}

/// One minibatch step over samples `range`; returns (surrogate, value loss, head gradient
/// norm).
fn minibatch_step<const D: usize>(
    cfg: &AdvConfig,
    model: &mut HeadModel<D>,
    adam: &mut Adam,
    ro: &AdvRollout<D>,
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
) -> Result<[f32; 3], PpoError> {
    let n = range.len();
    let (mut total, s_sum, v_sum) = gradient(cfg, model, ro, tg, range);
    let (policy_g, value_g) = total.flat_mut().split_at_mut(HeadModel::<D>::POLICY_LEN);
    let norm = clip_global_norm(policy_g, cfg.max_grad_norm);
    let v_norm = clip_global_norm(value_g, cfg.max_grad_norm);
    if !(norm.is_finite() && v_norm.is_finite()) {
        return Err(PpoError::NonFinite("gradient"));
    }
    adam.step(model.flat_mut(), total.flat(), cfg.lr)?;
    model.floor_std(cfg.min_std);
    Ok([(s_sum / n as f64) as f32, (v_sum / n as f64) as f32, norm])
}

/// The whole update.
pub fn update<const D: usize>(
    cfg: &AdvConfig,
    model: &mut HeadModel<D>,
    adam: &mut Adam,
    ro: &AdvRollout<D>,
    tg: &Targets<'_>,
) -> Result<AdvUpdateStats, PpoError> {
    let m =
        ro.minibatch_means(&cfg.ppo, tg, "actions", |range| minibatch_step(cfg, model, adam, ro, tg, range))?;
    check_finite(model.flat())?;
    Ok(AdvUpdateStats { surrogate: m[0], value_loss: m[1], grad_norm: m[2] })
}
