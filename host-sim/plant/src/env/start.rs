//! Where episode `k` starts: the nominal pose with small seeded perturbations, a pure
//! function of (robot name, seed, k). Every attack row of a table uses the same starts, so
//! rows are paired comparisons.

use firmware::digest::Digest;
use firmware::rng::FirmwareRng;

use crate::robot_config::{RobotConfig, NUM_JOINTS};
use crate::sim::InitialState;

/// Half-widths (or widths) of the uniform start perturbations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartRanges {
    /// Each joint angle offset is `U(-joint, joint)` (rad).
    pub joint: f32,
    /// The trunk starts `U(0, height)` above the configured trunk height (m).
    pub height: f32,
    /// Roll and pitch are each `U(-tilt, tilt)` (rad); yaw, velocities are 0.
    pub tilt: f32,
}

/// The ranges used by [`episode_start`]: joints +-0.05 rad, height 0..2 cm, roll and pitch
/// +-0.03 rad.
pub const START_RANGES: StartRanges = StartRanges { joint: 0.05, height: 0.02, tilt: 0.03 };

/// The start of episode `k` of a run with `seed` on `robot`.
///
/// Draws, from a [`FirmwareRng`] seeded with `seed ^ FNV-1a(robot.name) ^ (k * golden)`,
/// in this order: 12 joint offsets `U(-0.05, 0.05)` rad (joint order), the height offset
/// `U(0, 0.02)` m, roll then pitch `U(-0.03, 0.03)` rad. Yaw and all velocities are 0.
/// The sensors' noise seed is that seed xor a constant (another SplitMix64 expansion, so
/// another stream). Independent of the attack,
/// the policy and the number of threads.
pub fn episode_start(robot: &RobotConfig, seed: u64, k: u64) -> InitialState {
    let mut name = Digest::new();
    name.bytes(robot.name.as_bytes());
    let stream = seed ^ name.value() ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut rng = FirmwareRng::seed_from_u64(stream);
    let r = START_RANGES;
    let joint_offsets: [f32; NUM_JOINTS] = std::array::from_fn(|_| r.joint * rng.uniform_symmetric());
    let height_offset = r.height * rng.uniform();
    let roll = r.tilt * rng.uniform_symmetric();
    let pitch = r.tilt * rng.uniform_symmetric();
    let sensor_seed = stream ^ 0xa076_1d64_78bd_642f;
    InitialState { joint_offsets, height_offset, roll, pitch, sensor_seed, ..InitialState::default() }
}
