//! The on-policy trainer core the learners plug into: one iteration's rollout with the
//! state's per-env streams lent to the envs, GAE, the update and its timing
//! ([`with_streams`], [`gae_targets`], [`Clock`], [`count_iteration`]); the state of a
//! learner against a frozen victim and its checkpoint envelope ([`attacker`]); and a
//! training session's outputs (checkpoint, curve, figure, image, manifest, report:
//! [`session`]). The learners say what they sample and how they update: the victim's
//! Gaussian policy ([`crate::ppo`]), STAR's Bernoulli mask ([`crate::star_train`]), the
//! optimal and PA-AD Gaussian heads ([`crate::adv_train`]), and the defenses
//! ([`crate::defend`]: the victim learner under an attack hook, SA-PPO as a regulariser).

pub mod attacker;
#[cfg(test)]
pub(crate) mod checks;
pub mod curves;
pub mod hyper;
pub mod rollout;
pub mod session;

pub use hyper::PpoHyper;

use std::ops::Range;
use std::time::Instant;

use firmware::rng::FirmwareRng;

use crate::ppo::gae::{targets, GaeInput, GaeParams};
use crate::ppo::PpoError;

/// An env's checkpointed stream: its RNG and its episode counter. A state keeps them
/// between iterations; an env holds them while it collects.
pub trait EnvStream {
    /// The env's RNG and episode counter.
    fn stream(&mut self) -> (&mut FirmwareRng, &mut u64);
}

/// What GAE reads of a rollout (time-major, `t * envs + e`).
pub trait Trajectory {
    /// The rollout's rewards, values, ends and bootstrap values.
    fn gae_input(&self) -> GaeInput<'_>;
}

/// Lends the state's streams (`rngs`, `episodes`, one per env) to `slots`, runs `collect`
/// and takes them back, whether or not it succeeded.
pub fn with_streams<S: EnvStream, R>(
    rngs: &mut [FirmwareRng],
    episodes: &mut [u64],
    slots: &mut [S],
    collect: impl FnOnce(&mut [S]) -> Result<R, PpoError>,
) -> Result<R, PpoError> {
    crate::ppo::error::check_len("env slots", rngs.len(), slots.len())?;
    for ((s, rng), ep) in slots.iter_mut().zip(rngs.iter()).zip(episodes.iter()) {
        let (r, e) = s.stream();
        (*r, *e) = (rng.clone(), *ep);
    }
    let collected = collect(slots);
    for ((s, rng), ep) in slots.iter_mut().zip(rngs.iter_mut()).zip(episodes.iter_mut()) {
        let (r, e) = s.stream();
        (*rng, *ep) = (r.clone(), *e);
    }
    collected
}

/// What an update fits, one value per sample of the rollout.
pub struct Targets<'a> {
    /// Normalised advantages.
    pub advantages: &'a [f32],
    /// Returns `A + V` (before normalisation of `A`).
    pub returns: &'a [f32],
}

/// GAE advantages and returns of a rollout.
pub fn gae_targets<T: Trajectory>(params: GaeParams, rollout: &T) -> Result<(Vec<f32>, Vec<f32>), PpoError> {
    targets(params, &rollout.gae_input())
}

/// The wall-clock times of one iteration: started before the rollout, split when the
/// update starts.
pub struct Clock {
    start: Instant,
    update: Option<(Instant, f32)>,
}

/// One iteration's times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Times {
    /// Rollout wall time, s.
    pub sim_s: f32,
    /// Update wall time, s.
    pub update_s: f32,
    /// The whole iteration, s.
    pub wall_s: f64,
}

impl Times {
    /// Env control steps per second over the iteration, for `samples` steps.
    pub fn steps_per_s(&self, samples: usize) -> f32 {
        (samples as f64 / self.wall_s) as f32
    }
}

impl Clock {
    /// Starts the iteration's clock.
    pub fn start() -> Self {
        Self { start: Instant::now(), update: None }
    }

    /// The rollout is done: the update starts now.
    pub fn rollout_done(&mut self) {
        self.update = Some((Instant::now(), self.start.elapsed().as_secs_f32()));
    }

    /// The iteration is done.
    pub fn finish(&self) -> Times {
        let (update_start, sim_s) = self.update.unwrap_or((self.start, 0.0));
        Times {
            sim_s,
            update_s: update_start.elapsed().as_secs_f32(),
            wall_s: self.start.elapsed().as_secs_f64(),
        }
    }
}

/// Counts one iteration of `samples` env steps that took `times` into a state's counters.
pub fn count_iteration(counters: (&mut u64, &mut u64, &mut f64), samples: usize, times: &Times) {
    let (iteration, env_steps, wall_s) = counters;
    *iteration += 1;
    *env_steps += samples as u64;
    *wall_s += times.wall_s;
}

