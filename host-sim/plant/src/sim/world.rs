//! [`QuadrupedWorld`]: one robot on flat ground, stepped at 400 Hz by rapier3d with impulse
//! joints. No hidden clock and no global state: the world changes only through
//! [`QuadrupedWorld::reset`] and [`QuadrupedWorld::apply_torques_and_step`], and the same
//! calls give bit-identical states.

use std::path::Path;

use rapier3d::prelude::*;

use super::actuator::{with_armature, DcMotor};
use super::assembly::Assembly;
use super::body_pose::BodyPose;
use super::contacts::{for_each_touching_body, UncollidedShapes};
use super::initial_state::{InitialState, NonFiniteInitialState};
use super::joint_math::{joint_angle, joint_velocity};
use super::model::RobotModel;
use super::placement::{body_states, BaseState};
use super::settings::PhysicsSettings;
use super::urdf::{Urdf, UrdfError};
use crate::robot_config::{ConfigError, RobotConfig, NUM_JOINTS, NUM_LEGS};

/// Length of [`QuadrupedWorld::observation`].
pub const OBSERVATION_LEN: usize = 34;

/// Why a world could not be built or reset.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The URDF is unreadable or inconsistent.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The configuration does not fit the URDF.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The initial state has a non-finite field.
    #[error(transparent)]
    InitialState(#[from] NonFiniteInitialState),
}

/// One quadruped on flat ground.
pub struct QuadrupedWorld {
    model: RobotModel,
    settings: PhysicsSettings,
    friction: f32,
    nominal: [f32; NUM_JOINTS],
    trunk_height: f32,
    torque_limits: [f32; NUM_JOINTS],
    /// The DC motor model when `robot.toml` makes it active (`None`: ideal actuators).
    motor: Option<DcMotor>,
    /// Mass properties of each model body as rapier gets them (the model's, plus the
    /// armature of the joint that drives it under the DC motor model).
    masses: Vec<MassProperties>,
    /// Model joint index of each config joint.
    joint_order: [usize; NUM_JOINTS],
    /// Model body index of each leg's foot link.
    foot_bodies: [usize; NUM_LEGS],
    assembly: Assembly,
    /// The shapes without a ground collider (under [`GroundContacts::FeetOnly`]).
    uncollided: UncollidedShapes,
    /// Whether one of them touched the ground at the start of the last step.
    uncollided_touching: bool,
}

impl QuadrupedWorld {
    /// Builds the world for `config`, reading its URDF from `robot_dir`, with the default
    /// [`PhysicsSettings`], and places the robot in the nominal pose.
    pub fn new(config: &RobotConfig, robot_dir: &Path) -> Result<Self, WorldError> {
        Self::with_settings(config, robot_dir, PhysicsSettings::default())
    }

    /// As [`Self::new`], with explicit solver settings.
    pub fn with_settings(
        config: &RobotConfig,
        robot_dir: &Path,
        settings: PhysicsSettings,
    ) -> Result<Self, WorldError> {
        let urdf = Urdf::load(&robot_dir.join(&config.urdf))?;
        config.check_against_urdf(&urdf)?;
        let model = RobotModel::build(&urdf)?;
        let joint_order = config_joint_order(config, &model)?;
        let foot_bodies = config_foot_bodies(config, &model)?;
        let motor = config.actuators.active_dc_motor().copied();
        let masses = body_masses(&model, &joint_order, motor.as_ref(), config.trunk_mass_scale);
        let assembly = Assembly::new(&model, &masses, &settings, config.ground_friction, &foot_bodies);
        let uncollided = UncollidedShapes::new(&model, &foot_bodies, settings.ground_contacts);
        let mut world = Self {
            model,
            settings,
            friction: config.ground_friction,
            nominal: config.nominal_joint_angles,
            trunk_height: config.trunk_height,
            torque_limits: config.torque_limits,
            motor,
            masses,
            joint_order,
            foot_bodies,
            assembly,
            uncollided,
            uncollided_touching: false,
        };
        world.reset(&InitialState::default())?;
        Ok(world)
    }

