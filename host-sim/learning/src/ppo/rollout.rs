//! Collecting one iteration's rollout: every env reset, then `steps` control steps of all
//! envs in parallel (rayon), each env with its own seeded noise RNG, so the result does not
//! depend on the number of threads. Samples are stored time-major (`t * envs + e`).
//!
//! As RaiSim's `VectorizedEnvironment`, each step's raw observations of all envs are merged
//! into the running normaliser (in env order) before they are acted on. Each step then runs
//! the firmware controller of every env ([`Task::step`]) with the current actor and those
//! statistics as its policy ([`body_of`]): the controller normalises, runs the attack and
//! the actor, adds the exploration noise `sigma * N(0, 1)` drawn here to the mean action
//! ([`firmware::controller::Controller::set_exploration`]), maps it to targets and servos.
//! The sample keeps the normalised observation the actor saw, the mean and the sampled
//! action, and the log-probability of the latter. A fall or a safe-mode entry adds the
//! terminal reward and resets that env to its next episode start.
//!
//! The hook of adversarial training is [`ObsPerturbation`]: the attack each env's control
//! tick runs (the stored sample is the perturbed observation, so the policy also learns from
//! what it saw, as ATLA / SA-PPO). Plain PPO passes [`Clean`], no attack.

use rayon::prelude::*;

use firmware::action::Action;
use firmware::attack::{AnyAttack, Attack, AttackContext, Budget, BudgetUnit, NoAttack};
use firmware::mlp::Trace;
use firmware::obs::{Observation, NUM_JOINTS, OBS_DIM};
use firmware::policy::Policy;
use firmware::rng::FirmwareRng;

use super::config::PpoConfig;
use super::error::PpoError;
use super::export::body_of;
use super::gaussian::log_prob;
use super::model::ActorCritic;
use super::normalizer::RunningNorm;
use super::task::{Act, Task};

/// The attack of the rollouts' control ticks (adversarial training). `collect` calls
/// [`ObsPerturbation::attack`] once per env at the rollout's start and
/// [`AnyAttack::begin_episode`] after every reset of that env; the controller runs the
/// attack on every observation it acts on, and the critic's bootstrap value at the
/// rollout's end is taken at the attacked observation too.
pub trait ObsPerturbation: Sync {
    /// Env `index`'s attack over one rollout, and its RNG.
    fn attack(&self, index: usize) -> (AnyAttack<'_>, FirmwareRng);
    /// The attack's budget (normalised units).
    fn budget(&self) -> &Budget;
    /// Whether the running normaliser merges the rollout's raw observations (plain PPO:
    /// yes; a hook whose budget is stated in normalised units may freeze it).
    fn updates_normaliser(&self) -> bool {
        true
    }
}

/// The zero budget of [`Clean`].
pub const NO_BUDGET: Budget = Budget { eps: [0.0; OBS_DIM], unit: BudgetUnit::Normalised, stated: 0.0 };

/// No attack (plain PPO).
#[derive(Clone, Copy, Debug, Default)]
pub struct Clean;

impl ObsPerturbation for Clean {
    fn attack(&self, _: usize) -> (AnyAttack<'_>, FirmwareRng) {
        (AnyAttack::None(NoAttack), FirmwareRng::seed_from_u64(0))
    }
    fn budget(&self) -> &Budget {
        &NO_BUDGET
    }
}

/// The L-infinity size of `s - clean`.
fn linf(s: &[f32; OBS_DIM], clean: &[f32; OBS_DIM]) -> f32 {
    s.iter().zip(clean).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()))
}

/// One env's place in the rollout: its task, noise RNG and episode counter.
pub struct EnvSlot<'a, T> {
    /// The environment.
    pub task: &'a mut T,
    /// Action-noise generator (checkpointed).
    pub rng: FirmwareRng,
    /// Episodes started so far by this env (checkpointed); episode start `k` is
    /// `episodes * envs + index`, unique over the run.
    pub episodes: u64,
    /// The latest raw observation.
    pub raw: [f32; OBS_DIM],
}

