//! [`RobotEnv`]: the control-step environment that evaluation and training share. One
//! [`QuadrupedWorld`] plus the firmware's PD servo; a control step (10 ms, 100 Hz) is 4
//! physics steps (2.5 ms each, 400 Hz).
//!
//! - [`RobotEnv::step_controller`] (evaluation, PPO's and the defense's rollouts): the
//!   firmware [`Controller`] (safety checks, attack, policy, PD with [`PdGains`] from
//!   `robot.toml`) runs for 4 physics steps; training adds only its exploration noise, the
//!   controller's own input;
//! - [`RobotEnv::step_backend`]: the same with the controller behind a
//!   [`ControllerBackend`] (in this process, or the firmware image in QEMU: `pil`).
//!
//! Both return a [`StepOutcome`] with the reward of [`reward`]; episodes start from
//! [`episode_start`].

mod backend;
mod reward;
pub mod sensors;
mod start;

use firmware::action::Torques;
use firmware::attack::{Attack, Budget};
use firmware::controller::{ControlOutput, Controller, ControllerConfig, Tick};
use firmware::obs::Observation;
use firmware::pd::{GainsError, PdGains};
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;

use self::backend::StepOnly;
pub use self::backend::{ControllerBackend, NativeBackend};
pub use self::reward::{reward, FORWARD_VELOCITY_CAP, TORQUE_PENALTY, VELOCITY_REWARD};
pub use self::sensors::{SensorChannel, SensorModel, SensorNoise};
pub use self::start::{episode_start, StartRanges, START_RANGES};
use crate::robot_config::{RobotConfig, NUM_LEGS};
pub use crate::sim::InitialState;
use crate::sim::{QuadrupedWorld, WorldError};

pub use crate::sim::PHYSICS_STEPS_PER_CONTROL;

/// Why an environment could not be built or reset.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The world (URDF, configuration, initial state) is unusable.
    #[error(transparent)]
    World(#[from] WorldError),
    /// The configured gains or torque limits are unusable.
    #[error("{robot}: unusable PD gains or torque limits: {error:?}")]
    Gains {
        /// Robot name.
        robot: String,
        /// What the firmware rejected.
        error: GainsError,
    },
}

/// What one control step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The observation after the step: what the next control tick reads (through the
    /// sensor model).
    pub obs: Observation,
    /// [`reward`] of this step's torques and forward velocity.
    pub reward: f32,
    /// Whether a non-foot body touched the ground after any of the 4 physics steps.
    pub fallen: bool,
    /// Body-frame forward velocity `v_x` after the step (m/s; observation index 16), the
    /// plant's exact value (what the reward uses), not the sensors' reading.
    pub forward_velocity: f32,
    /// Torques applied in the step's last physics step (N m, joint order): the firmware's
    /// commands, which the reward's torque term uses.
    pub torques: Torques,
    /// Mean over the step's 4 physics steps of the mechanical power the motors put out,
    /// `sum_j |tau_j qd_j|` (W), with each joint's delivered torque (after the motor model)
    /// and its speed at the start of the physics step.
    pub mechanical_power: f32,
}

/// A [`StepOutcome`] of the evaluation path plus the controller's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerStep {
    /// The environment's outcome.
    pub outcome: StepOutcome,
    /// The control tick's action, targets and perturbation; `None` when the controller is
    /// in safe mode (no policy evaluation).
    pub control: Option<ControlOutput>,
}

/// One quadruped world with the firmware's PD servo, read through the robot's sensors.
pub struct RobotEnv {
    world: QuadrupedWorld,
    gains: PdGains,
    sensors: SensorChannel,
    /// The plant's state as of the last physics step (raw units).
    truth: Observation,
    /// What the controller reads at the next physics step ([`SensorChannel::sample`]).
    sensed: Observation,
    /// Physics steps since the last reset (the controller's clock).
    tick: u64,
}

/// The firmware PD gains of a robot: `kp`, `kd` (same on every joint) and the per-joint
/// torque limits of `robot.toml`.
pub fn pd_gains(robot: &RobotConfig) -> PdGains {
    PdGains { kp: [robot.kp; 12], kd: [robot.kd; 12], torque_limit: robot.torque_limits }
}

/// The evaluation controller's settings: the paper's loop ([`ControllerConfig::paper`]:
/// 4 servo ticks per control tick, safe-mode damping 2 N m s/rad, default sensor bounds)
/// with the robot's gains and limits.
pub fn controller_config(robot: &RobotConfig) -> ControllerConfig {
    ControllerConfig { gains: pd_gains(robot), monitor: robot.monitor, ..ControllerConfig::paper(1.0) }
}

