//! Which bodies really touch the ground: read from rapier's contact manifolds, or, for the
//! bodies without a ground collider ([`GroundContacts::FeetOnly`]), from their shapes'
//! lowest points.
//!
//! Rapier also reports predictive contacts (points up to the prediction distance, 2 cm by
//! default, before touching), so a pair being "in contact" is not enough: a point counts
//! only when its signed distance is at most [`TOUCH_DISTANCE`].

use rapier3d::prelude::*;

use super::assembly::collider_shape;
use super::model::RobotModel;
use super::settings::GroundContacts;

/// Largest signed distance, m, at which a contact point counts as touching. Standing feet
/// measured 0.35 mm (ANYmal) and 1.8..2.8 mm (Aliengo) inside the ground; predictive points
/// are reported from +2 cm on.
pub const TOUCH_DISTANCE: f32 = 1e-3;

/// Calls `touching(body)` for every robot body (by model index) with a ground contact point
/// within [`TOUCH_DISTANCE`].
pub fn for_each_touching_body(
    physics: &PhysicsWorld,
    ground: ColliderHandle,
    mut touching: impl FnMut(usize),
) {
    for pair in physics.narrow_phase.contact_pairs_with(ground) {
        let other = if pair.collider1 == ground { pair.collider2 } else { pair.collider1 };
        let Some(collider) = physics.colliders.get(other) else {
            continue;
        };
        if pair_touches(pair) {
            touching(collider.user_data as usize);
        }
    }
}

fn pair_touches(pair: &ContactPair) -> bool {
    match &pair.contacts {
        PairContacts::Rigid(rigid) => {
            rigid.manifolds.iter().flat_map(|m| m.points.iter()).any(|p| p.dist <= TOUCH_DISTANCE)
        }
        PairContacts::Soft { .. } => false,
    }
}

/// The shapes of the bodies that have no ground collider, each with its body (model index)
/// and its pose in the body frame: none under [`GroundContacts::AllBodies`].
pub struct UncollidedShapes(Vec<(usize, SharedShape, Pose)>);

impl UncollidedShapes {
    /// The shapes of every body that `contacts` gives no ground collider.
    pub fn new(model: &RobotModel, feet: &[usize], contacts: GroundContacts) -> Self {
        let uncollided = model.bodies.iter().enumerate().filter(|(i, _)| !contacts.collides(*i, feet));
        Self(
            uncollided
                .flat_map(|(index, body)| {
                    body.shapes.iter().map(move |s| {
                        let (shape, pose) = collider_shape(s);
                        (index, shape, pose)
                    })
                })
                .collect(),
        )
    }

    /// Whether any shape's lowest point is within [`TOUCH_DISTANCE`] of the ground (z = 0),
    /// with body `i` at `pose_of(i)`: the signed distance rapier's half-space contact
    /// reports for a convex shape.
    pub fn any_touching(&self, pose_of: impl Fn(usize) -> Pose) -> bool {
        self.0.iter().any(|(body, shape, pose)| {
            let world = pose_of(*body) * *pose;
            shape.as_support_map().is_some_and(|m| m.support_point(&world, -Vector::Z).z <= TOUCH_DISTANCE)
        })
    }
}
