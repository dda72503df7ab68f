//! The PPO update (raisimGymTorch `ppo.py`): `epochs` passes of `minibatches` contiguous
//! blocks of time steps; per minibatch the KL to the rollout policy adapts the learning rate,
//! then one Adam step on the clipped gradient of
//! `mean(surrogate) + value_coef * mean(value loss)` (entropy coefficient 0).
//!
//! Gradients of each minibatch are computed in parallel over fixed chunks of
//! [`CHUNK`] samples and summed in chunk order: the result does not depend on the thread count.

use rayon::prelude::*;

use firmware::mlp::Trace;
use firmware::obs::NUM_JOINTS;
use firmware::policy::VictimTrace;

use super::adam::Adam;
use super::config::PpoConfig;
use super::error::PpoError;
use super::gaussian::{kl, log_prob, log_prob_grad};
use super::grad_clip::clip_global_norm;
use super::model::ActorCritic;
use super::rollout::Rollout;
use super::surrogate::clipped_surrogate;
use super::value_loss::clipped_value_loss;
use crate::onpolicy::{check_finite, minibatch_means};

/// Samples per gradient chunk (a fixed split: the sum order is independent of threads).
pub const CHUNK: usize = 500;

/// What one update did (means over its minibatch steps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean clipped surrogate loss.
    pub surrogate: f32,
    /// Mean clipped value loss (before the coefficient).
    pub value_loss: f32,
    /// Mean KL to the rollout policy, as the schedule saw it.
    pub kl: f32,
    /// Mean gradient norm before clipping.
    pub grad_norm: f32,
}

pub use crate::onpolicy::{minibatch_ranges, Targets};

struct ChunkSum {
    grad: ActorCritic,
    kl: f64,
    surrogate: f64,
    value_loss: f64,
    smoothness: f64,
}

/// SA-PPO's regulariser in an update: its weight and the adversarial state of every sample
/// ([`super::smoothness`]).
#[derive(Clone, Copy)]
pub struct Regulariser<'a> {
    /// Weight `kappa`.
    pub kappa: f32,
    /// `s'` per sample, in the rollout's order.
    pub states: &'a [[f32; firmware::obs::OBS_DIM]],
}

