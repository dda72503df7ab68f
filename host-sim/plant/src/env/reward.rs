//! The per-control-step reward of the paper's (raisimGymTorch `rsg_anymal`) locomotion task.

use firmware::action::Torques;

/// Weight of the effort term, per N^2 m^2.
pub const TORQUE_PENALTY: f32 = 4e-5;
/// Weight of the forward-velocity term, per m/s.
pub const VELOCITY_REWARD: f32 = 0.3;
/// Forward velocity above this earns nothing more (m/s).
pub const FORWARD_VELOCITY_CAP: f32 = 4.0;

/// `-4e-5 * sum(tau^2) + 0.3 * min(v_x, 4)`.
///
/// - `torques`: the joint torques applied in the control step's **last** physics step (N m),
///   as RaiSim's `getGeneralizedForce()` reads at the end of `Env::step` after its
///   `decimation` integrate calls;
/// - `forward_velocity`: `v_x`, the body-frame forward velocity of the base after the step
///   (m/s).
///
/// Pure: no state, the same bits for the same inputs.
pub fn reward(torques: &Torques, forward_velocity: f32) -> f32 {
    -TORQUE_PENALTY * torques.sum_sq() + VELOCITY_REWARD * forward_velocity.min(FORWARD_VELOCITY_CAP)
}
