//! PPO training of the victim policy (raisimGymTorch `rsg_anymal`, the STAR paper's Table I).
//!
//! One concept per module: [`gae`] (advantages, normalisation), [`gaussian`] (log-prob, its
//! gradient, the KL estimate), [`surrogate`] (clipped surrogate), [`value_loss`] (clipped
//! value loss), [`adaptive_lr`] (KL schedule), [`adam`], [`grad_clip`], [`normalizer`]
//! (RaiSim's running observation statistics), [`orthogonal`] (init), [`model`] (actor = the
//! firmware's `VictimNet`, std, critic, as one flat vector), [`rollout`], [`update`],
//! [`trainer`], [`checkpoint`], [`export`] (weights image), [`curves`] (CSV / PNG), and the
//! environments: [`task`] (the trait), [`robot_task`] (a `RobotEnv`), [`synthetic`] (a test
//! task); [`command`] runs `host-sim train-victim` from its typed options.

pub mod adam;
pub mod adaptive_lr;
pub mod checkpoint;
pub mod command;
pub mod config;
pub mod curves;
pub mod error;
pub mod export;
pub mod export_critic;
pub mod gae;
pub mod gaussian;
pub mod grad_clip;
pub mod model;
pub mod normalizer;
pub mod orthogonal;
pub mod robot_task;
pub mod rollout;
pub mod smoothness;
pub mod surrogate;
pub mod synthetic;
pub mod task;
pub mod trainer;
pub mod update;
pub mod value_loss;

pub use config::PpoConfig;
pub use error::PpoError;
pub use trainer::{run_iteration, run_iteration_robust, run_iteration_with, IterationStats, TrainState};
#[cfg(test)]
mod trainer_tests;