/// Gradient of the minibatch loss (mean over `n` samples) restricted to `range`.
fn chunk_grad(
    cfg: &PpoConfig,
    model: &ActorCritic,
    (ro, reg): (&Rollout, Option<Regulariser<'_>>),
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
    n: usize,
) -> ChunkSum {
    let mut out =
        ChunkSum { grad: ActorCritic::zeroed(), kl: 0.0, surrogate: 0.0, value_loss: 0.0, smoothness: 0.0 };
    let sigma = *model.std();
    let inv_n = 1.0 / n as f32;
    let mut tr = VictimTrace::default();
    let mut tr_c: Trace<128, 1> = Trace::default();
    let mut dx = [0.0f32; firmware::obs::OBS_DIM];
    for i in range {
        let s = &ro.obs[i];
        let mut mu = [0.0f32; NUM_JOINTS];
        model.actor().forward(s, &mut tr, &mut mu);
        out.kl += kl(&ro.mu[i], &ro.sigma, &mu, &sigma) as f64;
        let lp = log_prob(&ro.actions[i], &mu, &sigma);
        let ratio = (lp - ro.log_prob[i]).exp();
        let (sl, d_ratio) = clipped_surrogate(ratio, tg.advantages[i], cfg.ppo.clip);
        out.surrogate += sl as f64;
        let scale = d_ratio * ratio * inv_n;
        let g = out.grad.parts_mut();
        if scale != 0.0 {
            let mut d_mu = [0.0f32; NUM_JOINTS];
            log_prob_grad(&ro.actions[i], &mu, &sigma, scale, &mut d_mu, g.std);
            model.actor().accumulate_grad(s, &tr, &d_mu, g.actor, &mut dx);
        }
        let mut v = [0.0f32; 1];
        model.critic().forward(s, &mut tr_c, &mut v);
        let (vl, dv) = clipped_value_loss(v[0], ro.values[i], tg.returns[i], cfg.ppo.clip);
        out.value_loss += vl as f64;
        if dv != 0.0 {
            model.critic().accumulate_grad(s, &tr_c, &[cfg.value_coef * dv * inv_n], g.critic, &mut dx);
        }
        if let Some(r) = reg {
            let kl = super::smoothness::accumulate_grad(model, s, &r.states[i], r.kappa * inv_n, g.actor);
            out.smoothness += kl as f64;
        }
    }
    out
}

/// One minibatch step over samples `range`; returns (surrogate, value loss, kl, grad norm,
/// regulariser KL).
fn minibatch_step(
    cfg: &PpoConfig,
    model: &mut ActorCritic,
    (adam, lr): (&mut Adam, &mut f32),
    data: (&Rollout, Option<Regulariser<'_>>),
    tg: &Targets<'_>,
    range: std::ops::Range<usize>,
) -> Result<[f32; 5], PpoError> {
    let n = range.len();
    let starts: Vec<usize> = range.clone().step_by(CHUNK).collect();
    let end = range.end;
    let m: &ActorCritic = model;
    let sums: Vec<ChunkSum> =
        starts.par_iter().map(|&a| chunk_grad(cfg, m, data, tg, a..(a + CHUNK).min(end), n)).collect();
    let mut total = ActorCritic::zeroed();
    let (mut kl_sum, mut s_sum, mut v_sum, mut r_sum) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for c in &sums {
        total.add(&c.grad);
        kl_sum += c.kl;
        s_sum += c.surrogate;
        v_sum += c.value_loss;
        r_sum += c.smoothness;
    }
    let kl_mean = (kl_sum / n as f64) as f32;
    *lr = cfg.schedule.adapt(*lr, kl_mean);
    let norm = clip_global_norm(total.flat_mut(), cfg.max_grad_norm);
    if !norm.is_finite() {
        return Err(PpoError::NonFinite("gradient"));
    }
    adam.step(model.flat_mut(), total.flat(), *lr)?;
    let per = |x: f64| (x / n as f64) as f32;
    Ok([per(s_sum), per(v_sum), kl_mean, norm, per(r_sum)])
}

/// The whole update; floors the std at `cfg.min_std` at the end.
pub fn update(
    cfg: &PpoConfig,
    model: &mut ActorCritic,
    adam: &mut Adam,
    lr: &mut f32,
    ro: &Rollout,
    tg: &Targets<'_>,
) -> Result<UpdateStats, PpoError> {
    update_with(cfg, model, (adam, lr), (ro, None), tg).map(|(u, _)| u)
}

/// [`update`] with SA-PPO's regulariser when given; also returns the regulariser's mean KL
/// over the minibatch steps (0 without one).
pub fn update_with(
    cfg: &PpoConfig,
    model: &mut ActorCritic,
    (adam, lr): (&mut Adam, &mut f32),
    (ro, reg): (&Rollout, Option<Regulariser<'_>>),
    tg: &Targets<'_>,
) -> Result<(UpdateStats, f32), PpoError> {
    let samples = ro.obs.len();
    let mut lengths = vec![("advantages", tg.advantages.len()), ("returns", tg.returns.len())];
    lengths.extend(reg.map(|r| ("adversarial states", r.states.len())));
    let passes = cfg.ppo.passes(samples, ro.envs);
    let m = minibatch_means(passes, &lengths, |range| {
        minibatch_step(cfg, model, (&mut *adam, &mut *lr), (ro, reg), tg, range)
    })?;
    model.floor_std(cfg.min_std);
    check_finite(model.flat())?;
    Ok((UpdateStats { surrogate: m[0], value_loss: m[1], kl: m[2], grad_norm: m[3] }, m[4]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::obs::OBS_DIM;
    use firmware::policy::VictimNet;
    use firmware::rng::FirmwareRng;

    /// A 6-sample rollout around the current policy (ratios near 1, a few clipped).
    fn setup() -> (PpoConfig, ActorCritic, Rollout, Vec<f32>, Vec<f32>) {
        let cfg = PpoConfig {
            ppo: crate::onpolicy::PpoHyper { envs: 2, steps: 3, ..PpoConfig::default().ppo },
            ..PpoConfig::default()
        };
        let mut model = ActorCritic::init(3, 1.0);
        model.parts_mut().std.iter_mut().enumerate().for_each(|(j, s)| *s = 0.6 + 0.05 * j as f32);
        let mut rng = FirmwareRng::seed_from_u64(11);
        let mut ro = Rollout { envs: 2, sigma: [0.8; NUM_JOINTS], ..Rollout::default() };
        for i in 0..6 {
            let s: [f32; OBS_DIM] = core::array::from_fn(|_| rng.gaussian());
            let mut tr = VictimTrace::default();
            let mut mu = [0.0f32; NUM_JOINTS];
            model.actor().forward(&s, &mut tr, &mut mu);
            let a: [f32; NUM_JOINTS] = core::array::from_fn(|j| mu[j] + 0.7 * rng.gaussian());
            let lp = log_prob(&a, &mu, model.std()) + 0.3 * rng.gaussian() + if i == 2 { 0.5 } else { 0.0 };
            ro.obs.push(s);
            ro.actions.push(a);
            ro.mu.push(core::array::from_fn(|j| mu[j] + 0.1 * rng.gaussian()));
            ro.log_prob.push(lp);
            ro.values.push(rng.gaussian());
            ro.rewards.push(0.0);
            ro.dones.push(false);
        }
        let adv = (0..6).map(|_| rng.gaussian()).collect();
        let ret = (0..6).map(|_| 3.0 * rng.gaussian()).collect();
        (cfg, model, ro, adv, ret)
    }

    /// The minibatch loss in f64: mean surrogate + 0.5 mean value loss.
    fn loss(cfg: &PpoConfig, m: &ActorCritic, ro: &Rollout, adv: &[f32], ret: &[f32]) -> f64 {
        let mut total = 0.0f64;
        for i in 0..ro.obs.len() {
            let mut tr = VictimTrace::default();
            let mut mu = [0.0f32; NUM_JOINTS];
            m.actor().forward(&ro.obs[i], &mut tr, &mut mu);
            let mut lp = 0.0f64;
            for ((a, u), sg) in ro.actions[i].iter().zip(&mu).zip(m.std()) {
                let (a, u, s) = (*a as f64, *u as f64, *sg as f64);
                lp -= (a - u).powi(2) / (2.0 * s * s) + s.ln() + 0.918_938_533;
            }
            let r = (lp - ro.log_prob[i] as f64).exp();
            let a = adv[i] as f64;
            let c = cfg.ppo.clip as f64;
            total += (-a * r).max(-a * r.clamp(1.0 - c, 1.0 + c));
            let mut tc: Trace<128, 1> = Trace::default();
            let mut v = [0.0f32; 1];
            m.critic().forward(&ro.obs[i], &mut tc, &mut v);
            let (v, vo, rt) = (v[0] as f64, ro.values[i] as f64, ret[i] as f64);
            let vc = vo + (v - vo).clamp(-c, c);
            total += cfg.value_coef as f64 * (v - rt).powi(2).max((vc - rt).powi(2));
        }
        total / ro.obs.len() as f64
    }

    #[test]
    fn gradient_matches_finite_differences_of_the_loss() {
        let (cfg, model, ro, adv, ret) = setup();
        let tg = Targets { advantages: &adv, returns: &ret };
        let g = chunk_grad(&cfg, &model, (&ro, None), &tg, 0..6, 6).grad;
        let actor = <VictimNet as firmware::pod::F32Pod>::LEN;
        let picks = [
            actor - 1,
            actor - 12 - 5,
            7,
            4400,
            actor + 3,
            actor + 12 + 10,
            ActorCritic::LEN - 1,
            ActorCritic::LEN - 50,
        ];
        let mut checked = 0;
        for &k in &picks {
            let h = 1e-3f32;
            let (mut p, mut q) = (model.clone(), model.clone());
            p.flat_mut()[k] += h;
            q.flat_mut()[k] -= h;
            let fd = (loss(&cfg, &p, &ro, &adv, &ret) - loss(&cfg, &q, &ro, &adv, &ret)) / (2.0 * h as f64);
            let an = g.flat()[k] as f64;
            assert!((fd - an).abs() <= 2e-3 + 0.02 * an.abs(), "param {k}: fd {fd} vs {an}");
            checked += (an != 0.0) as usize;
        }
        assert!(checked >= 6, "too many zero gradients");
    }
}
