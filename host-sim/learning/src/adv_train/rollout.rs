//! Collecting one iteration: every env starts a new episode, then `steps` control steps
//! (10 ms) of all envs in parallel (rayon), each env with its own attack RNG, so the result
//! does not depend on the number of threads. The victim runs inside the firmware controller
//! with the firmware attack over the current head (frozen for the iteration), sampling its
//! Gaussian. Samples are stored time-major (`t * envs + e`), as [`crate::ppo::gae`] reads
//! them.

use rayon::prelude::*;

use firmware::attack::{Attack, AttackContext, Budget};
use firmware::controller::Controller;
use firmware::obs::{NormObs, Observation, Perturbation, OBS_DIM};
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;

use super::config::AdvConfig;
use super::kind::HeadDriver;
use super::model::HeadModel;
pub use crate::onpolicy::attacker::{EnvSlot, Setup};
use crate::ppo::gaussian::log_prob;
use crate::ppo::PpoError;
use plant::env::{controller_config, episode_start};
use plant::victim::PolicyVisitor;

/// The stored samples of one iteration (time-major).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AdvRollout<const D: usize> {
    /// Number of envs.
    pub envs: usize,
    /// Clean normalised states (victim normaliser): the head's and `V`'s input.
    pub states: Vec<[f32; OBS_DIM]>,
    /// The head's sampled actions (zeros for inactive samples).
    pub actions: Vec<[f32; D]>,
    /// `log N(action; mean, std^2)` at sampling time (0 for inactive samples).
    pub log_probs: Vec<f32>,
    /// The attack ran (the controller was not in safe mode).
    pub active: Vec<bool>,
    /// `V(s)` at sampling time.
    pub values: Vec<f32>,
    /// Adversary rewards `-r_env + fall_penalty [fallen]`.
    pub rewards: Vec<f32>,
    /// The step ended in a fall (the episode ends).
    pub dones: Vec<bool>,
    /// `V` at the state after the last step, one per env.
    pub last_values: Vec<f32>,
    /// Sum of the victim's environment rewards (no fall penalty).
    pub victim_reward_sum: f64,
    /// Sum of forward velocities, m/s.
    pub velocity_sum: f64,
    /// Sum of the perturbations' L-infinity sizes (normalised units) of active samples.
    pub linf_sum: f64,
}

