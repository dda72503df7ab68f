//! STAR's rollout: the shared attacker rollout ([`crate::onpolicy::rollout`]) with the
//! firmware STAR attack over the current mask network, recording each step's mask; its
//! sums are the masks' entropies and selected fractions.

use firmware::attack::star::{MaskBody, Star};
use firmware::obs::OBS_DIM;

use super::bernoulli;
use super::config::StarConfig;
use super::model::AdvModel;
use super::recorder::RecordingStar;
pub use crate::onpolicy::attacker::{EnvSlot, Setup};
use crate::onpolicy::rollout::{self, AttackRollout, Drawn, Sampler, Sums};
use crate::ppo::PpoError;

/// The stored samples of one iteration (time-major): the actions are the masks drawn
/// (bit `i` = `M_i`); a sample is active when STAR ran and its mask was not from the prior.
pub type StarRollout = AttackRollout<u64, MaskSums>;

/// The masks' figures summed over the active samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaskSums {
    /// Sum of the mask entropies, nats.
    pub entropy: f64,
    /// Sum of the fraction of selected dimensions.
    pub selected: f64,
}

impl Sums for MaskSums {
    fn add(&mut self, one: &Self) {
        self.entropy += one.entropy;
        self.selected += one.selected;
    }
}

/// STAR's mask as the rollout's sampler.
pub struct MaskSampler;

impl Sampler for MaskSampler {
    type Config = StarConfig;
    type Model = AdvModel;
    type Action = u64;
    type Sums = MaskSums;
    type Body = plant::params::Params<MaskBody>;
    type Attack<'b> = RecordingStar<'b>;
    const IDLE: u64 = 0;
    fn body(model: &AdvModel) -> Self::Body {
        model.mask_body()
    }
    fn attack<'b>(body: &'b Self::Body, cfg: &StarConfig) -> Result<RecordingStar<'b>, PpoError> {
        let star = Star::new(body.get(), cfg.star_params())
            .map_err(|e| PpoError::Config(format!("mask network rejected: {e:?}")))?;
        Ok(RecordingStar::new(star))
    }
    fn take(attack: &mut RecordingStar<'_>, cfg: &StarConfig, _: &AdvModel) -> Option<Drawn<u64, MaskSums>> {
        let r = attack.record.take()?;
        let (state, mask) = (r.clean.0, r.step.mask);
        Some(if r.step.from_prior {
            Drawn { state, action: mask, log_prob: 0.0, active: false, sums: MaskSums::default() }
        } else {
            let sums = MaskSums {
                entropy: f64::from(r.step.entropy),
                selected: f64::from(mask.count_ones()) / OBS_DIM as f64,
            };
            let log_prob = bernoulli::log_prob(&r.step.logits, mask, cfg.temperature);
            Drawn { state, action: mask, log_prob, active: true, sums }
        })
    }
}

/// Starts a new episode in every env and collects `cfg.steps` steps of all of them with the
/// current mask network of `model`.
pub fn collect(
    cfg: &StarConfig,
    setup: &Setup<'_>,
    model: &AdvModel,
    slots: &mut [EnvSlot],
) -> Result<StarRollout, PpoError> {
    rollout::collect::<MaskSampler>(cfg, setup, model, slots)
}
