//! What the trainer needs from an environment: reset to a numbered episode start, and one
//! control step through the firmware [`Controller`] with the rollout's current policy, the
//! attack inside the tick, and PPO's exploration noise as the controller's one
//! training-only input ([`Controller::set_exploration`]).

use firmware::action::{Action, Torques};
use firmware::attack::{Attack, Budget};
use firmware::controller::{ControlOutput, Controller, ControllerConfig, ControllerState};
use firmware::obs::OBS_DIM;
use firmware::pd::GainsError;
use firmware::policy::Policy;
use firmware::rng::FirmwareRng;

use super::export::ActionMap;

/// One control step's inputs from the trainer.
pub struct Act<'a, 'w, A> {
    /// The current actor with the rollout's normaliser statistics and the task's
    /// [`ActionMap`] (rebuilt every control step: the normaliser moves every step).
    pub policy: &'a Policy<'w>,
    /// PPO's exploration noise `sigma * N(0, 1)` (normalised action units), added to the
    /// policy's mean action inside the control tick; zero gives the evaluation's step.
    pub exploration: Action,
    /// The attack inside the tick ([`firmware::attack::NoAttack`] for plain PPO).
    pub attack: &'a mut A,
    /// Its budget (normalised units).
    pub budget: &'a Budget,
    /// The attack's RNG.
    pub rng: &'a mut FirmwareRng,
}

/// One control step's result (10 ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskStep {
    /// The raw observation after the step (sensor units).
    pub obs: [f32; OBS_DIM],
    /// The step's reward (without the trainer's terminal reward).
    pub reward: f32,
    /// The robot fell: the episode ends here.
    pub fallen: bool,
    /// The controller entered safe mode in the step, or will at the next control tick (the
    /// observation after the step fails its sensor bounds): the episode ends here, as on a
    /// fall.
    pub safe_mode: bool,
    /// Forward velocity of the trunk, m/s (for progress reports).
    pub forward_velocity: f32,
    /// Torques of the step's last physics step (N m; zero for tasks without a plant).
    pub torques: Torques,
    /// The control tick's output (mean action, applied action, targets, perturbation);
    /// `None` when the controller was already in safe mode and ran no policy.
    pub control: Option<ControlOutput>,
}

/// An environment the trainer can drive (one per parallel env).
pub trait Task: Send {
    /// The environment's error.
    type Error: std::fmt::Display;
    /// How the task maps actions to targets (the policy bodies' `out_offset`, `out_scale`).
    fn action_map(&self) -> ActionMap;
    /// Starts episode `k` (a deterministic start for each `k`; the controller starts over);
    /// returns the raw observation.
    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], Self::Error>;
    /// One control step through the controller with `act`.
    fn step<A: Attack>(&mut self, act: Act<'_, '_, A>) -> Result<TaskStep, Self::Error>;
}

/// A task's controller between steps: the settings and the [`ControllerState`] that goes on
/// from one step's policy to the next.
#[derive(Clone, Debug)]
pub struct ControllerSlot {
    config: ControllerConfig,
    state: Option<ControllerState>,
}

impl ControllerSlot {
    /// A slot whose first step starts a fresh controller with `config`.
    pub fn new(config: ControllerConfig) -> Self {
        Self { config, state: None }
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The next step starts a fresh controller (episode start).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Runs `f` on a controller with `policy` that goes on from the previous step (or starts
    /// fresh after [`ControllerSlot::reset`]), with `exploration` set, and keeps its state.
    pub fn run<'w, R>(
        &mut self,
        policy: &Policy<'w>,
        exploration: Action,
        f: impl FnOnce(&mut Controller<'w>) -> R,
    ) -> Result<R, GainsError> {
        let state = self.state.unwrap_or_else(|| ControllerState::start(policy));
        let mut c = Controller::from_state(policy.clone(), self.config, state)?;
        c.set_exploration(exploration);
        let out = f(&mut c);
        self.state = Some(c.state());
        Ok(out)
    }
}
