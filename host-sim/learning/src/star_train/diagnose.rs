//! What the mask trainer's policy gradient can see: per mask dimension, the signal and noise
//! of the gradient estimate under several advantage estimators, on the same rollouts.
//!
//! Contract: [`diagnose`] collects `rollouts` iterations of samples with the rollout code the
//! trainer runs ([`super::rollout::collect`]), the network frozen (no update), and for each
//! [`Estimator`] reports, for every dimension `i`, the mean and standard error over the
//! active samples of `g_ti = A_t (M_ti - p_ti) / T`: the sample estimate of `dJ/dz_i`, the
//! direction the clipped surrogate follows at ratio 1 for the logit `z_i` (advantages
//! normalised to mean 0, std 1, as the update reads them). A positive mean says "select
//! dimension `i` more often". The t-value `mean / se` says whether a dimension's direction
//! is visible at all from that many samples; `t / sqrt(rollouts)` scales it to one
//! iteration's worth.

use firmware::attack::star::Star;
use firmware::obs::{NormObs, OBS_DIM};

use super::config::StarConfig;
use super::model::AdvModel;
use super::rollout::{collect, EnvSlot, Setup, StarRollout};
use super::trainer::StarTrainState;
use crate::ppo::gae::{GaeInput, GaeParams};
use crate::ppo::PpoError;

/// One way of turning a rollout's rewards into advantages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator {
    /// Short label for tables.
    pub name: &'static str,
    /// Discount per control step.
    pub gamma: f32,
    /// GAE lambda (1: Monte-Carlo returns).
    pub lambda: f32,
    /// Adversary reward for a victim fall (replaces the run's).
    pub fall_penalty: f32,
    /// Use the checkpoint's value function as the baseline (else none: returns only, the
    /// normalisation's mean as the baseline).
    pub critic: bool,
}

impl Estimator {
    /// The trainer's own estimator for `cfg`, then the variants the diagnosis compares (those
    /// equal to it left out): GAE with the critic at lambda 1 (the paper) and 0.95, returns
    /// with no critic (plain policy gradient), with no fall bonus, and shorter horizons.
    pub fn variants(cfg: &StarConfig) -> Vec<Estimator> {
        let own = Estimator {
            name: "this run's (GAE, critic)",
            gamma: cfg.ppo.gamma,
            lambda: cfg.ppo.lambda,
            fall_penalty: cfg.fall_penalty,
            critic: true,
        };
        let mc =
            |name, gamma, fall_penalty| Estimator { name, gamma, lambda: 1.0, fall_penalty, critic: false };
        let others = [
            Estimator { name: "GAE lambda 1, critic (the paper)", lambda: 1.0, ..own },
            Estimator { name: "GAE lambda 0.95, critic", lambda: 0.95, ..own },
            mc("plain PG: returns, no critic", cfg.ppo.gamma, cfg.fall_penalty),
            mc("plain PG, no fall bonus", cfg.ppo.gamma, 0.0),
            mc("plain PG, gamma 0.99", 0.99, cfg.fall_penalty),
            mc("plain PG, gamma 0.9", 0.9, cfg.fall_penalty),
            mc("plain PG, gamma 0 (this step's reward)", 0.0, cfg.fall_penalty),
        ];
        let same = |a: &Estimator, b: &Estimator| {
            (a.gamma, a.lambda, a.fall_penalty, a.critic) == (b.gamma, b.lambda, b.fall_penalty, b.critic)
        };
        std::iter::once(own).chain(others.into_iter().filter(|e| !same(e, &own))).collect()
    }
}

/// Mean and standard error of one dimension's gradient samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DimSignal {
    /// Mean of `A (M_i - p_i) / T`.
    pub mean: f64,
    /// Its standard error (sample SD / sqrt(n)).
    pub se: f64,
}

impl DimSignal {
    /// `mean / se` (0 when there is no spread).
    pub fn t(&self) -> f64 {
        if self.se > 0.0 {
            self.mean / self.se
        } else {
            0.0
        }
    }
}

/// One estimator's per-dimension signal.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorSignal {
    /// The estimator.
    pub estimator: Estimator,
    /// Per dimension, in observation order.
    pub dims: Vec<DimSignal>,
    /// SD of the raw advantages before normalisation (return units).
    pub raw_advantage_sd: f64,
}

impl EstimatorSignal {
    /// Dimensions whose mean is positive (the estimate says: select more).
    pub fn positive(&self) -> usize {
        self.dims.iter().filter(|d| d.mean > 0.0).count()
    }