/// The stored samples of one iteration (time-major).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    /// Number of envs.
    pub envs: usize,
    /// Normalised observations the actor saw.
    pub obs: Vec<[f32; OBS_DIM]>,
    /// Sampled actions, network output units.
    pub actions: Vec<[f32; NUM_JOINTS]>,
    /// Action means at sampling time.
    pub mu: Vec<[f32; NUM_JOINTS]>,
    /// Log-probabilities of the actions at sampling time.
    pub log_prob: Vec<f32>,
    /// Critic values at sampling time.
    pub values: Vec<f32>,
    /// Rewards (terminal reward included).
    pub rewards: Vec<f32>,
    /// The step ended in a fall.
    pub dones: Vec<bool>,
    /// Critic values at the observation after the last step, one per env.
    pub last_values: Vec<f32>,
    /// The action std during the rollout.
    pub sigma: [f32; NUM_JOINTS],
    /// Sum of forward velocities over the samples, m/s.
    pub forward_velocity_sum: f64,
    /// Sum over the samples of the L-infinity size of the hook's perturbation (normalised
    /// units; 0 for [`Clean`]).
    pub perturbation_linf_sum: f64,
}

struct Sample {
    obs: [f32; OBS_DIM],
    action: [f32; NUM_JOINTS],
    mu: [f32; NUM_JOINTS],
    log_prob: f32,
    value: f32,
    reward: f32,
    done: bool,
    forward_velocity: f32,
    perturbation_linf: f32,
}

/// One env's attack and its RNG over a rollout.
type EnvAttack<'h> = (AnyAttack<'h>, FirmwareRng);

fn env_error(index: usize, e: impl std::fmt::Display) -> PpoError {
    PpoError::Env { env: index, message: e.to_string() }
}

fn reset_slot<T: Task>(
    slot: &mut EnvSlot<'_, T>,
    attack: &mut AnyAttack<'_>,
    index: usize,
    envs: usize,
) -> Result<(), PpoError> {
    let k = slot.episodes * envs as u64 + index as u64;
    slot.episodes += 1;
    slot.raw = slot.task.reset(k).map_err(|e| env_error(index, e))?;
    attack.begin_episode();
    Ok(())
}

fn value_of(model: &ActorCritic, s: &[f32; OBS_DIM]) -> f32 {
    let mut tr: Trace<128, 1> = Trace::default();
    let mut v = [0.0f32; 1];
    model.critic().forward(s, &mut tr, &mut v);
    v[0]
}

