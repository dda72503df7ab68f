//! Collecting one iteration's rollout: every env reset, then `steps` control steps of all
//! envs in parallel (rayon), each env with its own seeded noise RNG, so the result does not
//! depend on the number of threads. Samples are stored time-major (`t * envs + e`).
//!
//! As RaiSim's `VectorizedEnvironment`, each step's raw observations of all envs are merged
//! into the running normaliser (in env order) before they are normalised and acted on; a
//! fall adds the terminal reward and resets that env to its next episode start.
//!
//! The hook of adversarial training is [`ObsPerturbation`]: after normalisation, each env's
//! observation may be perturbed before the actor acts on it and the critic values it (the
//! stored sample is the perturbed observation, so the policy also learns from what it saw,
//! as ATLA / SA-PPO). Plain PPO passes [`Clean`], which changes nothing.

use rayon::prelude::*;

use firmware::mlp::Trace;
use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::policy::VictimTrace;
use firmware::rng::FirmwareRng;

use super::config::PpoConfig;
use super::error::PpoError;
use super::gaussian::log_prob;
use super::model::ActorCritic;
use super::normalizer::{normalise, RunningNorm};
use super::task::Task;

/// A change to the normalised observation the actor and critic see (adversarial training).
/// `collect` calls [`ObsPerturbation::env`] once per env at the rollout's start,
/// [`ObsPerturbation::begin_episode`] after every reset of that env, and
/// [`ObsPerturbation::perturb`] on every observation it acts on or bootstraps from.
pub trait ObsPerturbation: Sync {
    /// Per-env state over one rollout (e.g. an attack's episode state and RNG).
    type Env: Send;
    /// The state of env `index` at the start of a rollout.
    fn env(&self, index: usize) -> Self::Env;
    /// The env starts a new episode.
    fn begin_episode(&self, env: &mut Self::Env);
    /// Perturbs `s` (normalised units) in place.
    fn perturb(&self, env: &mut Self::Env, s: &mut [f32; OBS_DIM]);
    /// Whether the running normaliser merges the rollout's raw observations (plain PPO:
    /// yes; a hook whose budget is stated in normalised units may freeze it).
    fn updates_normaliser(&self) -> bool {
        true
    }
}

/// No perturbation (plain PPO).
#[derive(Clone, Copy, Debug, Default)]
pub struct Clean;

impl ObsPerturbation for Clean {
    type Env = ();
    fn env(&self, _: usize) {}
    fn begin_episode(&self, _: &mut ()) {}
    fn perturb(&self, _: &mut (), _: &mut [f32; OBS_DIM]) {}
}

/// `s` after the hook, and the L-infinity size of the change.
fn perturbed<P: ObsPerturbation>(hook: &P, env: &mut P::Env, mut s: [f32; OBS_DIM]) -> ([f32; OBS_DIM], f32) {
    let clean = s;
    hook.perturb(env, &mut s);
    let linf = s.iter().zip(&clean).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    (s, linf)
}

/// One env's place in the rollout: its task, noise RNG and episode counter.
pub struct EnvSlot<'a, T> {
    /// The environment.
    pub task: &'a mut T,
    /// Action-noise generator (checkpointed).
    pub rng: FirmwareRng,
    /// Episodes started so far by this env (checkpointed); episode start `k` is
    /// `episodes * envs + index`, unique over the run.
    pub episodes: u64,
    /// The latest raw observation.
    pub raw: [f32; OBS_DIM],
}

/// The stored samples of one iteration (time-major).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    /// Number of envs.
    pub envs: usize,
    /// Normalised observations the actor saw.
    pub obs: Vec<[f32; OBS_DIM]>,
    /// Sampled actions, network output units.
    pub actions: Vec<[f32; NUM_JOINTS]>,
    /// Action means at sampling time.
    pub mu: Vec<[f32; NUM_JOINTS]>,
    /// Log-probabilities of the actions at sampling time.
    pub log_prob: Vec<f32>,
    /// Critic values at sampling time.
    pub values: Vec<f32>,
    /// Rewards (terminal reward included).
    pub rewards: Vec<f32>,
    /// The step ended in a fall.
    pub dones: Vec<bool>,
    /// Critic values at the observation after the last step, one per env.
    pub last_values: Vec<f32>,
    /// The action std during the rollout.
    pub sigma: [f32; NUM_JOINTS],
    /// Sum of forward velocities over the samples, m/s.
    pub forward_velocity_sum: f64,
    /// Sum over the samples of the L-infinity size of the hook's perturbation (normalised
    /// units; 0 for [`Clean`]).
    pub perturbation_linf_sum: f64,
}

struct Sample {
    obs: [f32; OBS_DIM],
    action: [f32; NUM_JOINTS],
    mu: [f32; NUM_JOINTS],
    log_prob: f32,
    value: f32,
    reward: f32,
    done: bool,
    forward_velocity: f32,
    perturbation_linf: f32,
}