    /// Starts over from a fresh rapier world (no contact or solver memory of earlier
    /// episodes) with the robot in the nominal pose perturbed by `initial`.
    pub fn reset(&mut self, initial: &InitialState) -> Result<(), WorldError> {
        initial.check()?;
        self.assembly =
            Assembly::new(&self.model, &self.masses, &self.settings, self.friction, &self.foot_bodies);
        self.uncollided_touching = false;
        let base = BaseState {
            pose: Pose::from_parts(
                Vector::new(0.0, 0.0, self.trunk_height + initial.height_offset),
                Rotation::from_euler(
                    rapier3d::glamx::EulerRot::ZYX,
                    initial.yaw,
                    initial.pitch,
                    initial.roll,
                ),
            ),
            linear_velocity: Vector::from_array(initial.base_linear_velocity),
            angular_velocity: Vector::from_array(initial.base_angular_velocity),
        };
        let mut q = vec![0.0; self.model.joints.len()];
        let mut qd = vec![0.0; self.model.joints.len()];
        for (k, &j) in self.joint_order.iter().enumerate() {
            q[j] = self.nominal[k] + initial.joint_offsets[k];
            qd[j] = initial.joint_velocities[k];
        }
        let states = body_states(&self.model, &base, &q, &qd);
        for (state, &handle) in states.iter().zip(&self.assembly.bodies) {
            if let Some(body) = self.assembly.physics.bodies.get_mut(handle) {
                body.set_position(state.pose, true);
                body.set_linvel(state.com_velocity, true);
                body.set_angvel(state.angular_velocity, true);
            }
        }
        Ok(())
    }

    /// Applies joint torques `tau` (N m, config joint order) for one physics step and steps.
    /// Each torque is an equal and opposite couple on the child and parent bodies about the
    /// joint axis, cleared after the step. A torque beyond the actuator limit of
    /// `robot.toml` is clamped to it (the motor cannot give more); a non-finite torque
    /// counts as 0. Under the `dc-motor` model the joint then receives
    /// [`DcMotor::joint_torque`] of that command at the joint's speed at the start of the
    /// step (the torque-speed envelope and the joint friction). Returns what each joint
    /// received (N m, config joint order): the command after the clamp and the motor.
    pub fn apply_torques_and_step(&mut self, tau: &[f32; NUM_JOINTS]) -> [f32; NUM_JOINTS] {
        let delivered = self.delivered_torques(tau);
        let torques = self.body_torques(&delivered);
        let bodies = &mut self.assembly.physics.bodies;
        for (&handle, torque) in self.assembly.bodies.iter().zip(torques) {
            if let Some(body) = bodies.get_mut(handle) {
                body.reset_torques(false);
                body.add_torque(torque, true);
            }
        }
        // Rapier's narrow phase reads the poses at the start of the step: so does this.
        self.uncollided_touching = self.uncollided.any_touching(|b| *self.body(b).position());
        self.assembly.physics.step();
        delivered
    }

    /// The torque each joint receives for the command `tau` (N m, config joint order): the
    /// clamp to the actuator limit (non-finite counts as 0), then the DC motor, if active, at
    /// the joints' current speeds.
    fn delivered_torques(&self, tau: &[f32; NUM_JOINTS]) -> [f32; NUM_JOINTS] {
        let speeds = self.motor.map(|m| (m, self.joint_velocities()));
        core::array::from_fn(|k| {
            let limit = self.torque_limits[k];
            let t = if tau[k].is_finite() { tau[k].clamp(-limit, limit) } else { 0.0 };
            match &speeds {
                Some((motor, qd)) => motor.joint_torque(k, t, qd[k]),
                None => t,
            }
        })
    }

    /// Net torque on each body (world frame, N m) from the joint torques `joint_torques`.
    fn body_torques(&self, joint_torques: &[f32; NUM_JOINTS]) -> Vec<Vector> {
        let mut torques = vec![Vector::ZERO; self.model.bodies.len()];
        for (k, &j) in self.joint_order.iter().enumerate() {
            let t = joint_torques[k];
            let joint = &self.model.joints[j];
            let axis = self.body(joint.parent).rotation() * (joint.frame_in_parent.rotation * Vector::X);
            torques[joint.child] += axis * t;
            torques[joint.parent] -= axis * t;
        }
        torques
    }

