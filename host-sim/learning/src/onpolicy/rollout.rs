//! An attacker's rollout against the frozen victim, for every learner that draws an action
//! per control tick (STAR's mask, a Gaussian head): every env starts a new episode, then
//! `steps` control steps (10 ms) of all envs in parallel (rayon), each env with its own
//! attack RNG, so the result does not depend on the number of threads. The victim runs
//! inside the firmware controller with the learner's firmware attack over its current
//! network (frozen for the iteration). Samples are stored time-major (`t * envs + e`), as
//! [`crate::ppo::gae`] reads them. A learner says what its attack is and what it drew
//! ([`Sampler`]); the loop, the episode starts and the buffers are shared, and so are one
//! iteration ([`run_iteration`]) and its curve row ([`AttackerRow`]).

use rayon::prelude::*;

use firmware::attack::{Attack, Budget};
use firmware::controller::Controller;
use firmware::obs::{Observation, OBS_DIM};
use firmware::policy::ControlPolicy;
use plant::env::{controller_config, episode_start};
use plant::victim::PolicyVisitor;

use std::ops::Range;

use super::attacker::{AttackConfig, AttackModel, AttackerState, EnvSlot, Setup};
use super::curves::{Columns, FloatRow};
use super::{mean, minibatch_means, PpoHyper, Targets};
use crate::ppo::adam::Adam;
use crate::ppo::PpoError;

/// The stored samples of one iteration (time-major) with actions `A` and the learner's
/// own sums `S`.
#[derive(Clone, Debug, PartialEq)]
pub struct AttackRollout<A, S> {
    /// Number of envs.
    pub envs: usize,
    /// Clean normalised states (victim normaliser): the attacker's and `V`'s input.
    pub states: Vec<[f32; OBS_DIM]>,
    /// The actions drawn (the learner's idle action where the attack did not run).
    pub actions: Vec<A>,
    /// The action's log-probability at sampling time (0 for inactive samples).
    pub log_probs: Vec<f32>,
    /// The sample carries a policy gradient.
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
    /// The learner's own sums over the samples, in sample order.
    pub sums: S,
}

impl<A, S: Default> AttackRollout<A, S> {
    /// No samples yet, of `envs` envs.
    pub fn empty(envs: usize) -> Self {
        Self {
            envs,
            states: Vec::new(),
            actions: Vec::new(),
            log_probs: Vec::new(),
            active: Vec::new(),
            values: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            last_values: Vec::new(),
            victim_reward_sum: 0.0,
            velocity_sum: 0.0,
            sums: S::default(),
        }
    }
}

impl<A, S> AttackRollout<A, S> {
    /// The number of active samples.
    pub fn active_count(&self) -> usize {
        self.active.iter().filter(|a| **a).count()
    }

    /// The number of samples that ended in a fall.
    pub fn falls(&self) -> usize {
        self.dones.iter().filter(|d| **d).count()
    }

    /// An update's minibatch loop over this rollout ([`minibatch_means`]): checks that the
    /// targets `tg` and the actions (`actions` names them in errors), log-probs, active
    /// flags and values hold one value per sample, then runs `step` on each minibatch of
    /// `ppo`'s passes and returns the means of its figures.
    pub fn minibatch_means<const N: usize>(
        &self,
        ppo: &PpoHyper,
        tg: &Targets<'_>,
        actions: &'static str,
        step: impl FnMut(Range<usize>) -> Result<[f32; N], PpoError>,
    ) -> Result<[f32; N], PpoError> {
        let lengths = [
            ("advantages", tg.advantages.len()),
            ("returns", tg.returns.len()),
            (actions, self.actions.len()),
            ("log-probs", self.log_probs.len()),
            ("active flags", self.active.len()),
            ("values", self.values.len()),
        ];
        minibatch_means(ppo.passes(self.states.len(), self.envs), &lengths, step)
    }
}

crate::trajectory!(AttackRollout<A, S>, <A, S>);

/// A learner's figures summed over a rollout (one sample's share, or the sum so far).
pub trait Sums: Default {
    /// `self += one`, field by field (in f64, in sample order).
    fn add(&mut self, one: &Self);
}

/// What the attack saw and drew on one tick.
pub struct Drawn<A, S> {
    /// The clean normalised state (victim normaliser).
    pub state: [f32; OBS_DIM],
    /// The action.
    pub action: A,
    /// Its log-probability under the sampling network.
    pub log_prob: f32,
    /// Whether it carries a policy gradient.
    pub active: bool,
    /// This sample's share of the learner's sums.
    pub sums: S,
}

