//! Where the controller runs: [`ControllerBackend`] is the one interface the evaluation
//! loop ([`RobotEnv::step_backend`](super::RobotEnv::step_backend),
//! [`run_episode_with`](crate::episode::run_episode_with)) drives. [`NativeBackend`] calls
//! the firmware crate in this process; `pil::PilBackend` sends the same calls over the link
//! to the firmware image running in QEMU. Nothing else differs, so equal digests mean the
//! MCU build computed the same torques as the host build.

use std::convert::Infallible;

use firmware::attack::{Attack, Budget};
use firmware::monitor::MonitorAction;

use crate::episode::MonitorCounts;
use firmware::controller::{Controller, StepOutput, Tick};
use firmware::obs::Observation;
use firmware::policy::{ControlPolicy, Policy};
use firmware::rng::FirmwareRng;

/// A controller the environment can step: the firmware's `Controller::step` and its
/// restart, wherever they execute.
pub trait ControllerBackend {
    /// Why a step could not be carried out (never, natively; a link failure for PIL).
    type Error: std::error::Error + Send + Sync + 'static;
    /// Episode start or after a fall: `Controller::reset` and `Attack::begin_episode`.
    fn restart(&mut self) -> Result<(), Self::Error>;
    /// One physics-rate step at `now` on `obs`: the control tick when `now` is a multiple
    /// of 4, then the servo tick.
    fn step(&mut self, now: Tick, obs: &Observation) -> Result<StepOutput, Self::Error>;
    /// The sensor-consistency monitor's counts so far, `None` while it is off (or where the
    /// backend cannot see them).
    fn monitor_counts(&self) -> Option<MonitorCounts> {
        None
    }
}

/// The firmware controller in this process (what `host-sim run` and `eval` use).
pub struct NativeBackend<'c, 'w, A, P: ControlPolicy = Policy<'w>> {
    /// The controller.
    pub controller: &'c mut Controller<'w, P>,
    /// The attack.
    pub attack: &'c mut A,
    /// The budget.
    pub budget: &'c Budget,
    /// The episode's RNG (attack randomness, STAR's masks).
    pub rng: &'c mut FirmwareRng,
}

impl<A: Attack, P: ControlPolicy> ControllerBackend for NativeBackend<'_, '_, A, P> {
    type Error = Infallible;

    fn restart(&mut self) -> Result<(), Infallible> {
        self.controller.reset();
        self.attack.begin_episode();
        Ok(())
    }

    fn step(&mut self, now: Tick, obs: &Observation) -> Result<StepOutput, Infallible> {
        Ok(self.controller.step(now, obs, self.attack, self.budget, self.rng))
    }

    fn monitor_counts(&self) -> Option<MonitorCounts> {
        if self.controller.config().monitor.action == MonitorAction::Off {
            return None;
        }
        let m = self.controller.monitor();
        Some(MonitorCounts { checked: m.checked, alarms: m.alarms })
    }
}

/// Steps a controller under any [`Attack`] (no restart: only for stepping).
pub(crate) struct StepOnly<'c, 'w, A, P: ControlPolicy = Policy<'w>>(pub NativeBackend<'c, 'w, A, P>);

impl<A: Attack, P: ControlPolicy> ControllerBackend for StepOnly<'_, '_, A, P> {
    type Error = Infallible;

    fn restart(&mut self) -> Result<(), Infallible> {
        self.0.controller.reset();
        Ok(())
    }

    fn step(&mut self, now: Tick, obs: &Observation) -> Result<StepOutput, Infallible> {
        let b = &mut self.0;
        Ok(b.controller.step(now, obs, b.attack, b.budget, b.rng))
    }
}
