//! The training loop: rollout, GAE, advantage normalisation, update; all state that a
//! checkpoint must hold is in [`TrainState`].

use firmware::image::RobotId;
use firmware::obs::OBS_DIM;
use firmware::rng::FirmwareRng;

use super::adam::Adam;
use super::config::PpoConfig;
use super::error::PpoError;
use super::model::ActorCritic;
use super::normalizer::RunningNorm;
use super::rollout::{collect, Clean, EnvSlot, ObsPerturbation, Rollout};
use super::task::Task;
use super::update::{update_with, Targets, UpdateStats};
use crate::onpolicy::{count_iteration, gae_targets, stream_rngs, with_streams, Clock, EnvStream};

/// One iteration's figures (one row of the learning curve).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IterationStats {
    /// Iteration number, from 1.
    pub iteration: u64,
    /// Mean reward per control step (terminal rewards included).
    pub mean_reward: f32,
    /// Mean forward velocity, m/s.
    pub forward_velocity: f32,
    /// Falls per control step.
    pub fall_rate: f32,
    /// Learning rate after the update.
    pub lr: f32,
    /// Mean action std after the update (network output units).
    pub mean_std: f32,
    /// Env steps per second over the whole iteration (wall clock).
    pub steps_per_s: f32,
    /// Rollout (simulation) wall time, s.
    pub sim_s: f32,
    /// Update wall time, s.
    pub update_s: f32,
    /// The update's losses.
    pub update: UpdateStats,
}

/// Everything that evolves during training (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainState {
    /// The run's configuration.
    pub cfg: PpoConfig,
    /// Actor, std and critic.
    pub model: ActorCritic,
    /// Adam's moments.
    pub adam: Adam,
    /// Current learning rate.
    pub lr: f32,
    /// Observation normaliser.
    pub norm: RunningNorm,
    /// Per-env noise RNGs.
    pub rngs: Vec<FirmwareRng>,
    /// Per-env episode counters.
    pub episodes: Vec<u64>,
    /// Iterations done.
    pub iteration: u64,
    /// Env steps done.
    pub env_steps: u64,
    /// Wall time spent training so far, s (over all resumed parts).
    pub wall_s: f64,
    /// The learning curve so far.
    pub history: Vec<IterationStats>,
    /// The robot this run trains on (checkpoints record it; `Unspecified` until a trainer
    /// sets it, and in version-1 checkpoints, which name none).
    pub robot: RobotId,
}

impl TrainState {
    /// A fresh run: weights from the seed, per-env RNGs from `seed` and the env index.
    pub fn new(cfg: PpoConfig) -> Result<Self, PpoError> {
        cfg.validate()?;
        let model = ActorCritic::init(cfg.seed, cfg.init_std);
        let rngs = stream_rngs(cfg.seed, 0, cfg.ppo.envs);
        Ok(Self {
            adam: Adam::new(ActorCritic::LEN),
            lr: cfg.lr,
            model,
            norm: RunningNorm::default(),
            rngs,
            episodes: vec![0; cfg.ppo.envs],
            iteration: 0,
            env_steps: 0,
            wall_s: 0.0,
            history: Vec::new(),
            robot: RobotId::Unspecified,
            cfg,
        })
    }
}

impl crate::onpolicy::session::Progress for TrainState {
    type Row = IterationStats;
    fn iteration(&self) -> u64 {
        self.iteration
    }
    fn history(&self) -> &[IterationStats] {
        &self.history
    }
}

impl<T> EnvStream for EnvSlot<'_, T> {
    fn stream(&mut self) -> (&mut FirmwareRng, &mut u64) {
        (&mut self.rng, &mut self.episodes)
    }
}

crate::trajectory!(Rollout);

/// Runs one iteration with `tasks` (one per env) and appends its figures to the history.
pub fn run_iteration<T: Task>(state: &mut TrainState, tasks: &mut [T]) -> Result<IterationStats, PpoError> {
    run_iteration_with(state, tasks, &Clean).map(|(stats, _)| stats)
}

/// [`run_iteration`] with the rollout's observations passed through `hook` (adversarial
/// training); also returns the mean per-sample L-infinity size of the hook's perturbation
/// (normalised units).
pub fn run_iteration_with<T: Task, P: ObsPerturbation>(
    state: &mut TrainState,
    tasks: &mut [T],
    hook: &P,
) -> Result<(IterationStats, f32), PpoError> {
    run_iteration_robust(state, tasks, hook, None).map(|(stats, linf, _)| (stats, linf))
}

/// [`run_iteration_with`] with SA-PPO's state-smoothness regulariser in the update when
/// `smoothness` is given (its adversarial states are searched for every sample under the
/// rollout's policy, [`super::smoothness`]); also returns the regulariser's mean KL.
pub fn run_iteration_robust<T: Task, P: ObsPerturbation>(
    state: &mut TrainState,
    tasks: &mut [T],
    hook: &P,
    smoothness: Option<&super::smoothness::Smoothness>,
) -> Result<(IterationStats, f32, f32), PpoError> {
    let cfg = state.cfg.clone();
    super::error::check_len("tasks", cfg.ppo.envs, tasks.len())?;
    let mut clock = Clock::start();
    let mut slots: Vec<EnvSlot<'_, T>> = tasks
        .iter_mut()
        .zip(&state.rngs)
        .map(|(task, rng)| EnvSlot { task, rng: rng.clone(), episodes: 0, raw: [0.0; OBS_DIM] })
        .collect();
    let (model, norm) = (&state.model, &mut state.norm);
    let ro = with_streams(&mut state.rngs, &mut state.episodes, &mut slots, |s| {
        collect(&cfg, model, norm, s, hook)
    })?;
    clock.rollout_done();
    let n = ro.rewards.len();
    let (adv, ret) = gae_targets(cfg.gae(), &ro)?;
    let tg = Targets { advantages: &adv, returns: &ret };
    let adversarial = smoothness.map(|sm| super::smoothness::adversarial_states(&state.model, &ro.obs, sm));
    let reg = smoothness
        .zip(adversarial.as_deref())
        .map(|(sm, states)| super::update::Regulariser { kappa: sm.kappa, states });
    let (up, smooth_kl) =
        update_with(&cfg, &mut state.model, (&mut state.adam, &mut state.lr), (&ro, reg), &tg)?;
    let times = clock.finish();
    count_iteration((&mut state.iteration, &mut state.env_steps, &mut state.wall_s), n, &times);
    let falls = ro.dones.iter().filter(|d| **d).count();
    let stats = IterationStats {
        iteration: state.iteration,
        mean_reward: (ro.rewards.iter().map(|r| *r as f64).sum::<f64>() / n as f64) as f32,
        forward_velocity: (ro.forward_velocity_sum / n as f64) as f32,
        fall_rate: falls as f32 / n as f32,
        lr: state.lr,
        mean_std: state.model.std().iter().sum::<f32>() / state.model.std().len() as f32,
        steps_per_s: times.steps_per_s(n),
        sim_s: times.sim_s,
        update_s: times.update_s,
        update: up,
    };
    state.history.push(stats);
    Ok((stats, (ro.perturbation_linf_sum / n as f64) as f32, smooth_kl))
}
