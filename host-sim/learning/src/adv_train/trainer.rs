//! The training loop: rollout against the frozen victim, GAE, advantage normalisation,
//! update; all state that a checkpoint must hold is in [`AdvTrainState`].

use std::time::Instant;

use firmware::rng::FirmwareRng;

use super::config::AdvConfig;
use super::kind::HeadDriver;
use super::model::HeadModel;
use super::rollout::{collect, EnvSlot};
use super::update::{update, AdvTargets, AdvUpdateStats};
use crate::ppo::adam::Adam;
use crate::ppo::gae::{targets, GaeInput};
use crate::ppo::PpoError;
use crate::star_train::rollout::Setup;

/// One iteration's figures (one row of the learning curve).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdvIterationStats {
    /// Iteration number, from 1.
    pub iteration: u64,
    /// The victim's mean environment reward per control step (no fall penalty).
    pub victim_reward: f32,
    /// The victim's mean forward velocity, m/s.
    pub victim_velocity: f32,
    /// Falls per control step.
    pub fall_rate: f32,
    /// Mean L-infinity size of the perturbations (normalised units) over the active steps.
    pub perturbation_linf: f32,
    /// Mean std of the head's Gaussian after the update (network output units).
    pub mean_std: f32,
    /// Env control steps per second over the whole iteration (wall clock).
    pub steps_per_s: f32,
    /// Rollout wall time, s.
    pub sim_s: f32,
    /// Update wall time, s.
    pub update_s: f32,
    /// The update's losses.
    pub update: AdvUpdateStats,
}

/// Everything that evolves during training (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct AdvTrainState<const D: usize> {
    /// The run's configuration.
    pub cfg: AdvConfig,
    /// FNV-1a digest of the victim's weights (a resume must use the same victim).
    pub victim_digest: u64,
    /// Head, std and value function.
    pub model: HeadModel<D>,
    /// Adam's moments.
    pub adam: Adam,
    /// Per-env attack RNGs.
    pub rngs: Vec<FirmwareRng>,
    /// Per-env episode counters.
    pub episodes: Vec<u64>,
    /// Iterations done.
    pub iteration: u64,
    /// Env control steps done.
    pub env_steps: u64,
    /// Wall time spent training so far, s (over all resumed parts).
    pub wall_s: f64,
    /// The learning curve so far.
    pub history: Vec<AdvIterationStats>,
}

impl<const D: usize> AdvTrainState<D> {
    /// A fresh run: weights from the seed, per-env RNGs from `seed` and the env index. The
    /// head's width must be the kind's.
    pub fn new(cfg: AdvConfig, victim_digest: u64) -> Result<Self, PpoError> {
        cfg.validate()?;
        if cfg.kind.width() != D {
            return Err(PpoError::Config(format!(
                "{} has {} outputs, not {D}",
                cfg.kind.name(),
                cfg.kind.width()
            )));
        }
        let rngs = (0..cfg.envs as u64)
            .map(|e| {
                FirmwareRng::seed_from_u64(
                    cfg.seed ^ 0x4144_5652 ^ (e + 1).wrapping_mul(0xA076_1D64_78BD_642F),
                )
            })
            .collect();
        Ok(Self {
            victim_digest,
            model: HeadModel::init(cfg.seed, cfg.init_std),
            adam: Adam::new(HeadModel::<D>::LEN),
            rngs,
            episodes: vec![0; cfg.envs],
            iteration: 0,
            env_steps: 0,
            wall_s: 0.0,
            history: Vec::new(),
            cfg,
        })
    }
}

fn mean(sum: f64, n: usize) -> f32 {
    if n == 0 {
        0.0
    } else {
        (sum / n as f64) as f32
    }
}

/// Runs one iteration with `envs` (one slot per env, their RNGs and counters replaced from
/// the state) and appends its figures to the history.
pub fn run_iteration<const D: usize, K: HeadDriver<D>>(
    state: &mut AdvTrainState<D>,
    setup: &Setup<'_>,
    envs: &mut [EnvSlot],
) -> Result<AdvIterationStats, PpoError> {
    let cfg = state.cfg.clone();
    crate::ppo::error::check_len("env slots", cfg.envs, envs.len())?;
    let t0 = Instant::now();
    for (i, s) in envs.iter_mut().enumerate() {
        s.rng = state.rngs[i].clone();
        s.episodes = state.episodes[i];
    }
    let collected = collect::<D, K>(&cfg, setup, &state.model, envs);
    for (i, s) in envs.iter().enumerate() {
        state.rngs[i] = s.rng.clone();
        state.episodes[i] = s.episodes;
    }
    let ro = collected?;
    let sim_s = t0.elapsed().as_secs_f32();
    let t1 = Instant::now();
    let n = ro.rewards.len();
    let input = GaeInput {
        envs: cfg.envs,
        rewards: &ro.rewards,
        values: &ro.values,
        dones: &ro.dones,
        last_values: &ro.last_values,
    };
    let (adv, ret) = targets(cfg.gae(), &input)?;
    let up = update(
        &cfg,
        &mut state.model,
        &mut state.adam,
        &ro,
        &AdvTargets { advantages: &adv, returns: &ret },
    )?;
    let update_s = t1.elapsed().as_secs_f32();
    let wall = t0.elapsed().as_secs_f64();
    state.iteration += 1;
    state.env_steps += n as u64;
    state.wall_s += wall;
    let active = ro.active.iter().filter(|a| **a).count();
    let stats = AdvIterationStats {
        iteration: state.iteration,
        victim_reward: mean(ro.victim_reward_sum, n),
        victim_velocity: mean(ro.velocity_sum, n),
        fall_rate: mean(ro.dones.iter().filter(|d| **d).count() as f64, n),
        perturbation_linf: mean(ro.linf_sum, active),
        mean_std: state.model.std().iter().sum::<f32>() / D as f32,
        steps_per_s: (n as f64 / wall) as f32,
        sim_s,
        update_s,
        update: up,
    };
    state.history.push(stats);
    Ok(stats)
}
