//! The trained victim as the firmware's [`VictimBody`]: the normaliser statistics frozen into
//! `obs_mean` / `obs_var`, the nominal pose as `out_offset` (rad), the action scale as
//! `out_scale` (rad per unit), the trained std as `out_std`, and the actor unchanged.

use std::path::Path;

use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::policy::VictimBody;

use super::error::PpoError;
use super::model::ActorCritic;
use super::trainer::TrainState;
use plant::image_io::{robot_id, write_image};
use plant::params::Params;
use plant::robot_config::RobotConfig;

/// How a task maps the network's output to joint targets: `target = offset + scale * a`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionMap {
    /// The nominal pose (rad).
    pub offset: [f32; NUM_JOINTS],
    /// The action scale (rad per normalised action unit).
    pub scale: [f32; NUM_JOINTS],
}

impl ActionMap {
    /// RaiSim's map: `nominal + action_scale * a`.
    pub fn new(nominal: &[f32; NUM_JOINTS], action_scale: f32) -> Self {
        Self { offset: *nominal, scale: [action_scale; NUM_JOINTS] }
    }
}

/// The firmware body of `model`'s actor with the normaliser statistics `stats` (f32 mean and
/// variance, as [`super::normalizer::RunningNorm::frozen`]) and `map`: what the exported
/// image holds, and what the controller runs in each rollout step (on the heap: 90 KB).
pub fn body_of(
    model: &ActorCritic,
    stats: &([f32; OBS_DIM], [f32; OBS_DIM]),
    map: &ActionMap,
) -> Params<VictimBody> {
    let mut p: Params<VictimBody> = Params::zeroed();
    let b = p.get_mut();
    b.obs_mean = stats.0;
    b.obs_var = stats.1;
    b.out_offset = map.offset;
    b.out_scale = map.scale;
    b.out_std = *model.std();
    b.net.clone_from(model.actor());
    p
}

/// The weights-image body of the current state (on the heap: 90 KB).
pub fn victim_body(state: &TrainState, nominal: &[f32; 12], action_scale: f32) -> Params<VictimBody> {
    body_of(&state.model, &state.norm.frozen(), &ActionMap::new(nominal, action_scale))
}

/// Writes the victim weights image of `state` for `robot` (atomically).
pub fn write_victim(path: &Path, state: &TrainState, robot: &RobotConfig) -> Result<(), PpoError> {
    let body = victim_body(state, &robot.nominal_joint_angles, robot.action_scale);
    write_image(path, robot_id(&robot.name), body.get())
        .map_err(|e| PpoError::Io { path: path.into(), source: std::io::Error::other(e.to_string()) })
}

/// The victim's value network as the firmware's critic body: the critic reads the
/// victim-normalised state (identity normaliser here), and its output is the value in
/// return units (offset 0, scale 1, std 0).
pub fn critic_body(model: &ActorCritic) -> Params<firmware::attack::critic::CriticBody> {
    let mut p: Params<firmware::attack::critic::CriticBody> = Params::zeroed();
    let b = p.get_mut();
    b.obs_var = [1.0; OBS_DIM];
    b.out_scale = [1.0; 1];
    b.net.clone_from(model.critic());
    p
}
