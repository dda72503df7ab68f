//! A plain pose for drawing and logging, free of rapier types.

use rapier3d::math::Pose;

/// Position (m, world frame) and orientation (unit quaternion x, y, z, w; body to world).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Position of the frame origin, m.
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

impl From<Pose> for BodyPose {
    fn from(p: Pose) -> Self {
        Self { position: p.translation.to_array(), orientation: p.rotation.to_array() }
    }
}