/// What a learner's rollout is: its configuration and model, the firmware attack it runs
/// over the model's weights, and what that attack drew on a tick.
pub trait Sampler {
    /// The configuration.
    type Config: AttackConfig + Sync;
    /// The attacker's networks.
    type Model: AttackModel<Self::Config> + Sync;
    /// One tick's action.
    type Action: Copy + Send;
    /// The learner's sums.
    type Sums: Sums + Send;
    /// The weights the attacks borrow (made once per rollout).
    type Body;
    /// The firmware attack over a body, recording what it drew.
    type Attack<'b>: Attack + Send;
    /// The action stored where the attack did not run.
    const IDLE: Self::Action;
    /// The body of `model`'s current network.
    fn body(model: &Self::Model) -> Self::Body;
    /// One env's attack over `body`.
    fn attack<'b>(body: &'b Self::Body, cfg: &Self::Config) -> Result<Self::Attack<'b>, PpoError>;
    /// Takes what the attack saw and drew on the last tick (`None` where it did not run,
    /// the controller being in safe mode).
    fn take(
        attack: &mut Self::Attack<'_>,
        cfg: &Self::Config,
        model: &Self::Model,
    ) -> Option<Drawn<Self::Action, Self::Sums>>;
}

struct Live<'s, 'w, P: ControlPolicy, T> {
    slot: &'s mut EnvSlot,
    controller: Controller<'w, P>,
    attack: T,
    obs: Observation,
}

struct Sample<A, S> {
    drawn: Drawn<A, S>,
    value: f32,
    reward: f32,
    done: bool,
    victim_reward: f32,
    velocity: f32,
}

fn env_err(index: usize, e: impl std::fmt::Display) -> PpoError {
    PpoError::Env { env: index, message: e.to_string() }
}

fn start_episode<P: ControlPolicy, T: Attack>(
    live: &mut Live<'_, '_, P, T>,
    setup: &Setup<'_>,
    cfg: &impl AttackConfig,
    index: usize,
) -> Result<(), PpoError> {
    let k = live.slot.episodes * cfg.envs() as u64 + index as u64;
    live.slot.episodes += 1;
    live.controller.reset();
    live.attack.begin_episode();
    live.obs =
        live.slot.env.reset(&episode_start(setup.robot, cfg.seed(), k)).map_err(|e| env_err(index, e))?;
    Ok(())
}

fn step_live<L: Sampler, P: ControlPolicy>(
    live: &mut Live<'_, '_, P, L::Attack<'_>>,
    setup: &Setup<'_>,
    (cfg, model): (&L::Config, &L::Model),
    budget: &Budget,
    index: usize,
) -> Result<Sample<L::Action, L::Sums>, PpoError> {
    let before = live.controller.policy().normalise(&live.obs);
    let out = live
        .slot
        .env
        .step_controller(&mut live.controller, &mut live.attack, budget, &mut live.slot.rng)
        .outcome;
    let idle =
        || Drawn { state: before.0, action: L::IDLE, log_prob: 0.0, active: false, sums: L::Sums::default() };
    let drawn = L::take(&mut live.attack, cfg, model).unwrap_or_else(idle);
    let reward = -out.reward + if out.fallen { cfg.fall_penalty() } else { 0.0 };
    live.obs = out.obs;
    if out.fallen {
        start_episode(live, setup, cfg, index)?;
    }
    Ok(Sample {
        value: model.value_of(&drawn.state, cfg.value_scale()),
        drawn,
        reward,
        done: out.fallen,
        victim_reward: out.reward,
        velocity: out.forward_velocity,
    })
}

impl<A, S: Sums> AttackRollout<A, S> {
    fn push(&mut self, s: Sample<A, S>) {
        self.states.push(s.drawn.state);
        self.actions.push(s.drawn.action);
        self.log_probs.push(s.drawn.log_prob);
        self.active.push(s.drawn.active);
        self.values.push(s.value);
        self.rewards.push(s.reward);
        self.dones.push(s.done);
        self.victim_reward_sum += f64::from(s.victim_reward);
        self.velocity_sum += f64::from(s.velocity);
        self.sums.add(&s.drawn.sums);
    }
}

/// The rollout of learner `L`.
pub type RolloutOf<L> = AttackRollout<<L as Sampler>::Action, <L as Sampler>::Sums>;

/// Starts a new episode in every env of `slots` (one per env of `cfg`) and collects
/// `cfg`'s steps of all of them with the current network of `model`.
pub fn collect<L: Sampler>(
    cfg: &L::Config,
    setup: &Setup<'_>,
    model: &L::Model,
    slots: &mut [EnvSlot],
) -> Result<RolloutOf<L>, PpoError> {
    crate::ppo::error::check_len("env slots", cfg.envs(), slots.len())?;
    struct Collect<'x, 'a, 's, L: Sampler> {
        cfg: &'x L::Config,
        setup: &'x Setup<'a>,
        model: &'x L::Model,
        slots: &'s mut [EnvSlot],
    }
    impl<L: Sampler> PolicyVisitor for Collect<'_, '_, '_, L> {
        type Out = Result<RolloutOf<L>, PpoError>;
        fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out {
            collect_with::<L, P>(policy, self.cfg, self.setup, self.model, self.slots)
        }
    }
    let visit = Collect::<L> { cfg, setup, model, slots };
    setup.victim.visit(visit).map_err(|e| PpoError::Config(format!("victim rejected: {e}")))?
}

