//! The state an episode starts from: the nominal standing pose plus optional perturbations.

use crate::robot_config::NUM_JOINTS;

/// Perturbations of the nominal pose at reset. All zero ([`InitialState::default`]) is the
/// nominal pose at the configured trunk height, at rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InitialState {
    /// Added to the nominal joint angles, rad, in config joint order.
    pub joint_offsets: [f32; NUM_JOINTS],
    /// Added to the configured trunk height, m.
    pub height_offset: f32,
    /// Base roll about the world x axis, rad.
    pub roll: f32,
    /// Base pitch about the world y axis, rad.
    pub pitch: f32,
    /// Base yaw about the world z axis, rad.
    pub yaw: f32,
    /// Linear velocity of the base link frame origin, world frame, m/s.
    pub base_linear_velocity: [f32; 3],
    /// Angular velocity of the base, world frame, rad/s.
    pub base_angular_velocity: [f32; 3],
    /// Joint velocities, rad/s, in config joint order.
    pub joint_velocities: [f32; NUM_JOINTS],
    /// Seed of the sensors' noise stream from this start (unused by ideal sensors; see
    /// `env::sensors`): a restart from the same start replays the same noise.
    pub sensor_seed: u64,
}

/// An [`InitialState`] field that is not a finite number.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("initial state field `{field}` is not finite")]
pub struct NonFiniteInitialState {
    /// The field, e.g. `joint_offsets[3]`.
    pub field: String,
}

impl InitialState {
    /// Checks that every field is finite.
    pub fn check(&self) -> Result<(), NonFiniteInitialState> {
        let scalars = [
            ("height_offset", self.height_offset),
            ("roll", self.roll),
            ("pitch", self.pitch),
            ("yaw", self.yaw),
        ];
        let arrays: [(&str, &[f32]); 4] = [
            ("joint_offsets", &self.joint_offsets),
            ("base_linear_velocity", &self.base_linear_velocity),
            ("base_angular_velocity", &self.base_angular_velocity),
            ("joint_velocities", &self.joint_velocities),
        ];
        if let Some((name, _)) = scalars.iter().find(|(_, v)| !v.is_finite()) {
            return Err(NonFiniteInitialState { field: name.to_string() });
        }
        for (name, values) in arrays {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(NonFiniteInitialState { field: format!("{name}[{i}]") });
            }
        }
        Ok(())
    }
}
