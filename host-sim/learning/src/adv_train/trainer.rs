//! The training loop: rollout against the frozen victim, GAE, advantage normalisation,
//! update, through the on-policy core ([`crate::onpolicy::attacker`]); all state that a
//! checkpoint must hold is in [`AdvTrainState`].

use super::config::AdvConfig;
use super::kind::HeadDriver;
use super::model::HeadModel;
use super::rollout::{collect, EnvSlot};
use super::update::{update, AdvUpdateStats};
use crate::onpolicy::attacker::{AttackModel, AttackerState, Setup};
use crate::onpolicy::mean;
use crate::onpolicy::Targets;
use crate::ppo::PpoError;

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

/// Everything that evolves during training (all of it goes into a checkpoint): the core's
/// attacker state over a head of `D` outputs, its std and its value function.
pub type AdvTrainState<const D: usize> = AttackerState<AdvConfig, HeadModel<D>, AdvIterationStats>;

crate::attack_config!(AdvConfig);

impl<const D: usize> AttackModel<AdvConfig> for HeadModel<D> {
    const LEN: usize = HeadModel::<D>::LEN;
    const STREAM_SALT: u64 = 0x4144_5652;
    /// The head's width must be the kind's.
    fn fits(cfg: &AdvConfig) -> Result<(), String> {
        if cfg.kind.width() == D {
            Ok(())
        } else {
            Err(format!("{} has {} outputs, not {D}", cfg.kind.name(), cfg.kind.width()))
        }
    }
    fn fresh(cfg: &AdvConfig) -> Self {
        HeadModel::init(cfg.seed, cfg.init_std)
    }
    fn values(&self) -> &[f32] {
        self.flat()
    }
    fn from_values(flat: Vec<f32>) -> Option<Self> {
        HeadModel::from_flat(flat)
    }
    fn value_of(&self, s: &[f32; firmware::obs::OBS_DIM], scale: f32) -> f32 {
        HeadModel::value_of(self, s, scale)
    }
}

/// Runs one iteration with `envs` (one slot per env, their RNGs and counters replaced from
/// the state) and appends its figures to the history.
pub fn run_iteration<const D: usize, K: HeadDriver<D>>(
    state: &mut AdvTrainState<D>,
    setup: &Setup<'_>,
    envs: &mut [EnvSlot],
) -> Result<AdvIterationStats, PpoError> {
    let (ro, up, times) = state.iterate(
        envs,
        |cfg, model, slots| collect::<D, K>(cfg, setup, model, slots),
        |cfg, model, adam, ro, (advantages, returns)| {
            update(cfg, model, adam, ro, &Targets { advantages, returns })
        },
    )?;
    let n = ro.rewards.len();
    let active = ro.active.iter().filter(|a| **a).count();
    let stats = AdvIterationStats {
        iteration: state.iteration,
        victim_reward: mean(ro.victim_reward_sum, n),
        victim_velocity: mean(ro.velocity_sum, n),
        fall_rate: mean(ro.dones.iter().filter(|d| **d).count() as f64, n),
        perturbation_linf: mean(ro.sums.linf, active),
        mean_std: state.model.std().iter().sum::<f32>() / D as f32,
        steps_per_s: times.steps_per_s(n),
        sim_s: times.sim_s,
        update_s: times.update_s,
        update: up,
    };
    state.history.push(stats);
    Ok(stats)
}
