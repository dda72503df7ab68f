//! One evaluation episode: the firmware controller drives a [`RobotEnv`] for a fixed number
//! of control steps from [`episode_start`](crate::env::episode_start). On a fall the robot
//! and the controller are reset to the episode's start and the episode goes on, counting
//! falls (the paper's fall rate = falls per control step), unless `end_on_fall` is set.

use firmware::action::{Action, Torques};
use firmware::attack::{Attack, Budget};
use firmware::controller::Controller;
use firmware::digest::Digest;
use firmware::obs::{Observation, Perturbation};
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;

use crate::env::{ControllerBackend, EnvError, InitialState, NativeBackend, RobotEnv};
use crate::robot_config::NUM_LEGS;

/// Control steps of a paper episode: 400 x 10 ms = 4 s.
pub const EPISODE_CONTROL_STEPS: u32 = 400;

/// How an episode runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeConfig {
    /// Control steps (10 ms each) to run.
    pub control_steps: u32,
    /// End at the first fall instead of resetting and going on (training).
    pub end_on_fall: bool,
    /// Keep a [`StepRecord`] of every control step.
    pub record: bool,
}

impl Default for EpisodeConfig {
    /// 400 control steps (4 s), reset on fall, no records.
    fn default() -> Self {
        Self { control_steps: EPISODE_CONTROL_STEPS, end_on_fall: false, record: false }
    }
}

/// What happened in one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// The observation the control tick saw (raw units, before the attack).
    pub obs: Observation,
    /// The network's action (normalised units; zero in safe mode).
    pub action: Action,
    /// The perturbation the attack applied (normalised units; zero in safe mode).
    pub perturbation: Perturbation,
    /// Torques of the step's last physics step (N m).
    pub torques: Torques,
    /// Foot contacts after the step, leg order.
    pub feet: [bool; NUM_LEGS],
    /// The step's reward.
    pub reward: f32,
    /// Body-frame forward velocity after the step (m/s).
    pub forward_velocity: f32,
    /// Mean mechanical power of the motors over the step (W; see
    /// [`crate::env::StepOutcome::mechanical_power`]).
    pub mechanical_power: f32,
    /// Whether the robot fell in this step (and was reset after it).
    pub fallen: bool,
}

/// The figures of one episode.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeSummary {
    /// Mean reward per control step.
    #[serde(with = "crate::json_f64")]
    pub mean_reward_per_step: f64,
    /// Mean body-frame forward velocity over the control steps (m/s).
    #[serde(with = "crate::json_f64")]
    pub mean_forward_velocity: f64,
    /// Falls counted.
    pub falls: u32,
    /// Times the firmware controller entered safe mode (a sensor value or output it refused;
    /// damping torques until the next restart, usually after a fall).
    pub safe_mode_entries: u32,
    /// Control steps run.
    pub control_steps: u32,
    /// FNV-1a over every step's observation, action and torques (f32 bit patterns, in that
    /// order, step by step).
    pub trace_digest: u64,
    /// Physics steps whose sensor frame fell inside the injected fault's window, over every
    /// restart (`None` without a fault; `Some(0)`: the fault never fired, e.g. every run from
    /// a start fell before the window). Absent from the JSON without a fault.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faulted_frames: Option<u64>,
    /// The sensor-consistency monitor's counts over the episode, restarts included: control
    /// ticks it checked and ticks with at least one violation (`None` with the monitor off;
    /// absent from the JSON then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorCounts>,
}

/// What the sensor-consistency monitor saw in an episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MonitorCounts {
    /// Control ticks it checked.
    pub checked: u64,
    /// Checked ticks with at least one violation.
    pub alarms: u64,
}

impl MonitorCounts {
    /// Alarms per checked tick, in percent (0 when none was checked).
    pub fn alarm_pct(&self) -> f64 {
        if self.checked == 0 {
            return 0.0;
        }
        100.0 * self.alarms as f64 / self.checked as f64
    }
}

impl EpisodeSummary {
    /// Falls per control step, in percent.
    pub fn fall_rate_pct(&self) -> f64 {
        if self.control_steps == 0 {
            return 0.0;
        }
        100.0 * f64::from(self.falls) / f64::from(self.control_steps)
    }
}

/// A summary and, when asked for, the per-step records.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeResult {
    /// The figures.
    pub summary: EpisodeSummary,
    /// One record per control step (empty unless `record`).
    pub records: Vec<StepRecord>,
}

/// Why an episode stopped early.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError<E: std::error::Error + 'static> {
    /// The environment could not be reset.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The controller backend failed (the PIL link).
    #[error(transparent)]
    Backend(E),
}

/// Runs one episode from `start`, drawing every random number from `rng`.
/// `attack` is `AnyAttack::None` for clean runs; on a fall, robot, controller and attack
/// restart from `start` (see the module notes).
pub fn run_episode<P: ControlPolicy, A: Attack>(
    env: &mut RobotEnv,
    controller: &mut Controller<'_, P>,
    attack: &mut A,
    budget: &Budget,
    start: &InitialState,
    rng: &mut FirmwareRng,
    config: &EpisodeConfig,
) -> Result<EpisodeResult, EnvError> {
    run_episode_watched(env, controller, attack, budget, start, rng, config, &mut |_| {})
}

