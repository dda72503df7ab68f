//! Builds the rapier sets for one robot on flat ground from a [`RobotModel`].

use rapier3d::prelude::*;

use super::model::{RobotModel, ShapeModel};
use super::settings::PhysicsSettings;
use super::urdf::Geometry;

/// Gravity, m/s^2, along world -z (z is up, as in the URDFs).
pub const GRAVITY: f32 = 9.81;

/// Robot colliders touch only the ground (no self-collision); the ground touches the robot.
const ROBOT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;

/// The rapier state of one world, and the handles into it.
pub struct Assembly {
    /// Bodies, colliders, joints, pipeline.
    pub physics: PhysicsWorld,
    /// Rapier body of each model body, same index.
    pub bodies: Vec<RigidBodyHandle>,
    /// The ground: the half-space z <= 0, unbounded.
    pub ground: ColliderHandle,
}

impl Assembly {
    /// A fresh world: every body at the origin at rest (the caller places them), with the
    /// mass properties `masses` (one per model body: the model's, plus any armature), ground
    /// friction `friction` (also on every robot collider), restitution 0.
    /// `feet`: the model indices of the foot bodies (see
    /// [`GroundContacts::collides`](super::settings::GroundContacts::collides)).
    pub fn new(
        model: &RobotModel,
        masses: &[MassProperties],
        settings: &PhysicsSettings,
        friction: f32,
        feet: &[usize],
    ) -> Self {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -GRAVITY);
        physics.integration_parameters = settings.integration_parameters();
        // No incremental BVH optimisation: with 17-18 colliders the tree's quality does not
        // matter, and rebuilding sub-trees every step cost 4.3% of a step's instructions
        // (callgrind; the same bits: both check gates' golden digests hold). PHYSICS.md.
        physics.broad_phase = BroadPhaseBvh::with_optimization_strategy(BvhOptimizationStrategy::None);
        let collides = |body: usize| settings.ground_contacts.collides(body, feet);
        let bodies = insert_bodies(&mut physics, model, masses, friction, settings.fixed_base, collides);
        insert_joints(&mut physics, model, &bodies);
        let ground = insert_ground(&mut physics, friction);
        Self { physics, bodies, ground }
    }
}

fn insert_bodies(
    physics: &mut PhysicsWorld,
    model: &RobotModel,
    masses: &[MassProperties],
    friction: f32,
    fixed_base: bool,
    collides: impl Fn(usize) -> bool,
) -> Vec<RigidBodyHandle> {
    let mut handles = Vec::with_capacity(model.bodies.len());
    for (index, (body, mass)) in model.bodies.iter().zip(masses).enumerate() {
        let kind = if index == 0 && fixed_base { RigidBodyType::Fixed } else { RigidBodyType::Dynamic };
        let rb = RigidBodyBuilder::new(kind)
            .additional_mass_properties(*mass)
            .can_sleep(false)
            .user_data(index as u128)
            .build();
        let handle = physics.bodies.insert(rb);
        // A body without ground contacts gets no collider at all: a collider that collides
        // with nothing would still cost its broad-phase upkeep.
        for shape in body.shapes.iter().filter(|_| collides(index)) {
            let collider = robot_collider(shape, friction, index);
            physics.colliders.insert_with_parent(collider, handle, &mut physics.bodies);
        }
        handles.push(handle);
    }
    handles
}

/// A model shape as a rapier shape and its pose in the body frame.
pub fn collider_shape(shape: &ShapeModel) -> (SharedShape, Pose) {
    match shape.geometry {
        Geometry::Box { size } => {
            (SharedShape::cuboid(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0), shape.pose)
        }
        // Rapier's cylinder runs along its local y; the URDF's along z.
        Geometry::Cylinder { radius, length } => (
            SharedShape::cylinder(length / 2.0, radius),
            shape.pose * Pose::rotation(Vector::X * std::f32::consts::FRAC_PI_2),
        ),
        Geometry::Sphere { radius } => (SharedShape::ball(radius), shape.pose),
    }
}

/// A massless collider (the body's mass comes from the URDF inertials) tagged with its body.
fn robot_collider(shape: &ShapeModel, friction: f32, body: usize) -> Collider {
    let (shared, pose) = collider_shape(shape);
    ColliderBuilder::new(shared)
        .position(pose)
        .density(0.0)
        .friction(friction)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(ROBOT_GROUP, GROUND_GROUP, InteractionTestMode::And))
        .user_data(body as u128)
        .build()
}

fn insert_joints(physics: &mut PhysicsWorld, model: &RobotModel, bodies: &[RigidBodyHandle]) {
    for j in &model.joints {
        let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(j.frame_in_parent)
            .local_frame2(j.frame_in_child)
            .contacts_enabled(false);
        // Rapier measures the angle in (-pi, pi]: a range reaching past that never binds.
        if let Some([lo, hi]) = j.limits.filter(|[lo, hi]| *lo > -PI_LIMIT && *hi < PI_LIMIT) {
            builder = builder.limits(JointAxis::AngX, [lo, hi]);
        }
        physics.impulse_joints.insert(bodies[j.parent], bodies[j.child], builder.build(), true);
    }
}

const PI_LIMIT: f32 = std::f32::consts::PI;

fn insert_ground(physics: &mut PhysicsWorld, friction: f32) -> ColliderHandle {
    let ground = ColliderBuilder::new(SharedShape::halfspace(Vector::Z))
        .friction(friction)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(GROUND_GROUP, ROBOT_GROUP, InteractionTestMode::And))
        .user_data(u128::MAX)
        .build();
    physics.colliders.insert(ground)
}
