//! Where the evaluated networks come from: the `nominal` stand-in victim (holds the
//! standing pose) or a weights image file; STAR mask images.

use std::path::Path;

use firmware::attack::star::MaskBody;
use firmware::image::{ImageBody, RobotId};
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;

use crate::image_io::{ImageBytes, ImageFileError};
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// A victim whose output is always 0, so its targets are the nominal pose: zero weights and
/// biases, `obs_mean` 0, `obs_var` 1, `out_offset` = the robot's nominal joint angles (rad),
/// `out_scale` = its action scale (rad per unit), `out_std` 1.
pub fn nominal_victim(robot: &RobotConfig) -> Params<VictimBody> {
    let mut p = Params::<VictimBody>::zeroed();
    let body = p.get_mut();
    body.obs_var = [1.0; 34];
    body.out_offset = robot.nominal_joint_angles;
    body.out_scale = [robot.action_scale; 12];
    body.out_std = [1.0; 12];
    p
}

/// A network read from a weights image, with the robot the image names.
#[derive(Clone, Debug)]
pub struct LoadedNet<B: F32Pod> {
    /// The weights and statistics.
    pub body: Params<B>,
    /// The robot the image was made for.
    pub robot: RobotId,
}

/// Reads a victim weights image (checked: magic, CRC, kind, shapes, finite values).
pub fn load_victim(path: &Path) -> Result<LoadedNet<VictimBody>, ImageFileError> {
    load(path)
}

/// Reads a STAR mask weights image (same checks as [`load_victim`]).
pub fn load_mask(path: &Path) -> Result<LoadedNet<MaskBody>, ImageFileError> {
    load(path)
}

fn load<B: ImageBody>(path: &Path) -> Result<LoadedNet<B>, ImageFileError> {
    let bytes = ImageBytes::read(path)?;
    let image = bytes.parse::<B>()?;
    Ok(LoadedNet { body: Params::copy_of(image.body), robot: image.robot })
}

/// Whether an image made for `image` may drive the robot named `robot` (an image tied to
/// no robot fits any).
pub fn fits_robot(image: RobotId, robot: &str) -> bool {
    match image {
        RobotId::Unspecified => true,
        RobotId::Anymal => robot == "anymal",
        RobotId::Aliengo => robot == "aliengo",
    }
}