fn collect_with<L: Sampler, P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(
    policy: P,
    cfg: &L::Config,
    setup: &Setup<'_>,
    model: &L::Model,
    slots: &mut [EnvSlot],
) -> Result<RolloutOf<L>, PpoError> {
    let body = L::body(model);
    let budget = cfg.budget().resolve(&policy);
    let mut lives = Vec::with_capacity(slots.len());
    for slot in slots.iter_mut() {
        let controller = Controller::new(policy.clone(), controller_config(setup.robot))
            .map_err(|e| PpoError::Config(format!("controller rejected the gains: {e:?}")))?;
        let attack = L::attack(&body, cfg)?;
        lives.push(Live { slot, controller, attack, obs: Observation::default() });
    }
    lives.par_iter_mut().enumerate().try_for_each(|(i, l)| start_episode(l, setup, cfg, i))?;
    let mut ro = RolloutOf::<L>::empty(cfg.envs());
    for _t in 0..cfg.steps() {
        let samples: Vec<Sample<L::Action, L::Sums>> = lives
            .par_iter_mut()
            .enumerate()
            .map(|(i, l)| step_live::<L, P>(l, setup, (cfg, model), &budget, i))
            .collect::<Result<_, _>>()?;
        samples.into_iter().for_each(|s| ro.push(s));
    }
    ro.last_values = lives
        .iter()
        .map(|l| model.value_of(&l.controller.policy().normalise(&l.obs).0, cfg.value_scale()))
        .collect();
    Ok(ro)
}

/// One iteration's row of an attacker's learning curve: the victim's figures, the learner's
/// own columns `O`, the times and the update's figures `U`, in this order in the CSV and in
/// checkpoints.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AttackerRow<O, U> {
    /// Iteration number, from 1.
    pub iteration: u64,
    /// The victim's mean environment reward per control step (no fall penalty).
    pub victim_reward: f32,
    /// The victim's mean forward velocity, m/s.
    pub victim_velocity: f32,
    /// Falls per control step.
    pub fall_rate: f32,
    /// The learner's own figures.
    pub own: O,
    /// Env control steps per second over the whole iteration (wall clock).
    pub steps_per_s: f32,
    /// Rollout wall time, s.
    pub sim_s: f32,
    /// Update wall time, s.
    pub update_s: f32,
    /// The update's losses.
    pub update: U,
}

/// A learner's own columns of an [`AttackerRow`], which also name the row's CSV header.
pub trait OwnColumns: Columns {
    /// The whole row's CSV header.
    const HEADER: &'static str;
}

impl<O: OwnColumns, U: Columns> FloatRow for AttackerRow<O, U> {
    const HEADER: &'static str = O::HEADER;
    const FLOATS: usize = 6 + O::N + U::N;
    fn iteration(&self) -> u64 {
        self.iteration
    }
    fn floats(&self) -> Vec<f32> {
        let mut f = vec![self.victim_reward, self.victim_velocity, self.fall_rate];
        f.extend(self.own.columns());
        f.extend([self.steps_per_s, self.sim_s, self.update_s]);
        f.extend(self.update.columns());
        f
    }
    fn from_floats(iteration: u64, f: &[f32]) -> Self {
        let mut cells = f.iter().copied();
        let mut next = || cells.next().unwrap_or(0.0);
        Self {
            iteration,
            victim_reward: next(),
            victim_velocity: next(),
            fall_rate: next(),
            own: O::from_columns(&mut next),
            steps_per_s: next(),
            sim_s: next(),
            update_s: next(),
            update: U::from_columns(&mut next),
        }
    }
}

/// Runs one iteration of learner `L` with `envs` (one slot per env, their RNGs and counters
/// replaced from the state): its rollout, then `update` with the targets; makes the row
/// (the learner's columns by `own`, from the rollout and the updated model) and appends it
/// to the history.
pub fn run_iteration<L: Sampler, O: Copy, U: Copy>(
    state: &mut AttackerState<L::Config, L::Model, AttackerRow<O, U>>,
    setup: &Setup<'_>,
    envs: &mut [EnvSlot],
    update: impl FnOnce(&L::Config, &mut L::Model, &mut Adam, &RolloutOf<L>, &Targets<'_>) -> Result<U, PpoError>,
    own: impl FnOnce(&RolloutOf<L>, &L::Model) -> O,
) -> Result<AttackerRow<O, U>, PpoError> {
    let (ro, up, times) = state.iterate(
        envs,
        |cfg, model, slots| collect::<L>(cfg, setup, model, slots),
        |cfg, model, adam, ro, (advantages, returns)| {
            update(cfg, model, adam, ro, &Targets { advantages, returns })
        },
    )?;
    let n = ro.rewards.len();
    let row = AttackerRow {
        iteration: state.iteration,
        victim_reward: mean(ro.victim_reward_sum, n),
        victim_velocity: mean(ro.velocity_sum, n),
        fall_rate: mean(ro.falls() as f64, n),
        own: own(&ro, &state.model),
        steps_per_s: times.steps_per_s(n),
        sim_s: times.sim_s,
        update_s: times.update_s,
        update: up,
    };
    state.history.push(row);
    Ok(row)
}
