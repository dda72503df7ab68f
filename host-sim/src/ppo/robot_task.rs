//! The real environment for training: a [`RobotEnv`] with RaiSim's action map
//! `target = nominal + action_scale * a` (rad; not clipped, as raisimGymTorch), episode
//! starts from [`episode_start`] with the run's seed.

use firmware::action::JointTargets;
use firmware::obs::{NUM_JOINTS, OBS_DIM};

use super::task::{Task, TaskStep};
use crate::env::{episode_start, EnvError, RobotEnv};
use crate::robot_config::RobotConfig;

/// One training environment of a robot.
pub struct RobotTask {
    env: RobotEnv,
    robot: RobotConfig,
    seed: u64,
}

impl RobotTask {
    /// Builds the environment; episode starts are drawn with `seed`.
    pub fn new(robot: &RobotConfig, seed: u64) -> Result<Self, EnvError> {
        Ok(Self { env: RobotEnv::new(robot)?, robot: robot.clone(), seed })
    }

    /// Joint targets of an action (network output units): `nominal + scale * a`, rad.
    pub fn targets(&self, a: &[f32; NUM_JOINTS]) -> JointTargets {
        let mut t = [0.0f32; NUM_JOINTS];
        for ((t, a), n) in t.iter_mut().zip(a).zip(&self.robot.nominal_joint_angles) {
            *t = *n + self.robot.action_scale * *a;
        }
        JointTargets(t)
    }
}

impl Task for RobotTask {
    type Error = EnvError;

    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], EnvError> {
        let init = episode_start(&self.robot, self.seed, k);
        Ok(*self.env.reset(&init)?.as_array())
    }

    fn step(&mut self, a: &[f32; NUM_JOINTS]) -> TaskStep {
        let out = self.env.step_targets(&self.targets(a));
        TaskStep {
            obs: *out.obs.as_array(),
            reward: out.reward,
            fallen: out.fallen,
            forward_velocity: out.forward_velocity,
        }
    }
}