/// The minibatches of an update: `epochs` passes over `minibatches` contiguous blocks of
/// whole time steps (each block holds every env's samples of its steps), as index ranges
/// into time-major samples.
pub fn minibatch_ranges(
    total: usize,
    envs: usize,
    epochs: usize,
    minibatches: usize,
) -> Result<Vec<Range<usize>>, PpoError> {
    if envs == 0 || total == 0 || !total.is_multiple_of(envs) {
        return Err(PpoError::Config("empty or ragged rollout".into()));
    }
    let steps = total / envs;
    let mb = minibatches.min(steps);
    let blocks = (0..mb).map(|b| (b * steps / mb) * envs..((b + 1) * steps / mb) * envs);
    let one_pass: Vec<_> = blocks.collect();
    Ok((0..epochs).flat_map(|_| one_pass.iter().cloned()).collect())
}

/// How an update passes over its samples: `samples` of `envs` envs, `epochs` passes of
/// `minibatches` blocks.
#[derive(Clone, Copy, Debug)]
pub struct Passes {
    /// Samples in the rollout.
    pub samples: usize,
    /// Envs (a block holds whole time steps).
    pub envs: usize,
    /// Passes over the rollout.
    pub epochs: usize,
    /// Blocks per pass.
    pub minibatches: usize,
}

/// An update's minibatch loop: checks that every per-sample buffer of `lengths` holds one
/// value per sample, runs `step` on each minibatch of `passes` in order, and returns the
/// mean of its `N` figures over the steps (summed in f64).
pub fn minibatch_means<const N: usize>(
    passes: Passes,
    lengths: &[(&'static str, usize)],
    mut step: impl FnMut(Range<usize>) -> Result<[f32; N], PpoError>,
) -> Result<[f32; N], PpoError> {
    for (what, len) in lengths {
        crate::ppo::error::check_len(what, passes.samples, *len)?;
    }
    let mut acc = [0.0f64; N];
    let mut count = 0.0f64;
    for range in minibatch_ranges(passes.samples, passes.envs, passes.epochs, passes.minibatches)? {
        let r = step(range)?;
        acc.iter_mut().zip(r).for_each(|(a, v)| *a += f64::from(v));
        count += 1.0;
    }
    Ok(acc.map(|a| (a / count) as f32))
}

/// An error if any of a model's parameters is NaN or infinite after its update.
pub fn check_finite(params: &[f32]) -> Result<(), PpoError> {
    if params.iter().any(|v| !v.is_finite()) {
        return Err(PpoError::NonFinite("parameters after the update"));
    }
    Ok(())
}

/// `sum / n` as f32 (0 when `n` is 0).
pub fn mean(sum: f64, n: usize) -> f32 {
    if n == 0 {
        0.0
    } else {
        (sum / n as f64) as f32
    }
}

/// Implements [`Trajectory`] for rollouts with `envs`, `rewards`, `values`, `dones` and
/// `last_values` fields (generic over the type parameters listed after the type, if any).
#[macro_export]
macro_rules! trajectory {
    ($rollout:ty $(, <$($g:ident),*>)?) => {
        impl$(<$($g),*>)? $crate::onpolicy::Trajectory for $rollout {
            fn gae_input(&self) -> $crate::ppo::gae::GaeInput<'_> {
                $crate::ppo::gae::GaeInput {
                    envs: self.envs,
                    rewards: &self.rewards,
                    values: &self.values,
                    dones: &self.dones,
                    last_values: &self.last_values,
                }
            }
        }
    };
}

/// Implements the flat-parameter methods of a model that is one `flat: Vec<f32>` of
/// exactly `Self::LEN` values (parameters or their gradients, same layout): `zeroed`,
/// `from_flat` (`None` for a wrong length), `flat`, `flat_mut` and `add` (element by
/// element, in index order, so sums are the same for any thread count).
#[macro_export]
macro_rules! flat_params {
    ($model:ty $(, const $d:ident)?) => {
        impl$(<const $d: usize>)? $model {
            /// All zeros (a gradient accumulator).
            pub fn zeroed() -> Self {
                Self { flat: vec![0.0; Self::LEN] }
            }

            /// From a flat vector of exactly `LEN` values.
            pub fn from_flat(flat: Vec<f32>) -> Option<Self> {
                (flat.len() == Self::LEN).then_some(Self { flat })
            }

            /// The flat values.
            pub fn flat(&self) -> &[f32] {
                &self.flat
            }

            /// The flat values, mutably.
            pub fn flat_mut(&mut self) -> &mut [f32] {
                &mut self.flat
            }

            /// `self += other`, element by element in index order.
            pub fn add(&mut self, other: &Self) {
                self.flat.iter_mut().zip(&other.flat).for_each(|(a, b)| *a += *b);
            }
        }
    };
}

/// The deterministic per-env seeds of a fresh run's streams: `seed ^ salt ^ (e + 1) * k`.
pub fn stream_rngs(seed: u64, salt: u64, envs: usize) -> Vec<FirmwareRng> {
    (0..envs as u64)
        .map(|e| FirmwareRng::seed_from_u64(seed ^ salt ^ (e + 1).wrapping_mul(0xA076_1D64_78BD_642F)))
        .collect()
}
