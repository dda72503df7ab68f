//! Forward kinematics of the model: body poses and velocities from a base state and joint
//! angles, used to place the bodies at reset. World frame, z up; m, rad, m/s, rad/s.

use rapier3d::math::{Pose, Rotation, Vector};

use super::model::RobotModel;

/// Pose and velocities of the root body's link frame.
#[derive(Clone, Copy, Debug)]
pub struct BaseState {
    /// Pose of the root link frame.
    pub pose: Pose,
    /// Velocity of the root link frame origin, m/s.
    pub linear_velocity: Vector,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector,
}

/// The state of one body as rapier wants it: pose, centre-of-mass velocity, angular velocity.
#[derive(Clone, Copy, Debug)]
pub struct BodyState {
    /// Body (link) frame pose.
    pub pose: Pose,
    /// Velocity of the centre of mass, m/s.
    pub com_velocity: Vector,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector,
}

/// Every body's state, in model body order, for joint angles `q` and velocities `qd`
/// (indexed by model joint).
pub fn body_states(model: &RobotModel, base: &BaseState, q: &[f32], qd: &[f32]) -> Vec<BodyState> {
    let root_com = base.pose * model.bodies[0].mass.local_com;
    let root_offset = root_com - base.pose.translation;
    let mut states = vec![
        BodyState {
            pose: base.pose,
            com_velocity: base.linear_velocity + base.angular_velocity.cross(root_offset),
            angular_velocity: base.angular_velocity,
        };
        model.bodies.len()
    ];
    for (j, joint) in model.joints.iter().enumerate() {
        let parent = states[joint.parent];
        let frame = parent.pose * joint.frame_in_parent;
        let pose =
            frame * Pose::from_rotation(Rotation::from_rotation_x(q[j])) * joint.frame_in_child.inverse();
        let axis = frame.rotation * Vector::X;
        let angular_velocity = parent.angular_velocity + axis * qd[j];
        let anchor = frame.translation;
        let parent_com = parent.pose * model.bodies[joint.parent].mass.local_com;
        let anchor_velocity = parent.com_velocity + parent.angular_velocity.cross(anchor - parent_com);
        let com = pose * model.bodies[joint.child].mass.local_com;
        states[joint.child] = BodyState {
            pose,
            com_velocity: anchor_velocity + angular_velocity.cross(com - anchor),
            angular_velocity,
        };
    }
    states
}
