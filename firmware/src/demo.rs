//! Deterministic random networks and inputs: for tests, benchmarks, the host/MCU parity
//! digest and the demo, where no trained weights are needed. No allocation: the caller
//! provides the storage.

use crate::obs::{Observation, NUM_JOINTS};
use crate::pod::F32Pod;
use crate::policy::VictimBody;
use crate::rng::FirmwareRng;

/// ANYmal's nominal standing pose (rad): LF, RF, LH, RH x (HAA, HFE, KFE).
pub const ANYMAL_NOMINAL: [f32; NUM_JOINTS] =
    [0.03, 0.4, -0.8, -0.03, 0.4, -0.8, 0.03, -0.4, 0.8, -0.03, -0.4, 0.8];

/// Fills `body` with a random victim: each weight uniform in `+-1/sqrt(fan_in)` (PyTorch's
/// default init scale), biases likewise, normaliser mean 0 and variance drawn in [0.5, 2],
/// ANYmal's nominal pose, an action scale of 0.3 and an action std of 1 (PPO's initial std).
pub fn random_victim(body: &mut VictimBody, rng: &mut FirmwareRng) {
    fill_layer(body.net.input.as_flat_mut(), 34, rng);
    for layer in body.net.hidden.iter_mut() {
        fill_layer(layer.as_flat_mut(), 128, rng);
    }
    fill_layer(body.net.output.as_flat_mut(), 128, rng);
    body.obs_mean = [0.0; 34];
    for v in body.obs_var.iter_mut() {
        *v = 0.5 + 1.5 * rng.uniform();
    }
    body.out_offset = ANYMAL_NOMINAL;
    body.out_scale = [0.3; NUM_JOINTS];
    body.out_std = [1.0; NUM_JOINTS];
}

fn fill_layer(values: &mut [f32], fan_in: usize, rng: &mut FirmwareRng) {
    let bound = 1.0 / libm::sqrtf(fan_in as f32);
    for v in values {
        *v = bound * rng.uniform_symmetric();
    }
}

/// A plausible random observation near ANYmal standing: height ~0.5 m, nearly upright,
/// joints near the nominal pose, small velocities.
pub fn random_observation(rng: &mut FirmwareRng) -> Observation {
    let mut o = Observation { height: 0.5 + 0.05 * rng.uniform_symmetric(), ..Default::default() };
    let (tx, ty) = (0.1 * rng.uniform_symmetric(), 0.1 * rng.uniform_symmetric());
    o.up_in_body = [tx, ty, libm::sqrtf(1.0 - tx * tx - ty * ty)];
    for (q, n) in o.joint_pos.iter_mut().zip(&ANYMAL_NOMINAL) {
        *q = n + 0.2 * rng.uniform_symmetric();
    }
    for v in o.lin_vel.iter_mut().chain(o.ang_vel.iter_mut()) {
        *v = 0.5 * rng.uniform_symmetric();
    }
    for v in o.joint_vel.iter_mut() {
        *v = 2.0 * rng.uniform_symmetric();
    }
    o
}

/// The victim parity digest: `n` random observations (seeded by `seed`) through the
/// normaliser, the network, the action scaling, the input gradient (cotangent = the action)
/// and the PD law (Kp 100, Kd 1, 80 N m); returns the digest of every output bit.
/// The same call on the host and on the MCU must give the same value.
pub fn victim_digest(body: &VictimBody, seed: u64, n: u32) -> Result<u64, crate::policy::BodyError> {
    use crate::pd::PdGains;
    let policy = crate::policy::Policy::new(body)?;
    let gains = PdGains::uniform(100.0, 1.0, 80.0);
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut trace = crate::policy::VictimTrace::default();
    let mut digest = crate::digest::Digest::new();
    for _ in 0..n {
        let obs = random_observation(&mut rng);
        let s = policy.normalise(&obs);
        let a = policy.act(&s, &mut trace);
        let targets = policy.targets(&a);
        let g = policy.input_gradient(&trace, &a);
        let tau = gains.torques(&targets, &obs.joint_state());
        for part in [&s.0[..], &a.0, &targets.0, &g, &tau.0] {
            digest.f32s(part);
        }
    }
    Ok(digest.value())
}

/// Fills `body` with a random STAR mask network (weights as [`random_victim`], identity
/// input normaliser, zero output affine).
pub fn random_mask(body: &mut crate::attack::star::MaskBody, rng: &mut FirmwareRng) {
    random_net(body, 0.0, rng);
}

/// Fills `body` with a random network of any shape: weights as [`random_victim`], identity
/// input normaliser, output offset 0, scale 1 and std `out_std` (the learned attacks' heads
/// and the critic, for tests and the board's stand-in images).
pub fn random_net<const I: usize, const H: usize, const O: usize, const M: usize>(
    body: &mut crate::policy::NetBody<I, H, O, M>,
    out_std: f32,
    rng: &mut FirmwareRng,
) {
    fill_layer(body.net.input.as_flat_mut(), I, rng);
    for layer in body.net.hidden.iter_mut() {
        fill_layer(layer.as_flat_mut(), H, rng);
    }
    fill_layer(body.net.output.as_flat_mut(), H, rng);
    body.obs_mean = [0.0; I];
    body.obs_var = [1.0; I];
    body.out_offset = [0.0; O];
    body.out_scale = [1.0; O];
    body.out_std = [out_std; O];
}
