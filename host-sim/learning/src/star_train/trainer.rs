//! The training loop (Algorithm 1): rollout against the frozen victim, GAE (lambda 0.95),
//! advantage normalisation, update, through the on-policy core
//! ([`crate::onpolicy::attacker`]); all state that a checkpoint must hold is in
//! [`StarTrainState`].

use super::config::StarConfig;
use super::model::AdvModel;
use super::rollout::{EnvSlot, MaskSampler, Setup};
use super::update::{update, StarUpdateStats};
use crate::onpolicy::attacker::{AttackModel, AttackerState};
use crate::onpolicy::mean;
use crate::onpolicy::rollout::{self, AttackerRow};
use crate::ppo::PpoError;

/// STAR's own columns of a curve row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaskFigures {
    /// Mean entropy of the sampled masks' distributions `H(nu(. | s))`, nats (of 34 ln 2 =
    /// 23.57 at most), over the active steps of the rollout.
    pub mask_entropy: f32,
    /// Mean fraction of dimensions selected (`M_i = 1`) over the active steps.
    pub mask_selected: f32,
}

crate::columns!(MaskFigures [mask_entropy, mask_selected]);

/// One iteration's figures (one row of the learning curve).
pub type StarIterationStats = AttackerRow<MaskFigures, StarUpdateStats>;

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
    rollout::run_iteration::<MaskSampler, _, _>(state, setup, envs, update, |ro, _| MaskFigures {
        mask_entropy: mean(ro.sums.entropy, ro.active_count()),
        mask_selected: mean(ro.sums.selected, ro.active_count()),
    })
}
