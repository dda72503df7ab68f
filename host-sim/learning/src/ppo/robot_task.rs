//! The real environment for training: a [`RobotEnv`] stepped by the firmware [`Controller`]
//! exactly as evaluation steps it ([`RobotEnv::step_controller`]: sensor bounds, the attack
//! inside the tick, policy, RaiSim's action map `target = nominal + action_scale * a` (rad;
//! not clipped, as raisimGymTorch), safe mode, the PD servo), plus PPO's exploration noise;
//! episode starts from [`episode_start`] with the run's seed.
//!
//! [`Controller`]: firmware::controller::Controller

use firmware::attack::Attack;
use firmware::controller::Mode;
use firmware::obs::OBS_DIM;

use super::export::ActionMap;
use super::task::{Act, ControllerSlot, Task, TaskStep};
use plant::env::{controller_config, episode_start, EnvError, RobotEnv};
use plant::robot_config::RobotConfig;

/// One training environment of a robot.
pub struct RobotTask {
    env: RobotEnv,
    robot: RobotConfig,
    seed: u64,
    controller: ControllerSlot,
}

impl RobotTask {
    /// Builds the environment, with the evaluation's controller settings
    /// ([`controller_config`]); episode starts are drawn with `seed`.
    pub fn new(robot: &RobotConfig, seed: u64) -> Result<Self, EnvError> {
        Ok(Self {
            env: RobotEnv::new(robot)?,
            robot: robot.clone(),
            seed,
            controller: ControllerSlot::new(controller_config(robot)),
        })
    }
}

impl Task for RobotTask {
    type Error = EnvError;

    fn action_map(&self) -> ActionMap {
        ActionMap::new(&self.robot.nominal_joint_angles, self.robot.action_scale)
    }

    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], EnvError> {
        let init = episode_start(&self.robot, self.seed, k);
        self.controller.reset();
        Ok(*self.env.reset(&init)?.as_array())
    }

    fn step<A: Attack>(&mut self, act: Act<'_, '_, A>) -> Result<TaskStep, EnvError> {
        let env = &mut self.env;
        let (step, mode) = self
            .controller
            .run(act.policy, act.exploration, |c| {
                (env.step_controller(c, act.attack, act.budget, act.rng), c.status().mode)
            })
            .map_err(|error| EnvError::Gains { robot: self.robot.name.clone(), error })?;
        let out = step.outcome;
        let next_tick_faults = self.controller.config().bounds.check_observation(&out.obs).is_err();
        Ok(TaskStep {
            obs: *out.obs.as_array(),
            reward: out.reward,
            fallen: out.fallen,
            safe_mode: mode != Mode::Running || next_tick_faults,
            forward_velocity: out.forward_velocity,
            torques: out.torques,
            control: step.control,
        })
    }
}

#[cfg(test)]
mod tests {
    use firmware::action::Action;
    use firmware::attack::{AnyAttack, Budget, NoAttack};
    use firmware::controller::Controller;
    use firmware::digest::Digest;
    use firmware::obs::Observation;
    use firmware::policy::Policy;
    use firmware::rng::FirmwareRng;

    use super::*;
    use plant::episode::{digest_step, run_episode, EpisodeConfig};

    /// Training and evaluation share the controller: a training rollout of the shipped
    /// ANYmal victim with zero exploration noise (100 control steps of episode 3, no fall)
    /// has the trajectory digest of the evaluation episode from the same start.
    #[test]
    fn zero_noise_training_rollout_has_the_evaluation_digest() {
        let robot = plant::robots::load_named("anymal").unwrap();
        let victim = plant::victim::load_victim(&robot.robot_dir().join("victim.img")).unwrap().body;
        let policy = Policy::new(victim.get()).unwrap();
        let (seed, k, steps) = (5, 3, 100);
        let budget = Budget::normalised(0.0);

        let mut env = RobotEnv::new(&robot).unwrap();
        let mut controller = Controller::new(policy.clone(), controller_config(&robot)).unwrap();
        let config = EpisodeConfig { control_steps: steps, ..EpisodeConfig::default() };
        let start = episode_start(&robot, seed, k);
        let mut rng = FirmwareRng::seed_from_u64(1);
        let eval = run_episode(
            &mut env,
            &mut controller,
            &mut AnyAttack::None(NoAttack),
            &budget,
            &start,
            &mut rng,
            &config,
        )
        .unwrap()
        .summary;
        assert_eq!((eval.falls, eval.safe_mode_entries), (0, 0));

        let mut task = RobotTask::new(&robot, seed).unwrap();
        let mut obs = task.reset(k).unwrap();
        let mut digest = Digest::new();
        for _ in 0..steps {
            let act = Act {
                policy: &policy,
                exploration: Action::default(),
                attack: &mut NoAttack,
                budget: &budget,
                rng: &mut rng,
            };
            let step = task.step(act).unwrap();
            let action = step.control.map(|c| c.action).unwrap_or_default();
            digest_step(&mut digest, &Observation::from_array(&obs), &action, &step.torques);
            assert!(!step.fallen && !step.safe_mode);
            obs = step.obs;
        }
        assert_eq!(digest.value(), eval.trace_digest);
    }
}