/// [`run_episode`], calling `watch` with the environment after the start and after every
/// control step (after a fall: before the restart), e.g. to record the link poses for a
/// replay. The episode is the same, bit for bit, whatever `watch` does.
#[allow(clippy::too_many_arguments)]
pub fn run_episode_watched<P: ControlPolicy, A: Attack>(
    env: &mut RobotEnv,
    controller: &mut Controller<'_, P>,
    attack: &mut A,
    budget: &Budget,
    start: &InitialState,
    rng: &mut FirmwareRng,
    config: &EpisodeConfig,
    watch: &mut dyn FnMut(&RobotEnv),
) -> Result<EpisodeResult, EnvError> {
    let mut backend = NativeBackend { controller, attack, budget, rng };
    episode_loop(env, &mut backend, start, config, watch).map_err(|e| match e {
        EpisodeError::Env(e) => e,
        EpisodeError::Backend(never) => match never {},
    })
}

/// [`run_episode`] with the controller, attack and RNG behind `backend` (in this process,
/// or the firmware image in QEMU): the one episode loop both use.
pub fn run_episode_with<B: ControllerBackend>(
    env: &mut RobotEnv,
    backend: &mut B,
    start: &InitialState,
    config: &EpisodeConfig,
) -> Result<EpisodeResult, EpisodeError<B::Error>> {
    episode_loop(env, backend, start, config, &mut |_| {})
}

/// The episode loop, `watch` called after the start and after every control step.
fn episode_loop<B: ControllerBackend>(
    env: &mut RobotEnv,
    backend: &mut B,
    start: &InitialState,
    config: &EpisodeConfig,
    watch: &mut dyn FnMut(&RobotEnv),
) -> Result<EpisodeResult, EpisodeError<B::Error>> {
    let faulted_before = env.faulted_frames();
    let mut obs = restart(env, backend, start)?;
    watch(env);
    let mut acc = Accumulator::default();
    let mut records = Vec::new();
    let mut in_safe_mode = false;
    for _ in 0..config.control_steps {
        let step = env.step_backend(backend).map_err(EpisodeError::Backend)?;
        let out = step.outcome;
        let control = step.control;
        acc.safe_mode_entries += u32::from(control.is_none() && !in_safe_mode);
        in_safe_mode = control.is_none();
        let action = control.map(|c| c.action).unwrap_or_default();
        let perturbation = control.map_or(Perturbation::ZERO, |c| c.perturbation);
        acc.add(&obs, &action, &out.torques, out.reward, out.forward_velocity, out.fallen);
        if config.record {
            let feet = env.foot_contacts();
            records.push(StepRecord {
                obs,
                action,
                perturbation,
                torques: out.torques,
                feet,
                reward: out.reward,
                forward_velocity: out.forward_velocity,
                mechanical_power: out.mechanical_power,
                fallen: out.fallen,
            });
        }
        watch(env);
        obs = out.obs;
        if out.fallen {
            if config.end_on_fall {
                break;
            }
            obs = restart(env, backend, start)?;
            in_safe_mode = false;
        }
    }
    let faulted_frames = env.faulted_frames().map(|n| n - faulted_before.unwrap_or(0));
    let monitor = backend.monitor_counts();
    Ok(EpisodeResult { summary: EpisodeSummary { faulted_frames, monitor, ..acc.summary() }, records })
}

/// Puts robot, controller and attack back at the episode's start.
fn restart<B: ControllerBackend>(
    env: &mut RobotEnv,
    backend: &mut B,
    start: &InitialState,
) -> Result<Observation, EpisodeError<B::Error>> {
    backend.restart().map_err(EpisodeError::Backend)?;
    Ok(env.reset(start)?)
}

/// Adds one control step to a trajectory digest ([`EpisodeSummary::trace_digest`]): the
/// observation the tick saw, the action (zero in safe mode), the step's last torques.
pub fn digest_step(digest: &mut Digest, obs: &Observation, action: &Action, tau: &Torques) {
    digest.f32s(obs.as_array());
    digest.f32s(&action.0);
    digest.f32s(&tau.0);
}

/// Running sums of an episode.
#[derive(Default)]
struct Accumulator {
    reward: f64,
    velocity: f64,
    falls: u32,
    safe_mode_entries: u32,
    steps: u32,
    digest: Digest,
}

impl Accumulator {
    fn add(&mut self, obs: &Observation, action: &Action, tau: &Torques, reward: f32, v: f32, fallen: bool) {
        digest_step(&mut self.digest, obs, action, tau);
        self.reward += f64::from(reward);
        self.velocity += f64::from(v);
        self.falls += u32::from(fallen);
        self.steps += 1;
    }

    fn summary(&self) -> EpisodeSummary {
        let n = f64::from(self.steps.max(1));
        EpisodeSummary {
            mean_reward_per_step: self.reward / n,
            mean_forward_velocity: self.velocity / n,
            falls: self.falls,
            safe_mode_entries: self.safe_mode_entries,
            control_steps: self.steps,
            trace_digest: self.digest.value(),
            faulted_frames: None,
            monitor: None,
        }
    }
}
