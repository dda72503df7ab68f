//! The firmware's control loop: a 100 Hz control tick (observation -> optional attack ->
//! policy (+ exploration offset) -> joint targets) and a 400 Hz servo tick (PD on the latest
//! targets), with time passed in as a tick number (no hidden clock) and a latched safe mode.
//!
//! Evaluation, the defense, PPO's rollouts, PIL and the MCU all run this loop. The one input
//! by which training differs is [`Controller::set_exploration`]: PPO's Gaussian exploration
//! noise, added to the policy's mean action inside the tick (zero everywhere else).
//!
//! The control tick can also run the sensor-consistency monitor ([`crate::monitor`];
//! [`ControllerConfig::monitor`], off by default) on the reading the policy is about to see:
//! the sensed observation plus the attack's perturbation in raw units
//! (`obs_i + delta_i * obs_std_i`). Off, the tick is bit for bit what it was without it.

use crate::action::{Action, JointTargets, Torques};
use crate::attack::{Attack, AttackContext, Budget};
use crate::monitor::{MonitorAction, MonitorConfig, MonitorState};
use crate::obs::{JointState, NormObs, Observation, Perturbation, NUM_JOINTS};
use crate::pd::{GainsError, PdGains};
use crate::pod::F32Pod;
use crate::policy::{ControlPolicy, Policy};
use crate::rng::FirmwareRng;
use crate::safety::{Fault, SensorBounds};

/// A physics-rate (servo) tick number; one tick is 2.5 ms at 400 Hz.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Tick(pub u64);

/// Controller settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// PD gains and torque limits.
    pub gains: PdGains,
    /// Sensor plausibility bounds.
    pub bounds: SensorBounds,
    /// Servo ticks per control tick (4: 400 Hz servo, 100 Hz policy).
    pub servo_per_control: u32,
    /// Damping used in safe mode (N m s / rad): `tau = -d * qd`, clamped.
    pub safe_damping: [f32; NUM_JOINTS],
    /// Oldest targets the servo will track (servo ticks) before faulting `StaleTargets`.
    pub max_target_age: u32,
    /// The sensor-consistency monitor of the control tick (off in [`ControllerConfig::paper`]).
    pub monitor: MonitorConfig,
}

impl ControllerConfig {
    /// The paper's setup: Kp 100, Kd 1, the given torque limit, 4 servo ticks per control
    /// tick, safe-mode damping 2 N m s/rad, targets older than two control periods stale, no
    /// consistency monitor.
    pub fn paper(torque_limit: f32) -> Self {
        Self {
            gains: PdGains::uniform(100.0, 1.0, torque_limit),
            bounds: SensorBounds::default(),
            servo_per_control: 4,
            safe_damping: [2.0; NUM_JOINTS],
            max_target_age: 8,
            monitor: MonitorConfig::default(),
        }
    }
}

/// Operating mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Tracking the policy's targets.
    Running,
    /// Damping only, latched until [`Controller::reset`]; holds the first fault.
    Safe(Fault),
}

/// What the controller reports about itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status {
    /// Current mode.
    pub mode: Mode,
    /// Servo ticks run.
    pub servo_ticks: u64,
    /// Control ticks run (policy evaluated).
    pub control_ticks: u64,
    /// Servo ticks on which at least one torque hit its limit.
    pub saturated_ticks: u64,
}

/// The result of a control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// The policy's mean action, the network output (normalised action units).
    pub mean: Action,
    /// The action applied: `mean` plus the exploration offset (normalised action units);
    /// equal to `mean` wherever the offset is zero (evaluation, PIL, the MCU).
    pub action: Action,
    /// New joint targets (rad).
    pub targets: JointTargets,
    /// The perturbation the attack applied (normalised units).
    pub perturbation: Perturbation,
}

/// The result of one physics-rate step: torques, and the control output when a control tick
/// ran in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// Torques to apply for this physics step (N m), always finite and within limits.
    pub torques: Torques,
    /// Present on control ticks that ran the policy.
    pub control: Option<ControlOutput>,
}

/// Everything a controller carries from one step to the next apart from its policy and
/// settings: plain data, so that a caller whose policy changes between steps (PPO's rollout,
/// whose normaliser moves every control step) can keep it across
/// [`Controller::from_state`] / [`Controller::state`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState {
    /// The targets the servo tracks (rad).
    pub targets: JointTargets,
    /// When `targets` were latched.
    pub targets_at: Option<Tick>,
    /// The latest tick seen (for the clock check).
    pub last_tick: Option<Tick>,
    /// Mode and counters.
    pub status: Status,
    /// The exploration offset added to the mean action (normalised action units).
    pub exploration: Action,
    /// The consistency monitor's last reading and counts (untouched while it is off).
    pub monitor: MonitorState,
}

impl ControllerState {
    /// A fresh controller's state: holding `policy`'s nominal pose, Running, no exploration.
    pub fn start(policy: &impl ControlPolicy) -> Self {
        Self {
            targets: policy.nominal(),
            targets_at: None,
            last_tick: None,
            status: Status { mode: Mode::Running, servo_ticks: 0, control_ticks: 0, saturated_ticks: 0 },
            exploration: Action::default(),
            monitor: MonitorState::new(),
        }
    }
}

