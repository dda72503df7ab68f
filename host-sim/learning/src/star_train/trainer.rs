//! The training loop (Algorithm 1): rollout against the frozen victim, GAE (lambda 0.95),
//! advantage normalisation, update; all state that a checkpoint must hold is in
//! [`StarTrainState`].

use std::time::Instant;

use firmware::rng::FirmwareRng;

use super::config::StarConfig;
use super::model::AdvModel;
use super::rollout::{collect, EnvSlot, Setup};
use super::update::{update, StarTargets, StarUpdateStats};
use crate::ppo::adam::Adam;
use crate::ppo::gae::{targets, GaeInput};
use crate::ppo::PpoError;

/// One iteration's figures (one row of the learning curve).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StarIterationStats {
    /// Iteration number, from 1.
    pub iteration: u64,
    /// The victim's mean environment reward per control step (no fall penalty).
    pub victim_reward: f32,
    /// The victim's mean forward velocity, m/s.
    pub victim_velocity: f32,
    /// Falls per control step.
    pub fall_rate: f32,
    /// Mean entropy of the sampled masks' distributions `H(nu(. | s))`, nats (of 34 ln 2 =
    /// 23.57 at most), over the active steps of the rollout.
    pub mask_entropy: f32,
    /// Mean fraction of dimensions selected (`M_i = 1`) over the active steps.
    pub mask_selected: f32,
    /// Env control steps per second over the whole iteration (wall clock).
    pub steps_per_s: f32,
    /// Rollout wall time, s.
    pub sim_s: f32,
    /// Update wall time, s.
    pub update_s: f32,
    /// The update's losses.
    pub update: StarUpdateStats,
}

/// Everything that evolves during training (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct StarTrainState {
    /// The run's configuration.
    pub cfg: StarConfig,
    /// FNV-1a digest of the victim's weights image body (a resume must use the same victim).
    pub victim_digest: u64,
    /// Mask network and value function.
    pub model: AdvModel,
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
    pub history: Vec<StarIterationStats>,
}

impl StarTrainState {
    /// A fresh run: weights from the seed, per-env RNGs from `seed` and the env index.
    pub fn new(cfg: StarConfig, victim_digest: u64) -> Result<Self, PpoError> {
        cfg.validate()?;
        let rngs = (0..cfg.envs as u64)
            .map(|e| {
                FirmwareRng::seed_from_u64(
                    cfg.seed ^ 0x9E37_79B9 ^ (e + 1).wrapping_mul(0xA076_1D64_78BD_642F),
                )
            })
            .collect();
        Ok(Self {
            victim_digest,
            model: AdvModel::init(cfg.seed),
            adam: Adam::new(AdvModel::LEN),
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

/// The FNV-1a digest of a victim body's values (bit patterns, in order).
pub fn victim_digest(victim: &firmware::policy::VictimBody) -> u64 {
    plant::victim::net_digest(victim)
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
pub fn run_iteration(
    state: &mut StarTrainState,
    setup: &Setup<'_>,
    envs: &mut [EnvSlot],
) -> Result<StarIterationStats, PpoError> {
    let cfg = state.cfg.clone();
    crate::ppo::error::check_len("env slots", cfg.envs, envs.len())?;
    let t0 = Instant::now();
    for (i, s) in envs.iter_mut().enumerate() {
        s.rng = state.rngs[i].clone();
        s.episodes = state.episodes[i];
    }
    let collected = collect(&cfg, setup, &state.model, envs);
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
    let tg = StarTargets { advantages: &adv, returns: &ret };
    let up = update(&cfg, &mut state.model, &mut state.adam, &ro, &tg)?;
    let update_s = t1.elapsed().as_secs_f32();
    let wall = t0.elapsed().as_secs_f64();
    state.iteration += 1;
    state.env_steps += n as u64;
    state.wall_s += wall;
    let active = ro.active.iter().filter(|a| **a).count();
    let stats = StarIterationStats {
        iteration: state.iteration,
        victim_reward: mean(ro.victim_reward_sum, n),
        victim_velocity: mean(ro.velocity_sum, n),
        fall_rate: mean(ro.dones.iter().filter(|d| **d).count() as f64, n),
        mask_entropy: mean(ro.entropy_sum, active),
        mask_selected: mean(ro.selected_sum, active),
        steps_per_s: (n as f64 / wall) as f32,
        sim_s,
        update_s,
        update: up,
    };
    state.history.push(stats);
    Ok(stats)
}
