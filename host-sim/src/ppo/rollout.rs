//! Collecting one iteration's rollout: every env reset, then `steps` control steps of all
//! envs in parallel (rayon), each env with its own seeded noise RNG, so the result does not
//! depend on the number of threads. Samples are stored time-major (`t * envs + e`).
//!
//! As RaiSim's `VectorizedEnvironment`, each step's raw observations of all envs are merged
//! into the running normaliser (in env order) before they are normalised and acted on; a
//! fall adds the terminal reward and resets that env to its next episode start.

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
}

fn reset_slot<T: Task>(slot: &mut EnvSlot<'_, T>, index: usize, envs: usize) -> Result<(), PpoError> {
    let k = slot.episodes * envs as u64 + index as u64;
    slot.episodes += 1;
    slot.raw = slot.task.reset(k).map_err(|e| PpoError::Env { env: index, message: e.to_string() })?;
    Ok(())
}

fn value_of(model: &ActorCritic, s: &[f32; OBS_DIM]) -> f32 {
    let mut tr: Trace<128, 1> = Trace::default();
    let mut v = [0.0f32; 1];
    model.critic().forward(s, &mut tr, &mut v);
    v[0]
}

fn step_slot<T: Task>(
    model: &ActorCritic,
    cfg: &PpoConfig,
    stats: &([f32; OBS_DIM], [f32; OBS_DIM]),
    slot: &mut EnvSlot<'_, T>,
    index: usize,
) -> Result<Sample, PpoError> {
    let s = normalise(&slot.raw, &stats.0, &stats.1);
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
        reset_slot(slot, index, cfg.envs)?;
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
    })
}

fn merge_observations<T>(
    norm: &mut RunningNorm,
    slots: &[EnvSlot<'_, T>],
) -> ([f32; OBS_DIM], [f32; OBS_DIM]) {
    let batch: Vec<[f32; OBS_DIM]> = slots.iter().map(|s| s.raw).collect();
    norm.update(&batch);
    norm.frozen()
}

/// Resets every env and collects `cfg.steps` steps of all of them.
pub fn collect<T: Task>(
    cfg: &PpoConfig,
    model: &ActorCritic,
    norm: &mut RunningNorm,
    slots: &mut [EnvSlot<'_, T>],
) -> Result<Rollout, PpoError> {
    super::error::check_len("env slots", cfg.envs, slots.len())?;
    let envs = cfg.envs;
    slots.par_iter_mut().enumerate().try_for_each(|(i, s)| reset_slot(s, i, envs))?;
    let n = envs * cfg.steps;
    let mut ro = Rollout { envs, sigma: *model.std(), ..Rollout::default() };
    for v in [&mut ro.log_prob, &mut ro.values, &mut ro.rewards] {
        v.reserve(n);
    }
    for _t in 0..cfg.steps {
        let stats = merge_observations(norm, slots);
        let samples: Vec<Sample> = slots
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| step_slot(model, cfg, &stats, s, i))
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
        }
    }
    let stats = merge_observations(norm, slots);
    ro.last_values =
        slots.par_iter_mut().map(|s| value_of(model, &normalise(&s.raw, &stats.0, &stats.1))).collect();
    Ok(ro)
}