fn reset_slot<T: Task, P: ObsPerturbation>(
    slot: &mut EnvSlot<'_, T>,
    hook: (&P, &mut P::Env),
    index: usize,
    envs: usize,
) -> Result<(), PpoError> {
    let k = slot.episodes * envs as u64 + index as u64;
    slot.episodes += 1;
    slot.raw = slot.task.reset(k).map_err(|e| PpoError::Env { env: index, message: e.to_string() })?;
    hook.0.begin_episode(hook.1);
    Ok(())
}

fn value_of(model: &ActorCritic, s: &[f32; OBS_DIM]) -> f32 {
    let mut tr: Trace<128, 1> = Trace::default();
    let mut v = [0.0f32; 1];
    model.critic().forward(s, &mut tr, &mut v);
    v[0]
}

fn step_slot<T: Task, P: ObsPerturbation>(
    model: &ActorCritic,
    cfg: &PpoConfig,
    stats: &([f32; OBS_DIM], [f32; OBS_DIM]),
    (slot, (hook, henv)): (&mut EnvSlot<'_, T>, (&P, &mut P::Env)),
    index: usize,
) -> Result<Sample, PpoError> {
    let (s, perturbation_linf) = perturbed(hook, henv, normalise(&slot.raw, &stats.0, &stats.1));
    let mut tr = VictimTrace::default();
    let mut mu = [0.0f32; NUM_JOINTS];
    model.actor().forward(&s, &mut tr, &mut mu);
    let sigma = model.std();
    let mut action = [0.0f32; NUM_JOINTS];
    for ((a, m), sg) in action.iter_mut().zip(&mu).zip(sigma) {
        *a = m + sg * slot.rng.gaussian();
    }
    let lp = log_prob(&action, &mu, sigma);
    let out = slot.task.step(&action);
    let mut reward = out.reward;
    slot.raw = out.obs;
    if out.fallen {
        reward += cfg.terminal_reward;
        reset_slot(slot, (hook, henv), index, cfg.envs)?;
    }
    let value = value_of(model, &s);
    Ok(Sample {
        obs: s,
        action,
        mu,
        log_prob: lp,
        value,
        reward,
        done: out.fallen,
        forward_velocity: out.forward_velocity,
        perturbation_linf,
    })
}

fn merge_observations<T>(
    norm: &mut RunningNorm,
    slots: &[EnvSlot<'_, T>],
    update: bool,
) -> ([f32; OBS_DIM], [f32; OBS_DIM]) {
    if update {
        let batch: Vec<[f32; OBS_DIM]> = slots.iter().map(|s| s.raw).collect();
        norm.update(&batch);
    }
    norm.frozen()
}

/// Resets every env and collects `cfg.steps` steps of all of them, each observation passed
/// through `hook` after normalisation.
pub fn collect<T: Task, P: ObsPerturbation>(
    cfg: &PpoConfig,
    model: &ActorCritic,
    norm: &mut RunningNorm,
    slots: &mut [EnvSlot<'_, T>],
    hook: &P,
) -> Result<Rollout, PpoError> {
    super::error::check_len("env slots", cfg.envs, slots.len())?;
    let envs = cfg.envs;
    let update_norm = hook.updates_normaliser();
    let mut hooks: Vec<P::Env> = (0..envs).map(|i| hook.env(i)).collect();
    slots
        .par_iter_mut()
        .zip(hooks.par_iter_mut())
        .enumerate()
        .try_for_each(|(i, (s, h))| reset_slot(s, (hook, h), i, envs))?;
    let n = envs * cfg.steps;
    let mut ro = Rollout { envs, sigma: *model.std(), ..Rollout::default() };
    for v in [&mut ro.log_prob, &mut ro.values, &mut ro.rewards] {
        v.reserve(n);
    }
    for _t in 0..cfg.steps {
        let stats = merge_observations(norm, slots, update_norm);
        let samples: Vec<Sample> = slots
            .par_iter_mut()
            .zip(hooks.par_iter_mut())
            .enumerate()
            .map(|(i, (s, h))| step_slot(model, cfg, &stats, (s, (hook, h)), i))
            .collect::<Result<_, _>>()?;
        for s in samples {
            ro.obs.push(s.obs);
            ro.actions.push(s.action);
            ro.mu.push(s.mu);
            ro.log_prob.push(s.log_prob);
            ro.values.push(s.value);
            ro.rewards.push(s.reward);
            ro.dones.push(s.done);
            ro.forward_velocity_sum += s.forward_velocity as f64;
            ro.perturbation_linf_sum += s.perturbation_linf as f64;
        }
    }
    let stats = merge_observations(norm, slots, update_norm);
    ro.last_values = slots
        .par_iter_mut()
        .zip(hooks.par_iter_mut())
        .map(|(s, h)| value_of(model, &perturbed(hook, h, normalise(&s.raw, &stats.0, &stats.1)).0))
        .collect();
    Ok(ro)
}