    /// The 34 observation values, in this order:
    /// body height (m, base link frame origin above ground; 1),
    /// world z axis in the body frame (third row of R body-to-world; (0,0,1) upright; 3),
    /// joint angles (rad, config order; 12),
    /// body-frame linear velocity of the base link frame origin (m/s; 3),
    /// body-frame angular velocity (rad/s; 3),
    /// joint velocities (rad/s, config order; 12).
    pub fn observation(&self) -> [f32; OBSERVATION_LEN] {
        let base = self.body(0);
        let pose = *base.position();
        let inv = pose.rotation.inverse();
        let up = inv * Vector::Z;
        // Velocity of the link frame origin (rapier's linvel is the centre of mass's).
        let com = pose * self.model.bodies[0].mass.local_com;
        let linvel = inv * (base.linvel() + base.angvel().cross(pose.translation - com));
        let angvel = inv * base.angvel();
        let (q, qd) = self.joint_state();
        let mut obs = [0.0; OBSERVATION_LEN];
        obs[0] = pose.translation.z;
        obs[1..4].copy_from_slice(&up.to_array());
        obs[4..16].copy_from_slice(&q);
        obs[16..19].copy_from_slice(&linvel.to_array());
        obs[19..22].copy_from_slice(&angvel.to_array());
        obs[22..34].copy_from_slice(&qd);
        obs
    }

    /// Joint angles (rad) and velocities (rad/s) in config joint order.
    pub fn joint_state(&self) -> ([f32; NUM_JOINTS], [f32; NUM_JOINTS]) {
        let q = core::array::from_fn(|k| {
            let joint = &self.model.joints[self.joint_order[k]];
            let parent_frame = self.body(joint.parent).position() * joint.frame_in_parent;
            let child_frame = self.body(joint.child).position() * joint.frame_in_child;
            joint_angle(&parent_frame, &child_frame)
        });
        (q, self.joint_velocities())
    }

    /// Joint velocities (rad/s, config joint order) alone: what the motor model needs every
    /// physics step, without the angles' trigonometry.
    fn joint_velocities(&self) -> [f32; NUM_JOINTS] {
        core::array::from_fn(|k| {
            let joint = &self.model.joints[self.joint_order[k]];
            let (parent, child) = (self.body(joint.parent), self.body(joint.child));
            let axis = (parent.position().rotation * joint.frame_in_parent.rotation) * Vector::X;
            joint_velocity(parent.angvel(), child.angvel(), axis)
        })
    }

    /// Whether any body other than the feet really touches the ground (contact point within
    /// 1 mm, as of the last step).
    pub fn fallen(&self) -> bool {
        let mut fallen = self.uncollided_touching;
        for_each_touching_body(&self.assembly.physics, self.assembly.ground, |b| {
            fallen |= !self.foot_bodies.contains(&b);
        });
        fallen
    }

    /// Whether each leg's foot link touches the ground (leg order, as of the last step).
    pub fn foot_contacts(&self) -> [bool; NUM_LEGS] {
        let mut feet = [false; NUM_LEGS];
        for_each_touching_body(&self.assembly.physics, self.assembly.ground, |b| {
            if let Some(leg) = self.foot_bodies.iter().position(|&f| f == b) {
                feet[leg] = true;
            }
        });
        feet
    }

    /// Pose of the base link frame.
    pub fn trunk_pose(&self) -> BodyPose {
        BodyPose::from(*self.body(0).position())
    }

    /// Names of the rigid bodies (each the link that owns it), in [`Self::body_poses`] order.
    pub fn body_names(&self) -> impl Iterator<Item = &str> {
        self.model.bodies.iter().map(|b| b.name.as_str())
    }