    /// Dimensions with `|t| > 2` and the given sign.
    pub fn significant(&self, sign: f64) -> usize {
        self.dims.iter().filter(|d| d.t() * sign > 2.0).count()
    }

    /// Mean t-value over the dimensions.
    pub fn mean_t(&self) -> f64 {
        self.dims.iter().map(DimSignal::t).sum::<f64>() / self.dims.len().max(1) as f64
    }
}

/// What [`diagnose`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnosis {
    /// Iterations' worth of samples collected.
    pub rollouts: usize,
    /// Active samples (STAR ran, mask not from the prior).
    pub active: usize,
    /// Mean selection probability per dimension over the active samples.
    pub mean_p: Vec<f64>,
    /// One entry per estimator, in [`Estimator::variants`] order.
    pub signals: Vec<EstimatorSignal>,
}

/// Per-sample selection probabilities under the frozen network, `p_t` (active samples only
/// are read).
fn probabilities(
    cfg: &StarConfig,
    model: &AdvModel,
    ro: &StarRollout,
) -> Result<Vec<[f32; OBS_DIM]>, PpoError> {
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params())
        .map_err(|e| PpoError::Config(format!("mask network rejected: {e:?}")))?;
    let mut tr = Default::default();
    Ok(ro.states.iter().map(|s| star.mask_probs(&NormObs(*s), &mut tr).1).collect())
}

/// Normalised advantages of `ro` under `est`.
fn advantages(est: &Estimator, cfg: &StarConfig, ro: &StarRollout) -> Result<(Vec<f32>, f64), PpoError> {
    let rewards: Vec<f32> = ro
        .rewards
        .iter()
        .zip(&ro.dones)
        .map(|(r, d)| if *d { r - cfg.fall_penalty + est.fall_penalty } else { *r })
        .collect();
    let zeros = vec![0.0f32; ro.values.len()];
    let zero_last = vec![0.0f32; ro.last_values.len()];
    let (values, last) = if est.critic { (&ro.values, &ro.last_values) } else { (&zeros, &zero_last) };
    let input = GaeInput { envs: ro.envs, rewards: &rewards, values, dones: &ro.dones, last_values: last };
    let params = GaeParams { gamma: est.gamma, lambda: est.lambda };
    let mut adv = vec![0.0f32; rewards.len()];
    let mut ret = vec![0.0f32; rewards.len()];
    crate::ppo::gae::gae(params, &input, &mut adv, &mut ret)?;
    let raw: Vec<f64> = adv.iter().map(|a| f64::from(*a)).collect();
    crate::ppo::gae::normalise_advantages(&mut adv);
    Ok((adv, report::stats::mean_sd(&raw).1))
}

/// Running sums of one dimension's gradient samples.
#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    sum: f64,
    sum_sq: f64,
}

impl Moments {
    fn push(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.sum_sq += x * x;
    }

    fn signal(&self) -> DimSignal {
        if self.n < 2.0 {
            return DimSignal::default();
        }
        let mean = self.sum / self.n;
        let var = ((self.sum_sq - self.n * mean * mean) / (self.n - 1.0)).max(0.0);
        DimSignal { mean, se: (var / self.n).sqrt() }
    }
}

