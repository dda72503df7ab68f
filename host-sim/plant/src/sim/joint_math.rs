//! Joint angle and velocity of a revolute impulse joint from the two bodies' states.

use rapier3d::math::{Pose, Vector};

/// The joint angle, rad in (-pi, pi]: the twist about the joint axis (local x of both joint
/// frames) of the child joint frame relative to the parent joint frame.
/// `parent_frame` and `child_frame` are the joint frames in world coordinates.
pub fn joint_angle(parent_frame: &Pose, child_frame: &Pose) -> f32 {
    let rel = parent_frame.rotation.inverse() * child_frame.rotation;
    let (x, w) = if rel.w < 0.0 { (-rel.x, -rel.w) } else { (rel.x, rel.w) };
    wrap_angle(2.0 * x.atan2(w))
}

/// Joint velocity, rad/s: relative angular velocity (world frame, rad/s) along the axis.
pub fn joint_velocity(parent_angvel: Vector, child_angvel: Vector, axis_world: Vector) -> f32 {
    (child_angvel - parent_angvel).dot(axis_world)
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Rotation;

    #[test]
    fn angle_of_a_pure_twist_is_recovered() {
        let parent = Pose::from_rotation(Rotation::from_rotation_z(0.3));
        for q in [-3.0f32, -1.5, -0.2, 0.0, 0.4, 2.9] {
            let child = parent * Pose::from_rotation(Rotation::from_rotation_x(q));
            assert!((joint_angle(&parent, &child) - q).abs() < 1e-5, "q = {q}");
        }
    }

    #[test]
    fn wrap_stays_in_range() {
        for a in [-7.0f32, -3.2, 3.2, 6.5, 10.0] {
            let w = wrap_angle(a);
            assert!(w > -std::f32::consts::PI - 1e-6 && w <= std::f32::consts::PI + 1e-6);
            assert!(((w - a) / std::f32::consts::TAU).round() * std::f32::consts::TAU - (w - a) < 1e-4);
        }
    }
}