/// This step's policy: the current actor with the statistics the normaliser has now.
fn policy_body<T: Task>(
    model: &ActorCritic,
    norm: &RunningNorm,
    slots: &[EnvSlot<'_, T>],
) -> Result<plant::params::Params<firmware::policy::VictimBody>, PpoError> {
    let map = slots.first().map(|s| s.task.action_map()).ok_or(PpoError::Length {
        what: "env slots",
        expected: 1,
        got: 0,
    })?;
    Ok(body_of(model, &norm.frozen(), &map))
}

fn step_slot<T: Task>(
    model: &ActorCritic,
    cfg: &PpoConfig,
    (policy, budget): (&Policy<'_>, &Budget),
    (slot, (attack, rng)): (&mut EnvSlot<'_, T>, &mut EnvAttack<'_>),
    index: usize,
) -> Result<Sample, PpoError> {
    let sigma = model.std();
    let mut exploration = Action::default();
    for (n, sg) in exploration.0.iter_mut().zip(sigma) {
        *n = sg * slot.rng.gaussian();
    }
    let clean = policy.normalise(&Observation::from_array(&slot.raw));
    let act = Act { policy, exploration, attack, budget, rng };
    let out = slot.task.step(act).map_err(|e| env_error(index, e))?;
    let control =
        out.control.ok_or_else(|| env_error(index, "the controller was in safe mode at its control tick"))?;
    let s = clean.perturbed(&control.perturbation).0;
    let lp = log_prob(&control.action.0, &control.mean.0, sigma);
    let done = out.fallen || out.safe_mode;
    let mut reward = out.reward;
    slot.raw = out.obs;
    if done {
        reward += cfg.terminal_reward;
        reset_slot(slot, attack, index, cfg.ppo.envs)?;
    }
    let value = value_of(model, &s);
    Ok(Sample {
        obs: s,
        action: control.action.0,
        mu: control.mean.0,
        log_prob: lp,
        value,
        reward,
        done,
        forward_velocity: out.forward_velocity,
        perturbation_linf: linf(&s, &clean.0),
    })
}

fn merge_observations<T>(norm: &mut RunningNorm, slots: &[EnvSlot<'_, T>], update: bool) {
    if update {
        let batch: Vec<[f32; OBS_DIM]> = slots.iter().map(|s| s.raw).collect();
        norm.update(&batch);
    }
}

/// Resets every env and collects `cfg.steps` control steps of all of them through their
/// controllers, under `hook`'s attack.
pub fn collect<T: Task, P: ObsPerturbation>(
    cfg: &PpoConfig,
    model: &ActorCritic,
    norm: &mut RunningNorm,
    slots: &mut [EnvSlot<'_, T>],
    hook: &P,
) -> Result<Rollout, PpoError> {
    super::error::check_len("env slots", cfg.ppo.envs, slots.len())?;
    let envs = cfg.ppo.envs;
    let update_norm = hook.updates_normaliser();
    let budget = hook.budget();
    let mut attacks: Vec<EnvAttack<'_>> = (0..envs).map(|i| hook.attack(i)).collect();
    slots
        .par_iter_mut()
        .zip(attacks.par_iter_mut())
        .enumerate()
        .try_for_each(|(i, (s, a))| reset_slot(s, &mut a.0, i, envs))?;
    let n = envs * cfg.ppo.steps;
    let mut ro = Rollout { envs, sigma: *model.std(), ..Rollout::default() };
    for v in [&mut ro.log_prob, &mut ro.values, &mut ro.rewards] {
        v.reserve(n);
    }
    for _t in 0..cfg.ppo.steps {
        merge_observations(norm, slots, update_norm);
        let body = policy_body(model, norm, slots)?;
        let policy = Policy::new(body.get()).map_err(|_| PpoError::NonFinite("the rollout's policy"))?;
        let samples: Vec<Sample> = slots
            .par_iter_mut()
            .zip(attacks.par_iter_mut())
            .enumerate()
            .map(|(i, (s, a))| step_slot(model, cfg, (&policy, budget), (s, a), i))
            .collect::<Result<_, _>>()?;
        for s in samples {
            ro.obs.push(s.obs);
            ro.actions.push(s.action);
            ro.mu.push(s.mu);
            ro.log_prob.push(s.log_prob);
            ro.values.push(s.value);
            ro.rewards.push(s.reward);
            ro.dones.push(s.done);
            ro.forward_velocity_sum += s.forward_velocity as f64;
            ro.perturbation_linf_sum += s.perturbation_linf as f64;
        }
    }
    merge_observations(norm, slots, update_norm);
    let body = policy_body(model, norm, slots)?;
    let policy = Policy::new(body.get()).map_err(|_| PpoError::NonFinite("the rollout's policy"))?;
    ro.last_values = slots
        .par_iter_mut()
        .zip(attacks.par_iter_mut())
        .map(|(s, (attack, rng))| {
            let clean = policy.normalise(&Observation::from_array(&s.raw));
            let ctx = AttackContext { policy: &policy, clean: &clean, budget };
            value_of(model, &clean.perturbed(&attack.perturb(&ctx, rng)).0)
        })
        .collect();
    Ok(ro)
}
