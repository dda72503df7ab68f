//! The training loop: rollout against the frozen victim, GAE, advantage normalisation,
//! update, through the on-policy core ([`crate::onpolicy::attacker`]); all state that a
//! checkpoint must hold is in [`AdvTrainState`].

use super::config::AdvConfig;
use super::kind::HeadDriver;
use super::model::HeadModel;
use super::rollout::{EnvSlot, HeadSampler};
use super::update::{update, AdvUpdateStats};
use crate::onpolicy::attacker::{AttackModel, AttackerState, Setup};
use crate::onpolicy::mean;
use crate::onpolicy::rollout::{self, AttackerRow};
use crate::ppo::PpoError;

/// A head's own columns of a curve row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeadFigures {
    /// Mean L-infinity size of the perturbations (normalised units) over the active steps.
    pub perturbation_linf: f32,
    /// Mean std of the head's Gaussian after the update (network output units).
    pub mean_std: f32,
}

crate::columns!(HeadFigures [perturbation_linf, mean_std]);

/// One iteration's figures (one row of the learning curve).
pub type AdvIterationStats = AttackerRow<HeadFigures, AdvUpdateStats>;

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
    rollout::run_iteration::<HeadSampler<D, K>, _, _>(state, setup, envs, update, |ro, model| HeadFigures {
        perturbation_linf: mean(ro.sums.linf, ro.active_count()),
        mean_std: model.std().iter().sum::<f32>() / D as f32,
    })
}
