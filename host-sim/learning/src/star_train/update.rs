//! The adversary's update: `epochs` passes of `minibatches` contiguous blocks of time steps;
//! per minibatch one Adam step on the loss of the module docs ([`super`]): clipped
//! surrogate on `log nu(M | s)` + `alpha * 2 H(nu(. | s))` over the active samples, plus
//! `value_coef` times the squared error of `V` to the returns, all divided by the minibatch
//! size. Each part's gradient (mask network, value function) is clipped to the global norm
//! `max_grad_norm` on its own, so the value function's scale does not shrink the mask's step.
//!
//! Gradients are computed in parallel over fixed chunks of [`CHUNK`] samples and summed in
//! chunk order: the result does not depend on the thread count.

use rayon::prelude::*;

use firmware::attack::star::{MaskTrace, Star};
use firmware::mlp::Trace;
use firmware::obs::{NormObs, OBS_DIM};

use super::bernoulli::{entropy, log_prob, logit_gradients};
use super::config::StarConfig;
use super::model::{AdvModel, MASK_LEN, VALUE_HIDDEN};
use super::rollout::StarRollout;
use crate::onpolicy::{check_finite, Targets};
use crate::ppo::adam::Adam;
use crate::ppo::grad_clip::clip_global_norm;
use crate::ppo::surrogate::clipped_surrogate;
use crate::ppo::PpoError;

/// Samples per gradient chunk (a fixed split: the sum order is independent of threads).
pub const CHUNK: usize = 250;

/// What one update did (means over its minibatch steps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StarUpdateStats {
    /// Mean clipped surrogate loss (per sample).
    pub surrogate: f32,
    /// Mean `H(nu(. | s))` of the active samples under the network being trained, nats.
    pub entropy: f32,
    /// Mean squared error of `V` to the returns.
    pub value_loss: f32,
    /// Mean mask-network gradient norm before clipping.
    pub mask_grad_norm: f32,
}

/// A chunk's gradient and loss sums.
pub struct ChunkSum {
    /// Gradient of the minibatch loss restricted to the chunk.
    pub grad: AdvModel,
    /// Sum of surrogate losses.
    pub surrogate: f64,
    /// Sum of entropies (active samples).
    pub entropy: f64,
    /// Number of active samples.
    pub active: usize,
    /// Sum of squared value errors.
    pub value_loss: f64,
}

/// Gradient of the minibatch loss (mean over `n` samples) restricted to `range`.
pub fn chunk_grad(
    cfg: &StarConfig,
    model: &AdvModel,
    star: &Star<'_>,
    ro: &StarRollout,
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
    n: usize,
) -> ChunkSum {
    let mut out =
        ChunkSum { grad: AdvModel::zeroed(), surrogate: 0.0, entropy: 0.0, active: 0, value_loss: 0.0 };
    let inv_n = 1.0 / n as f32;
    let t = cfg.temperature;
    let mut tr = MaskTrace::default();
    let mut tr_v: Trace<VALUE_HIDDEN, 2> = Trace::default();
    let mut dx = [0.0f32; OBS_DIM];
    for i in range {
        let clean = NormObs(ro.states[i]);
        let g = out.grad.parts_mut();
        if ro.active[i] {
            let (logits, probs) = star.mask_probs(&clean, &mut tr);
            let ratio = (log_prob(&logits, ro.actions[i], t) - ro.log_probs[i]).exp();
            let (sl, d_ratio) = clipped_surrogate(ratio, tg.advantages[i], cfg.ppo.clip);
            let h = entropy(&logits, &probs, t);
            let (g_lp, g_h) = logit_gradients(&logits, &probs, ro.actions[i], t);
            let dz: [f32; OBS_DIM] =
                core::array::from_fn(|k| (d_ratio * ratio * g_lp[k] + 2.0 * cfg.alpha * g_h[k]) * inv_n);
            model.mask().accumulate_grad(&star.mask_input(&clean), &tr, &dz, g.mask, &mut dx);
            out.surrogate += f64::from(sl);
            out.entropy += f64::from(h);
            out.active += 1;
        }
        let mut v = [0.0f32; 1];
        model.value().forward(&clean.0, &mut tr_v, &mut v);
        let err = cfg.value_scale * v[0] - tg.returns[i];
        out.value_loss += f64::from(err * err);
        let dv = cfg.value_coef * 2.0 * err * cfg.value_scale * inv_n;
        model.value().accumulate_grad(&clean.0, &tr_v, &[dv], g.value, &mut dx);
    }
    out
}

/// One minibatch step over samples `range`; returns (surrogate, entropy, value loss, mask
/// gradient norm).
fn minibatch_step(
    cfg: &StarConfig,
    model: &mut AdvModel,
    adam: &mut Adam,
    ro: &StarRollout,
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
) -> Result<[f32; 4], PpoError> {
    let n = range.len();
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params())
        .map_err(|e| PpoError::Config(format!("mask network rejected: {e:?}")))?;
    let starts: Vec<usize> = range.clone().step_by(CHUNK).collect();
    let end = range.end;
    let m: &AdvModel = model;
    let sums: Vec<ChunkSum> =
        starts.par_iter().map(|&a| chunk_grad(cfg, m, &star, ro, tg, a..(a + CHUNK).min(end), n)).collect();
    let mut total = AdvModel::zeroed();
    let (mut s_sum, mut h_sum, mut v_sum, mut active) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for c in &sums {
        total.add(&c.grad);
        s_sum += c.surrogate;
        h_sum += c.entropy;
        v_sum += c.value_loss;
        active += c.active;
    }
    let (mask_g, value_g) = total.flat_mut().split_at_mut(MASK_LEN);
    let norm = clip_global_norm(mask_g, cfg.max_grad_norm);
    let v_norm = clip_global_norm(value_g, cfg.max_grad_norm);
    if !(norm.is_finite() && v_norm.is_finite()) {
        return Err(PpoError::NonFinite("gradient"));
    }
    adam.step(model.flat_mut(), total.flat(), cfg.lr)?;
    let h_mean = if active > 0 { h_sum / active as f64 } else { 0.0 };
    Ok([(s_sum / n as f64) as f32, h_mean as f32, (v_sum / n as f64) as f32, norm])
}

/// The whole update.
pub fn update(
    cfg: &StarConfig,
    model: &mut AdvModel,
    adam: &mut Adam,
    ro: &StarRollout,
    tg: &Targets<'_>,
) -> Result<StarUpdateStats, PpoError> {
    let m =
        ro.minibatch_means(&cfg.ppo, tg, "masks", |range| minibatch_step(cfg, model, adam, ro, tg, range))?;
    check_finite(model.flat())?;
    Ok(StarUpdateStats { surrogate: m[0], entropy: m[1], value_loss: m[2], mask_grad_norm: m[3] })
}
