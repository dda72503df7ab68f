//! The trained victim as the firmware's [`VictimBody`]: the normaliser statistics frozen into
//! `obs_mean` / `obs_var`, the nominal pose as `out_offset` (rad), the action scale as
//! `out_scale` (rad per unit), the trained std as `out_std`, and the actor unchanged.

use std::path::Path;

use firmware::image::RobotId;
use firmware::policy::VictimBody;

use super::error::PpoError;
use super::trainer::TrainState;
use crate::image_io::write_image;
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// The weights-image body of the current state (on the heap: 90 KB).
pub fn victim_body(state: &TrainState, nominal: &[f32; 12], action_scale: f32) -> Params<VictimBody> {
    let mut p: Params<VictimBody> = Params::zeroed();
    let b = p.get_mut();
    let (mean, var) = state.norm.frozen();
    b.obs_mean = mean;
    b.obs_var = var;
    b.out_offset = *nominal;
    b.out_scale = [action_scale; 12];
    b.out_std = *state.model.std();
    b.net.clone_from(state.model.actor());
    p
}

/// The image's robot tag from the robot's name (`anymal`, `aliengo`; else unspecified).
pub fn robot_id(name: &str) -> RobotId {
    match name {
        "anymal" => RobotId::Anymal,
        "aliengo" => RobotId::Aliengo,
        _ => RobotId::Unspecified,
    }
}

/// Writes the victim weights image of `state` for `robot` (atomically).
pub fn write_victim(path: &Path, state: &TrainState, robot: &RobotConfig) -> Result<(), PpoError> {
    let body = victim_body(state, &robot.nominal_joint_angles, robot.action_scale);
    write_image(path, robot_id(&robot.name), body.get())
        .map_err(|e| PpoError::Io { path: path.into(), source: std::io::Error::other(e.to_string()) })
}
