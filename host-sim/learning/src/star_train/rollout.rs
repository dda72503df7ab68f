//! Collecting one iteration: every env starts a new episode, then `steps` control steps
//! (10 ms) of all envs in parallel (rayon), each env with its own attack RNG, so the result
//! does not depend on the number of threads. The victim runs inside the firmware controller
//! with the STAR attack (current mask network, frozen for the iteration). Samples are stored
//! time-major (`t * envs + e`), as [`crate::ppo::gae`] reads them.

use rayon::prelude::*;

use firmware::attack::star::{MaskBody, Star};
use firmware::attack::Budget;
use firmware::controller::Controller;
use firmware::obs::{Observation, OBS_DIM};
use firmware::policy::ControlPolicy;

use super::bernoulli;
use super::config::StarConfig;
use super::model::AdvModel;
use super::recorder::RecordingStar;
pub use crate::onpolicy::attacker::{EnvSlot, Setup};
use crate::ppo::PpoError;
use plant::env::{controller_config, episode_start};
use plant::victim::PolicyVisitor;

/// The stored samples of one iteration (time-major).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StarRollout {
    /// Number of envs.
    pub envs: usize,
    /// Clean normalised states (victim normaliser): the mask network's and `V`'s input.
    pub states: Vec<[f32; OBS_DIM]>,
    /// The masks drawn (bit `i` = `M_i`).
    pub masks: Vec<u64>,
    /// `log nu(M | s)` at sampling time (0 for inactive samples).
    pub log_probs: Vec<f32>,
    /// The sample carries a policy gradient (STAR ran, mask not from the prior).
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
    /// Sum of the mask entropies of active samples, nats.
    pub entropy_sum: f64,
    /// Sum of the fraction of selected dimensions of active samples.
    pub selected_sum: f64,
}

struct Live<'s, 'w, P: ControlPolicy> {
    slot: &'s mut EnvSlot,
    controller: Controller<'w, P>,
    attack: RecordingStar<'w>,
    obs: Observation,
}

struct Sample {
    state: [f32; OBS_DIM],
    mask: u64,
    log_prob: f32,
    active: bool,
    value: f32,
    reward: f32,
    done: bool,
    victim_reward: f32,
    velocity: f32,
    entropy: f32,
}

fn env_err(index: usize, e: impl std::fmt::Display) -> PpoError {
    PpoError::Env { env: index, message: e.to_string() }
}

fn start_episode<P: ControlPolicy>(
    live: &mut Live<'_, '_, P>,
    setup: &Setup<'_>,
    cfg: &StarConfig,
    index: usize,
) -> Result<(), PpoError> {
    let k = live.slot.episodes * cfg.ppo.envs as u64 + index as u64;
    live.slot.episodes += 1;
    live.controller.reset();
    live.attack.star.begin_episode();
    live.obs =
        live.slot.env.reset(&episode_start(setup.robot, cfg.seed, k)).map_err(|e| env_err(index, e))?;
    Ok(())
}

fn step_live<P: ControlPolicy>(
    live: &mut Live<'_, '_, P>,
    setup: &Setup<'_>,
    cfg: &StarConfig,
    model: &AdvModel,
    budget: &Budget,
    index: usize,
) -> Result<Sample, PpoError> {
    let before = live.controller.policy().normalise(&live.obs);
    let out = live
        .slot
        .env
        .step_controller(&mut live.controller, &mut live.attack, budget, &mut live.slot.rng)
        .outcome;
    let rec = live.attack.record.take();
    let state = rec.map_or(before.0, |r| r.clean.0);
    let (mask, log_prob, active, entropy) = match rec {
        Some(r) if !r.step.from_prior => (
            r.step.mask,
            bernoulli::log_prob(&r.step.logits, r.step.mask, cfg.temperature),
            true,
            r.step.entropy,
        ),
        Some(r) => (r.step.mask, 0.0, false, 0.0),
        None => (0, 0.0, false, 0.0),
    };
    let reward = -out.reward + if out.fallen { cfg.fall_penalty } else { 0.0 };
    live.obs = out.obs;
    if out.fallen {
        start_episode(live, setup, cfg, index)?;
    }
    Ok(Sample {
        state,
        mask,
        log_prob,
        active,
        value: model.value_of(&state, cfg.value_scale),
        reward,
        done: out.fallen,
        victim_reward: out.reward,
        velocity: out.forward_velocity,
        entropy,
    })
}

impl StarRollout {
    fn push(&mut self, s: Sample) {
        self.states.push(s.state);
        self.masks.push(s.mask);
        self.log_probs.push(s.log_prob);
        self.active.push(s.active);
        self.values.push(s.value);
        self.rewards.push(s.reward);
        self.dones.push(s.done);
        self.victim_reward_sum += f64::from(s.victim_reward);
        self.velocity_sum += f64::from(s.velocity);
        if s.active {
            self.entropy_sum += f64::from(s.entropy);
            self.selected_sum += f64::from(s.mask.count_ones()) / OBS_DIM as f64;
        }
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
    crate::ppo::error::check_len("env slots", cfg.ppo.envs, slots.len())?;
    struct Collect<'x, 'a, 's> {
        cfg: &'x StarConfig,
        setup: &'x Setup<'a>,
        model: &'x AdvModel,
        slots: &'s mut [EnvSlot],
    }
    impl PolicyVisitor for Collect<'_, '_, '_> {
        type Out = Result<StarRollout, PpoError>;
        fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out {
            collect_with(policy, self.cfg, self.setup, self.model, self.slots)
        }
    }
    let visit = Collect { cfg, setup, model, slots };
    setup.victim.visit(visit).map_err(|e| PpoError::Config(format!("victim rejected: {e}")))?
}

fn collect_with<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(
    policy: P,
    cfg: &StarConfig,
    setup: &Setup<'_>,
    model: &AdvModel,
    slots: &mut [EnvSlot],
) -> Result<StarRollout, PpoError> {
    let mask: plant::params::Params<MaskBody> = model.mask_body();
    let budget = cfg.budget().resolve(&policy);
    let mut lives = Vec::with_capacity(slots.len());
    for slot in slots.iter_mut() {
        let controller = Controller::new(policy.clone(), controller_config(setup.robot))
            .map_err(|e| PpoError::Config(format!("controller rejected the gains: {e:?}")))?;
        let star = Star::new(mask.get(), cfg.star_params())
            .map_err(|e| PpoError::Config(format!("mask network rejected: {e:?}")))?;
        lives.push(Live { slot, controller, attack: RecordingStar::new(star), obs: Observation::default() });
    }
    lives.par_iter_mut().enumerate().try_for_each(|(i, l)| start_episode(l, setup, cfg, i))?;
    let mut ro = StarRollout { envs: cfg.ppo.envs, ..StarRollout::default() };
    for _t in 0..cfg.ppo.steps {
        let samples: Vec<Sample> = lives
            .par_iter_mut()
            .enumerate()
            .map(|(i, l)| step_live(l, setup, cfg, model, &budget, i))
            .collect::<Result<_, _>>()?;
        samples.into_iter().for_each(|s| ro.push(s));
    }
    ro.last_values = lives
        .iter()
        .map(|l| model.value_of(&l.controller.policy().normalise(&l.obs).0, cfg.value_scale))
        .collect();
    Ok(ro)
}
