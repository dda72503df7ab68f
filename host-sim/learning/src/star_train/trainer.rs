//! The training loop (Algorithm 1): rollout against the frozen victim, GAE (lambda 0.95),
//! advantage normalisation, update, through the on-policy core
//! ([`crate::onpolicy::attacker`]); all state that a checkpoint must hold is in
//! [`StarTrainState`].

use super::config::StarConfig;
use super::model::AdvModel;
use super::rollout::{collect, EnvSlot, Setup};
use super::update::{update, StarUpdateStats};
use crate::onpolicy::attacker::{AttackModel, AttackerState};
use crate::onpolicy::mean;
use crate::onpolicy::Targets;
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

/// Everything that evolves during training (all of it goes into a checkpoint): the core's
/// attacker state over the mask network and its value function.
pub type StarTrainState = AttackerState<StarConfig, AdvModel, StarIterationStats>;

crate::attack_config!(StarConfig);

impl AttackModel<StarConfig> for AdvModel {
    const LEN: usize = AdvModel::LEN;
    const STREAM_SALT: u64 = 0x9E37_79B9;
    fn fits(_: &StarConfig) -> Result<(), String> {
        Ok(())
    }
    fn fresh(cfg: &StarConfig) -> Self {
        AdvModel::init(cfg.seed)
    }
    fn values(&self) -> &[f32] {
        self.flat()
    }
    fn from_values(flat: Vec<f32>) -> Option<Self> {
        AdvModel::from_flat(flat)
    }
    fn value_of(&self, s: &[f32; firmware::obs::OBS_DIM], scale: f32) -> f32 {
        AdvModel::value_of(self, s, scale)
    }
}

/// The FNV-1a digest of a victim body's values (bit patterns, in order).
pub fn victim_digest(victim: &firmware::policy::VictimBody) -> u64 {
    plant::victim::net_digest(victim)
}

/// Runs one iteration with `envs` (one slot per env, their RNGs and counters replaced from
/// the state) and appends its figures to the history.
pub fn run_iteration(
    state: &mut StarTrainState,
    setup: &Setup<'_>,
    envs: &mut [EnvSlot],
) -> Result<StarIterationStats, PpoError> {
    let (ro, up, times) = state.iterate(
        envs,
        |cfg, model, slots| collect(cfg, setup, model, slots),
        |cfg, model, adam, ro, (advantages, returns)| {
            update(cfg, model, adam, ro, &Targets { advantages, returns })
        },
    )?;
    let n = ro.rewards.len();
    let active = ro.active.iter().filter(|a| **a).count();
    let stats = StarIterationStats {
        iteration: state.iteration,
        victim_reward: mean(ro.victim_reward_sum, n),
        victim_velocity: mean(ro.velocity_sum, n),
        fall_rate: mean(ro.dones.iter().filter(|d| **d).count() as f64, n),
        mask_entropy: mean(ro.sums.entropy, active),
        mask_selected: mean(ro.sums.selected, active),
        steps_per_s: times.steps_per_s(n),
        sim_s: times.sim_s,
        update_s: times.update_s,
        update: up,
    };
    state.history.push(stats);
    Ok(stats)
}
