//! The optimal and PA-AD heads' rollout: the shared attacker rollout
//! ([`crate::onpolicy::rollout`]) with the firmware attack over the current head, sampling
//! its Gaussian; its sum is the perturbations' sizes.

use firmware::attack::learned::HeadBody;
use firmware::attack::{Attack, AttackContext};
use firmware::obs::{NormObs, Perturbation};
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;

use super::config::AdvConfig;
use super::kind::HeadDriver;
use super::model::HeadModel;
pub use crate::onpolicy::attacker::{EnvSlot, Setup};
use crate::onpolicy::rollout::{self, AttackRollout, Drawn, Sampler, Sums};
use crate::ppo::gaussian::log_prob;
use crate::ppo::PpoError;

/// The stored samples of one iteration (time-major): the actions are the head's draws
/// (zeros for inactive samples); a sample is active when the attack ran.
pub type AdvRollout<const D: usize> = AttackRollout<[f32; D], LinfSums>;

/// The perturbations' sizes summed over the active samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinfSums {
    /// Sum of the perturbations' L-infinity sizes (normalised units).
    pub linf: f64,
}

impl Sums for LinfSums {
    fn add(&mut self, one: &Self) {
        self.linf += one.linf;
    }
}

/// A firmware attack that remembers the clean state of its last tick.
pub struct Recorded<A> {
    attack: A,
    clean: Option<NormObs>,
    linf: f32,
}

impl<A: Attack> Attack for Recorded<A> {
    fn begin_episode(&mut self) {
        self.attack.begin_episode();
    }
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let eta = self.attack.perturb(ctx, rng);
        self.clean = Some(*ctx.clean);
        self.linf = eta.linf();
        eta
    }
}

/// A head of `D` outputs driving the firmware attack of `K` as the rollout's sampler.
pub struct HeadSampler<const D: usize, K>(std::marker::PhantomData<K>);

impl<const D: usize, K: HeadDriver<D>> Sampler for HeadSampler<D, K> {
    type Config = AdvConfig;
    type Model = HeadModel<D>;
    type Action = [f32; D];
    type Sums = LinfSums;
    type Body = plant::params::Params<HeadBody<D>>;
    type Attack<'b> = Recorded<K::Attack<'b>>;
    const IDLE: [f32; D] = [0.0; D];
    fn body(model: &HeadModel<D>) -> Self::Body {
        model.head_body()
    }
    fn attack<'b>(body: &'b Self::Body, cfg: &AdvConfig) -> Result<Self::Attack<'b>, PpoError> {
        let attack = K::build(body.get(), cfg.realiser_steps)
            .map_err(|e| PpoError::Config(format!("adversary network rejected: {e:?}")))?;
        Ok(Recorded { attack, clean: None, linf: 0.0 })
    }
    /// The head's action and the mean it was drawn around (the firmware head's own pass:
    /// the same bits as the trainer's, whose normaliser is the identity).
    fn take(
        attack: &mut Self::Attack<'_>,
        _: &AdvConfig,
        model: &HeadModel<D>,
    ) -> Option<Drawn<[f32; D], LinfSums>> {
        let state = attack.clean.take()?.0;
        Some(match K::last_action(&attack.attack) {
            Some((a, mean)) => Drawn {
                state,
                action: a,
                log_prob: log_prob(&a, &mean, model.std()),
                active: true,
                sums: LinfSums { linf: f64::from(attack.linf) },
            },
            None => {
                Drawn { state, action: [0.0; D], log_prob: 0.0, active: false, sums: LinfSums::default() }
            }
        })
    }
}

/// Starts a new episode in every env and collects `cfg.steps` steps of all of them with the
/// current head of `model`.
pub fn collect<const D: usize, K: HeadDriver<D>>(
    cfg: &AdvConfig,
    setup: &Setup<'_>,
    model: &HeadModel<D>,
    slots: &mut [EnvSlot],
) -> Result<AdvRollout<D>, PpoError> {
    rollout::collect::<HeadSampler<D, K>>(cfg, setup, model, slots)
}