/// A firmware attack that remembers the clean state of its last tick.
struct Recorded<A> {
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

struct Live<'s, 'w, P: ControlPolicy, A> {
    slot: &'s mut EnvSlot,
    controller: Controller<'w, P>,
    attack: Recorded<A>,
    obs: Observation,
}

struct Sample<const D: usize> {
    state: [f32; OBS_DIM],
    /// The head's action and the mean it was drawn around (the firmware head's own pass:
    /// the same bits as the trainer's, whose normaliser is the identity).
    action: Option<([f32; D], [f32; D])>,
    value: f32,
    reward: f32,
    done: bool,
    victim_reward: f32,
    velocity: f32,
    linf: f32,
}

fn env_err(index: usize, e: impl std::fmt::Display) -> PpoError {
    PpoError::Env { env: index, message: e.to_string() }
}

fn start_episode<P: ControlPolicy, A: Attack>(
    live: &mut Live<'_, '_, P, A>,
    setup: &Setup<'_>,
    cfg: &AdvConfig,
    index: usize,
) -> Result<(), PpoError> {
    let k = live.slot.episodes * cfg.ppo.envs as u64 + index as u64;
    live.slot.episodes += 1;
    live.controller.reset();
    live.attack.begin_episode();
    live.obs =
        live.slot.env.reset(&episode_start(setup.robot, cfg.seed, k)).map_err(|e| env_err(index, e))?;
    Ok(())
}

fn step_live<const D: usize, K: HeadDriver<D>, P: ControlPolicy>(
    live: &mut Live<'_, '_, P, K::Attack<'_>>,
    setup: &Setup<'_>,
    cfg: &AdvConfig,
    model: &HeadModel<D>,
    budget: &Budget,
    index: usize,
) -> Result<Sample<D>, PpoError> {
    let before = live.controller.policy().normalise(&live.obs);
    let out = live
        .slot
        .env
        .step_controller(&mut live.controller, &mut live.attack, budget, &mut live.slot.rng)
        .outcome;
    let (state, action) = match live.attack.clean.take() {
        Some(clean) => (clean.0, K::last_action(&live.attack.attack)),
        None => (before.0, None),
    };
    let reward = -out.reward + if out.fallen { cfg.fall_penalty } else { 0.0 };
    live.obs = out.obs;
    if out.fallen {
        start_episode(live, setup, cfg, index)?;
    }
    Ok(Sample {
        state,
        action,
        value: model.value_of(&state, cfg.value_scale),
        reward,
        done: out.fallen,
        victim_reward: out.reward,
        velocity: out.forward_velocity,
        linf: if action.is_some() { live.attack.linf } else { 0.0 },
    })
}

impl<const D: usize> AdvRollout<D> {
    fn push(&mut self, s: Sample<D>, model: &HeadModel<D>) {
        let (action, log_prob, active) = match s.action {
            Some((a, mean)) => (a, log_prob(&a, &mean, model.std()), true),
            None => ([0.0; D], 0.0, false),
        };
        self.states.push(s.state);
        self.actions.push(action);
        self.log_probs.push(log_prob);
        self.active.push(active);
        self.values.push(s.value);
        self.rewards.push(s.reward);
        self.dones.push(s.done);
        self.victim_reward_sum += f64::from(s.victim_reward);
        self.velocity_sum += f64::from(s.velocity);
        self.linf_sum += f64::from(s.linf);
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
    crate::ppo::error::check_len("env slots", cfg.ppo.envs, slots.len())?;
    struct Collect<'x, 'a, 's, const D: usize, K> {
        cfg: &'x AdvConfig,
        setup: &'x Setup<'a>,
        model: &'x HeadModel<D>,
        slots: &'s mut [EnvSlot],
        _kind: std::marker::PhantomData<K>,
    }
    impl<const D: usize, K: HeadDriver<D>> PolicyVisitor for Collect<'_, '_, '_, D, K> {
        type Out = Result<AdvRollout<D>, PpoError>;
        fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out {
            collect_with::<D, K, P>(policy, self.cfg, self.setup, self.model, self.slots)
        }
    }
    let visit = Collect::<D, K> { cfg, setup, model, slots, _kind: std::marker::PhantomData };
    setup.victim.visit(visit).map_err(|e| PpoError::Config(format!("victim rejected: {e}")))?
}

fn collect_with<const D: usize, K: HeadDriver<D>, P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(
    policy: P,
    cfg: &AdvConfig,
    setup: &Setup<'_>,
    model: &HeadModel<D>,
    slots: &mut [EnvSlot],
) -> Result<AdvRollout<D>, PpoError> {
    let body = model.head_body();
    let budget = cfg.budget().resolve(&policy);
    let mut lives = Vec::with_capacity(slots.len());
    for slot in slots.iter_mut() {
        let controller = Controller::new(policy.clone(), controller_config(setup.robot))
            .map_err(|e| PpoError::Config(format!("controller rejected the gains: {e:?}")))?;
        let attack = K::build(body.get(), cfg.realiser_steps)
            .map_err(|e| PpoError::Config(format!("adversary network rejected: {e:?}")))?;
        let attack = Recorded { attack, clean: None, linf: 0.0 };
        lives.push(Live { slot, controller, attack, obs: Observation::default() });
    }
    lives.par_iter_mut().enumerate().try_for_each(|(i, l)| start_episode(l, setup, cfg, i))?;
    let mut ro = AdvRollout { envs: cfg.ppo.envs, ..AdvRollout::default() };
    for _t in 0..cfg.ppo.steps {
        let samples: Vec<Sample<D>> = lives
            .par_iter_mut()
            .enumerate()
            .map(|(i, l)| step_live::<D, K, P>(l, setup, cfg, model, &budget, i))
            .collect::<Result<_, _>>()?;
        samples.into_iter().for_each(|s| ro.push(s, model));
    }
    ro.last_values = lives
        .iter()
        .map(|l| model.value_of(&l.controller.policy().normalise(&l.obs).0, cfg.value_scale))
        .collect();
    Ok(ro)
}