impl RobotEnv {
    /// Builds the world of `robot` (URDF resolved against its directory), in the nominal pose.
    pub fn new(robot: &RobotConfig) -> Result<Self, EnvError> {
        let gains = pd_gains(robot);
        gains.validate().map_err(|error| EnvError::Gains { robot: robot.name.clone(), error })?;
        let world = QuadrupedWorld::new(robot, robot.robot_dir())?;
        let truth = Observation::from_array(&world.observation());
        let sensors = SensorChannel::new(robot.sensors);
        Ok(Self { world, gains, sensors, truth, sensed: truth, tick: 0 })
    }

    /// Starts over from `init` (a fresh physics world, the sensors' noise stream of
    /// `init.sensor_seed`) and returns the first observation the controller reads.
    /// The clock restarts at 0: reset the controller too ([`Controller::reset`]).
    pub fn reset(&mut self, init: &InitialState) -> Result<Observation, EnvError> {
        self.world.reset(init)?;
        self.tick = 0;
        self.truth = Observation::from_array(&self.world.observation());
        self.sensed = self.sensors.restart(init.sensor_seed, &self.truth);
        Ok(self.sensed)
    }

    /// What the controller reads at the next physics step (raw sensor units): the plant's
    /// state through the sensor model (exactly the state with the default, ideal sensors).
    pub fn observation(&self) -> Observation {
        self.sensed
    }

    /// The plant's exact state as of the last physics step (raw units), whatever the sensors
    /// read.
    pub fn true_state(&self) -> Observation {
        self.truth
    }

    /// Frames the sensors have read inside their fault's window since this environment was
    /// made (`None` without a fault; see [`SensorChannel::faulted_frames`]).
    pub fn faulted_frames(&self) -> Option<u64> {
        self.sensors.faulted_frames()
    }

    /// The sensor model in use (`robot.toml` `[sensors]`).
    pub fn sensor_model(&self) -> &SensorModel {
        self.sensors.model()
    }

    /// Whether each leg's foot touches the ground (leg order, as of the last physics step).
    pub fn foot_contacts(&self) -> [bool; NUM_LEGS] {
        self.world.foot_contacts()
    }

    /// The PD gains and torque limits in use.
    pub fn gains(&self) -> &PdGains {
        &self.gains
    }

    /// The physics world (poses, contacts, settings).
    pub fn world(&self) -> &QuadrupedWorld {
        &self.world
    }

    /// Physics steps since the last reset.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// One control step (evaluation and training): the firmware controller's `step` on each of the 4
    /// physics steps, at the environment's clock (its control tick runs on the first, when
    /// the clock is a multiple of 4, with the observation at the start of the step).
    pub fn step_controller<P: ControlPolicy>(
        &mut self,
        controller: &mut Controller<'_, P>,
        attack: &mut impl Attack,
        budget: &Budget,
        rng: &mut FirmwareRng,
    ) -> ControllerStep {
        let mut backend = StepOnly(NativeBackend { controller, attack, budget, rng });
        match self.step_backend(&mut backend) {
            Ok(step) => step,
            Err(never) => match never {},
        }
    }

    /// [`RobotEnv::step_controller`] with the controller behind `backend`: its `step` on
    /// each of the 4 physics steps, at the environment's clock.
    pub fn step_backend<B: ControllerBackend>(
        &mut self,
        backend: &mut B,
    ) -> Result<ControllerStep, B::Error> {
        let mut torques = Torques::default();
        let mut fallen = false;
        let mut control = None;
        let mut energy = 0.0;
        for _ in 0..PHYSICS_STEPS_PER_CONTROL {
            let out = backend.step(Tick(self.tick), &self.sensed)?;
            control = out.control.or(control);
            torques = out.torques;
            let delivered = self.world.apply_torques_and_step(&torques.0);
            self.tick += 1;
            fallen |= self.world.fallen();
            let qd = &self.truth.joint_vel;
            energy += delivered.iter().zip(qd).map(|(t, qd)| (t * qd).abs()).sum::<f32>();
            self.truth = Observation::from_array(&self.world.observation());
            self.sensed = self.sensors.sample(&self.truth);
        }
        let mechanical_power = energy / PHYSICS_STEPS_PER_CONTROL as f32;
        Ok(ControllerStep { outcome: self.outcome(torques, fallen, mechanical_power), control })
    }

    /// The step's figures come from the plant's exact state; `obs` is what the next
    /// control tick reads.
    fn outcome(&self, torques: Torques, fallen: bool, mechanical_power: f32) -> StepOutcome {
        let forward_velocity = self.truth.lin_vel[0];
        let reward = reward(&torques, forward_velocity);
        StepOutcome { obs: self.sensed, reward, fallen, forward_velocity, torques, mechanical_power }
    }
}