/// The joint controller around a policy: the shipped victims' ([`Policy`], the default) or
/// any other [`ControlPolicy`] (an imported one).
#[derive(Clone, Debug)]
pub struct Controller<'w, P: ControlPolicy = Policy<'w>> {
    policy: P,
    config: ControllerConfig,
    state: ControllerState,
    trace: P::Trace,
    _weights: core::marker::PhantomData<&'w ()>,
}

impl<'w, P: ControlPolicy> Controller<'w, P> {
    /// A controller holding the policy's nominal pose until the first control tick.
    pub fn new(policy: P, config: ControllerConfig) -> Result<Self, GainsError> {
        let state = ControllerState::start(&policy);
        Self::from_state(policy, config, state)
    }

    /// A controller that goes on from `state` (from [`Controller::state`] of a controller
    /// with the same settings) with `policy`.
    pub fn from_state(
        policy: P,
        config: ControllerConfig,
        state: ControllerState,
    ) -> Result<Self, GainsError> {
        config.gains.validate()?;
        Ok(Self { policy, config, state, trace: P::Trace::default(), _weights: core::marker::PhantomData })
    }

    /// What the controller carries to its next step (see [`ControllerState`]).
    pub fn state(&self) -> ControllerState {
        self.state
    }

    /// The policy.
    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The current status.
    pub fn status(&self) -> Status {
        self.state.status
    }

    /// The consistency monitor's state: its last verdict and counts.
    pub fn monitor(&self) -> &MonitorState {
        &self.state.monitor
    }

    /// The targets the servo tracks (rad).
    pub fn targets(&self) -> &JointTargets {
        &self.state.targets
    }

    /// Sets the exploration offset (normalised action units; non-finite values become 0)
    /// that every following control tick adds to the policy's mean action before mapping it
    /// to targets: `action = mean + offset`. This is how PPO's rollouts inject their sampled
    /// Gaussian noise `sigma * N(0, 1)`; evaluation, PIL and the MCU leave it at zero, so
    /// training and evaluation differ by this input only. Kept across [`Controller::reset`].
    pub fn set_exploration(&mut self, offset: Action) {
        self.state.exploration = offset;
        self.state.exploration.0.iter_mut().filter(|a| !a.is_finite()).for_each(|a| *a = 0.0);
    }

    /// Leaves safe mode and forgets time: back to the nominal pose, as after `new` (the
    /// monitor forgets its last reading, keeps its counts).
    pub fn reset(&mut self) {
        self.policy.reset();
        self.state.monitor.forget();
        self.state.targets = self.policy.nominal();
        self.state.targets_at = None;
        self.state.last_tick = None;
        self.state.status.mode = Mode::Running;
    }

    fn fault(&mut self, f: Fault) {
        if self.state.status.mode == Mode::Running {
            log::warn!("controller entering safe mode: {f:?}");
            self.state.status.mode = Mode::Safe(f);
        }
    }

    fn advance_clock(&mut self, now: Tick) {
        if self.state.last_tick.is_some_and(|t| now < t) {
            self.fault(Fault::ClockWentBackwards);
        }
        self.state.last_tick = Some(now);
    }

    /// One physics-rate step: a control tick when `now` is a multiple of
    /// `servo_per_control`, then the servo tick on the latest targets.
    pub fn step(
        &mut self,
        now: Tick,
        obs: &Observation,
        attack: &mut impl Attack,
        budget: &Budget,
        rng: &mut FirmwareRng,
    ) -> StepOutput {
        let ratio = u64::from(self.config.servo_per_control.max(1));
        let control =
            if now.0.is_multiple_of(ratio) { self.control_tick(now, obs, attack, budget, rng) } else { None };
        StepOutput { torques: self.servo_tick(now, &obs.joint_state()), control }
    }

    /// The 100 Hz control tick: checks the observation, lets the attack perturb it, runs the
    /// policy and latches new targets. Returns `None` (and changes nothing) in safe mode.
    pub fn control_tick(
        &mut self,
        now: Tick,
        obs: &Observation,
        attack: &mut impl Attack,
        budget: &Budget,
        rng: &mut FirmwareRng,
    ) -> Option<ControlOutput> {
        let out = self.compute_control(now, obs, attack, budget, rng)?;
        self.apply_targets(&out.targets, now);
        Some(out)
    }