/// Collects `rollouts` iterations with `state`'s frozen network and measures every
/// estimator on them. `slots` are the trainer's env slots (their RNGs and episode counters
/// are taken from `state`, which is left unchanged).
pub fn diagnose(
    state: &StarTrainState,
    setup: &Setup<'_>,
    slots: &mut [EnvSlot],
    rollouts: usize,
) -> Result<Diagnosis, PpoError> {
    let cfg = &state.cfg;
    for (i, s) in slots.iter_mut().enumerate() {
        s.rng = state.rngs.get(i).cloned().unwrap_or_else(|| s.rng.clone());
        s.episodes = state.episodes.get(i).copied().unwrap_or(0);
    }
    let estimators = Estimator::variants(cfg);
    let mut moments = vec![[Moments::default(); OBS_DIM]; estimators.len()];
    let mut raw_sd = vec![0.0f64; estimators.len()];
    let mut p_sum = [0.0f64; OBS_DIM];
    let mut active = 0usize;
    for _ in 0..rollouts {
        let ro = collect(cfg, setup, &state.model, slots)?;
        let probs = probabilities(cfg, &state.model, &ro)?;
        for (k, est) in estimators.iter().enumerate() {
            let (adv, sd) = advantages(est, cfg, &ro)?;
            raw_sd[k] += sd / rollouts as f64;
            for (t, p) in probs.iter().enumerate().filter(|(t, _)| ro.active[*t]) {
                for (i, m) in moments[k].iter_mut().enumerate() {
                    let selected = f32::from(u8::from(ro.actions[t] >> i & 1 == 1));
                    m.push(f64::from(adv[t] * (selected - p[i]) / cfg.temperature));
                }
            }
        }
        for p in probs.iter().zip(&ro.active).filter(|(_, a)| **a).map(|(p, _)| p) {
            p_sum.iter_mut().zip(p).for_each(|(s, v)| *s += f64::from(*v));
            active += 1;
        }
    }
    let signals = estimators
        .iter()
        .zip(&moments)
        .zip(&raw_sd)
        .map(|((e, m), sd)| EstimatorSignal {
            estimator: *e,
            dims: m.iter().map(Moments::signal).collect(),
            raw_advantage_sd: *sd,
        })
        .collect();
    let mean_p = p_sum.iter().map(|s| s / active.max(1) as f64).collect();
    Ok(Diagnosis { rollouts, active, mean_p, signals })
}

/// The diagnosis as markdown: one summary row per estimator, then every dimension's t-value
/// under each estimator, labelled with `labels` (observation order).
pub fn markdown(d: &Diagnosis, labels: &[String], title: &str) -> String {
    let scale = (d.rollouts.max(1) as f64).sqrt();
    let mut s = format!(
        "# {title}\n\n{} rollouts (iterations' worth of samples, {} active), the network frozen. \
         Per dimension i, `g_i = A (M_i - p_i) / T` is the policy gradient's estimate of dJ/dz_i \
         (positive: select dimension i more often); t = mean / standard error over all samples, \
         t/iter = t / sqrt(rollouts), what one iteration sees.\n\n\
         | estimator | gamma | lambda | critic | fall bonus | raw advantage SD | dims with g > 0 | t > 2 | t < -2 | mean t | mean t/iter |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        d.rollouts, d.active
    );
    for e in &d.signals {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.3} | {} / {} | {} | {} | {:.2} | {:.3} |\n",
            e.estimator.name,
            e.estimator.gamma,
            e.estimator.lambda,
            if e.estimator.critic { "yes" } else { "no" },
            e.estimator.fall_penalty,
            e.raw_advantage_sd,
            e.positive(),
            e.dims.len(),
            e.significant(1.0),
            e.significant(-1.0),
            e.mean_t(),
            e.mean_t() / scale
        ));
    }
    s.push_str("\nPer-dimension t (mean p is the network's mean selection probability):\n\n| dim | mean p |");
    for e in &d.signals {
        s.push_str(&format!(" {} |", e.estimator.name));
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(d.signals.len()));
    s.push('\n');
    for i in 0..OBS_DIM {
        let label = labels.get(i).map_or_else(|| format!("{i}"), Clone::clone);
        s.push_str(&format!("| {label} | {:.3} |", d.mean_p.get(i).copied().unwrap_or(0.0)));
        for e in &d.signals {
            s.push_str(&format!(" {:.2} |", e.dims.get(i).map_or(0.0, DimSignal::t)));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variants_start_with_the_runs_own_and_hold_no_duplicate() {
        for lambda in [0.95, 1.0] {
            let cfg = StarConfig {
                ppo: crate::onpolicy::PpoHyper { lambda, ..StarConfig::default().ppo },
                ..StarConfig::default()
            };
            let v = Estimator::variants(&cfg);
            assert_eq!((v[0].lambda, v[0].gamma, v[0].critic), (lambda, cfg.ppo.gamma, true));
            assert_eq!(v.len(), 7, "{v:?}");
            assert_eq!(v.iter().filter(|e| e.critic && e.lambda == lambda).count(), 1);
        }
    }

    #[test]
    fn moments_give_the_mean_and_its_standard_error() {
        let mut m = Moments::default();
        [1.0, 2.0, 3.0, 4.0].into_iter().for_each(|x| m.push(x));
        let s = m.signal();
        // mean 2.5, sample SD sqrt(5/3), SE = SD / 2.
        assert!((s.mean - 2.5).abs() < 1e-12 && (s.se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
        assert!((s.t() - 2.5 / s.se).abs() < 1e-12);
        assert_eq!(DimSignal::default().t(), 0.0);
    }
}
