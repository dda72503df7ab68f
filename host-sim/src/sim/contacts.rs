//! Which bodies really touch the ground, read from rapier's contact manifolds.
//!
//! Rapier also reports predictive contacts (points up to the prediction distance, 2 cm by
//! default, before touching), so a pair being "in contact" is not enough: a point counts
//! only when its signed distance is at most [`TOUCH_DISTANCE`].

use rapier3d::prelude::*;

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