    /// Pose of every rigid body's frame.
    pub fn body_poses(&self) -> Vec<BodyPose> {
        (0..self.model.bodies.len()).map(|i| BodyPose::from(*self.body(i).position())).collect()
    }

    /// Every URDF link with its frame's pose, fixed links included (for drawing).
    pub fn link_poses(&self) -> Vec<(&str, BodyPose)> {
        let mut out = Vec::new();
        for (i, body) in self.model.bodies.iter().enumerate() {
            let pose = *self.body(i).position();
            for (name, in_body) in &body.links {
                out.push((name.as_str(), BodyPose::from(pose * *in_body)));
            }
        }
        out
    }

    /// The merged rigid-body model (shapes and mass properties per body).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The solver settings in use.
    pub fn settings(&self) -> &PhysicsSettings {
        &self.settings
    }

    /// Largest distance, m, between the two anchor points of any joint: how far the impulse
    /// joints have drifted from their constraint.
    pub fn max_joint_anchor_error(&self) -> f32 {
        self.model
            .joints
            .iter()
            .map(|joint| {
                let a = (self.body(joint.parent).position() * joint.frame_in_parent).translation;
                let b = (self.body(joint.child).position() * joint.frame_in_child).translation;
                (a - b).length()
            })
            .fold(0.0, f32::max)
    }

    fn body(&self, index: usize) -> &RigidBody {
        // Handles come from the assembly built with the model: every index is present.
        &self.assembly.physics.bodies[self.assembly.bodies[index]]
    }
}

/// The model's body masses, with each actuated joint's armature added to its child body
/// about the joint axis under the DC motor model (unchanged for ideal actuators).
fn body_masses(
    model: &RobotModel,
    joint_order: &[usize; NUM_JOINTS],
    motor: Option<&DcMotor>,
    trunk_mass_scale: f32,
) -> Vec<MassProperties> {
    let mut masses: Vec<MassProperties> = model.bodies.iter().map(|b| b.mass).collect();
    // The same shape, denser: mass and inertia scale together (1 leaves the bits alone).
    if let Some(root) = masses.first_mut().filter(|_| trunk_mass_scale != 1.0) {
        let (mass, inertia) = (root.mass(), root.reconstruct_inertia_matrix());
        *root = MassProperties::with_inertia_matrix(
            root.local_com,
            mass * trunk_mass_scale,
            inertia * trunk_mass_scale,
        );
    }
    if let Some(m) = motor {
        for (k, &j) in joint_order.iter().enumerate() {
            let joint = &model.joints[j];
            let axis = joint.frame_in_child.rotation * Vector::X;
            masses[joint.child] = with_armature(&masses[joint.child], axis, m.armature[k]);
        }
    }
    masses
}

fn config_joint_order(config: &RobotConfig, model: &RobotModel) -> Result<[usize; NUM_JOINTS], ConfigError> {
    let mut order = [0; NUM_JOINTS];
    for (k, name) in config.joints.iter().enumerate() {
        order[k] = model
            .joint_index(name)
            .ok_or_else(|| invalid(config, format!("joints[{k}]"), "unknown joint"))?;
    }
    Ok(order)
}

fn config_foot_bodies(config: &RobotConfig, model: &RobotModel) -> Result<[usize; NUM_LEGS], ConfigError> {
    if model.body_of_link(&config.base_link) != Some(0) {
        return Err(invalid(config, "base_link".into(), "is not the URDF's root link"));
    }
    let mut feet = [0; NUM_LEGS];
    for (leg, name) in config.foot_links.iter().enumerate() {
        let field = format!("foot_links[{leg}]");
        let body = model.body_of_link(name).ok_or_else(|| invalid(config, field.clone(), "unknown link"))?;
        if body == 0 || feet[..leg].contains(&body) {
            return Err(invalid(config, field, "must be a distinct leg body, not the base"));
        }
        feet[leg] = body;
    }
    Ok(feet)
}

fn invalid(config: &RobotConfig, field: String, problem: &str) -> ConfigError {
    crate::toml_file::FileError::Invalid { file: config.source.clone(), field, problem: problem.to_string() }
        .into()
}
