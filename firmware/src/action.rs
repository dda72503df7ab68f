//! What the policy outputs and what the joints receive.

use crate::obs::NUM_JOINTS;

/// The victim network's output, in normalised action units (before scaling).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Action(pub [f32; NUM_JOINTS]);

/// Joint position targets (rad), in the robot's joint order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTargets(pub [f32; NUM_JOINTS]);

/// Joint torques (N m), in the robot's joint order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Torques(pub [f32; NUM_JOINTS]);

impl Torques {
    /// Sum of squared torques (N^2 m^2), the reward's effort term.
    pub fn sum_sq(&self) -> f32 {
        self.0.iter().map(|t| t * t).sum()
    }
}