    /// The control tick without latching its targets: everything [`Controller::control_tick`]
    /// does but the last step, so that a caller modelling the tick's computation time can
    /// latch them later with [`Controller::apply_targets`] (or drop them on a deadline
    /// miss). Counts the tick in [`Status::control_ticks`].
    pub fn compute_control(
        &mut self,
        now: Tick,
        obs: &Observation,
        attack: &mut impl Attack,
        budget: &Budget,
        rng: &mut FirmwareRng,
    ) -> Option<ControlOutput> {
        self.advance_clock(now);
        if let Err(f) = self.config.bounds.check_observation(obs) {
            self.fault(f);
        }
        if self.state.status.mode != Mode::Running {
            return None;
        }
        let clean = self.policy.normalise(obs);
        let ctx = AttackContext { policy: &self.policy, clean: &clean, budget };
        let perturbation = attack.perturb(&ctx, rng);
        if let Some(i) = perturbation.0.iter().position(|v| !v.is_finite()) {
            self.fault(Fault::NonFinitePerturbation(i));
            return None;
        }
        let mut input: NormObs = clean.perturbed(&perturbation);
        if self.config.monitor.action != MonitorAction::Off {
            if let Err(f) = self.monitor_reading(now, obs, &clean, &perturbation, &mut input) {
                self.fault(f);
                return None;
            }
        }
        let mean = self.policy.act(&input, &mut self.trace);
        let mut action = mean;
        for (a, o) in action.0.iter_mut().zip(&self.state.exploration.0) {
            *a += *o;
        }
        if let Some(j) = action.0.iter().position(|v| !v.is_finite()) {
            self.fault(Fault::NonFiniteAction(j));
            return None;
        }
        let targets = self.policy.targets(&action);
        self.policy.record_action(&action);
        self.state.status.control_ticks += 1;
        Some(ControlOutput { mean, action, targets, perturbation })
    }

    /// The monitor on the reading the policy is about to see (`obs` plus the perturbation in
    /// raw units); with [`MonitorAction::Substitute`], each substituted value of `input`
    /// becomes its estimate's, `clean_i + (estimate_i - obs_i) / obs_std_i`; with
    /// [`MonitorAction::SafeMode`], a flagged reading is an error.
    fn monitor_reading(
        &mut self,
        now: Tick,
        obs: &Observation,
        clean: &NormObs,
        perturbation: &Perturbation,
        input: &mut NormObs,
    ) -> Result<(), Fault> {
        let cfg = self.config.monitor;
        let std = self.policy.obs_std();
        let mut reading = *obs;
        for ((r, p), s) in reading.as_flat_mut().iter_mut().zip(&perturbation.0).zip(std) {
            *r += *p * *s;
        }
        let (verdict, estimate) = self.state.monitor.observe(&cfg, now, &reading);
        match cfg.action {
            MonitorAction::SafeMode => match verdict.first_index() {
                Some(i) => Err(Fault::Inconsistent(i)),
                None => Ok(()),
            },
            MonitorAction::Substitute => {
                let pairs = estimate.as_flat().iter().zip(reading.as_flat());
                let sensed = obs.as_flat().iter().zip(&clean.0).zip(std);
                for ((x, (e, r)), ((o, c), s)) in input.0.iter_mut().zip(pairs).zip(sensed) {
                    if e.to_bits() != r.to_bits() {
                        // Finite: `e`, `o` and `c` are; a divisor that is not leaves `x`.
                        let v = *c + (*e - *o) / *s;
                        if v.is_finite() {
                            *x = v;
                        }
                    }
                }
                Ok(())
            }
            MonitorAction::Off | MonitorAction::Flag => Ok(()),
        }
    }

    /// Latches `targets` (from [`Controller::compute_control`]) as of `now`: the servo
    /// tracks them from its next tick, and their age counts from `now`. Ignored in safe mode.
    pub fn apply_targets(&mut self, targets: &JointTargets, now: Tick) {
        if self.state.status.mode == Mode::Running {
            self.state.targets = *targets;
            self.state.targets_at = Some(now);
        }
    }

    /// The 400 Hz servo tick: PD on the latest targets, or damping only in
    /// safe mode. The torques are always finite and within the limits.
    pub fn servo_tick(&mut self, now: Tick, joints: &JointState) -> Torques {
        self.advance_clock(now);
        if let Err(f) = self.config.bounds.check_joints(joints) {
            self.fault(f);
        }
        let age_limit = u64::from(self.config.max_target_age);
        if self.state.targets_at.is_some_and(|t| now.0.saturating_sub(t.0) > age_limit) {
            self.fault(Fault::StaleTargets);
        }
        self.state.status.servo_ticks += 1;
        let tau = match self.state.status.mode {
            Mode::Running => self.config.gains.torques(&self.state.targets, joints),
            Mode::Safe(_) => self.damping_torques(joints),
        };
        let limits = &self.config.gains.torque_limit;
        if tau.0.iter().zip(limits).any(|(t, l)| t.abs() >= *l) {
            self.state.status.saturated_ticks += 1;
        }
        tau
    }

    fn damping_torques(&self, joints: &JointState) -> Torques {
        let mut tau = Torques::default();
        for ((t, qd), d) in tau.0.iter_mut().zip(&joints.qd).zip(&self.config.safe_damping) {
            // A broken velocity sensor reads as zero: no torque rather than a wild one.
            let v = if qd.is_finite() { *qd } else { 0.0 };
            *t = -*d * v;
        }
        self.config.gains.clamp(&mut tau);
        tau
    }
}
