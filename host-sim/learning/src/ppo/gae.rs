//! Generalised advantage estimation (raisimGymTorch `storage.py`), rollouts stored
//! time-major: sample `t * envs + e` is env `e` at control step `t` (10 ms).

use super::error::{check_len, PpoError};

/// GAE parameters (both dimensionless, per control step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaeParams {
    /// Discount per control step.
    pub gamma: f32,
    /// GAE lambda.
    pub lambda: f32,
}

/// A rollout's samples as GAE reads them (time-major, `t * envs + e`).
#[derive(Clone, Copy, Debug)]
pub struct GaeInput<'a> {
    /// Number of envs.
    pub envs: usize,
    /// Rewards per sample.
    pub rewards: &'a [f32],
    /// Critic values per sample.
    pub values: &'a [f32],
    /// The sample's step ended the episode.
    pub dones: &'a [bool],
    /// Critic values after the last step, one per env.
    pub last_values: &'a [f32],
}

/// Advantages and returns (`A + V`) of a rollout of `rewards.len() / envs` steps.
///
/// Backwards in time with `nt = 1 - done_t`: `delta = r_t + nt gamma V_{t+1} - V_t`,
/// `A_t = delta + nt gamma lambda A_{t+1}`; `V_T` is `last_values` (the critic at the
/// observation after the last step). Writes `advantages` and `returns` (same length).
pub fn gae(
    p: GaeParams,
    x: &GaeInput<'_>,
    advantages: &mut [f32],
    returns: &mut [f32],
) -> Result<(), PpoError> {
    let (envs, n) = (x.envs, x.rewards.len());
    if envs == 0 || !n.is_multiple_of(envs) {
        return Err(PpoError::Config(format!("{n} samples do not split into {envs} envs")));
    }
    check_len("gae values", n, x.values.len())?;
    check_len("gae dones", n, x.dones.len())?;
    check_len("gae last values", envs, x.last_values.len())?;
    check_len("gae advantages", n, advantages.len())?;
    check_len("gae returns", n, returns.len())?;
    let steps = n / envs;
    for (e, last) in x.last_values.iter().enumerate() {
        let mut next_adv = 0.0f32;
        let mut next_value = *last;
        for t in (0..steps).rev() {
            let i = t * envs + e;
            let nt = if x.dones[i] { 0.0 } else { 1.0 };
            let delta = x.rewards[i] + nt * p.gamma * next_value - x.values[i];
            let adv = delta + nt * p.gamma * p.lambda * next_adv;
            advantages[i] = adv;
            returns[i] = adv + x.values[i];
            next_adv = adv;
            next_value = x.values[i];
        }
    }
    Ok(())
}

/// Normalises advantages in place to mean 0 and (unbiased, as `torch.std`) std 1:
/// `(A - mean) / (std + 1e-8)`; sums in f64, in index order.
/// What every trainer's update learns from: GAE over the iteration's samples, then the
/// advantages normalised; returns `(normalised advantages, returns)`.
pub fn targets(p: GaeParams, x: &GaeInput<'_>) -> Result<(Vec<f32>, Vec<f32>), PpoError> {
    let n = x.rewards.len();
    let (mut adv, mut ret) = (vec![0.0f32; n], vec![0.0f32; n]);
    gae(p, x, &mut adv, &mut ret)?;
    normalise_advantages(&mut adv);
    Ok((adv, ret))
}

pub fn normalise_advantages(adv: &mut [f32]) {
    let n = adv.len();
    if n < 2 {
        return;
    }
    let mean = adv.iter().map(|a| *a as f64).sum::<f64>() / n as f64;
    let var = adv.iter().map(|a| (*a as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    for a in adv.iter_mut() {
        *a = ((*a as f64 - mean) / (std + 1e-8)) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: GaeParams = GaeParams { gamma: 0.9, lambda: 0.5 };

    #[test]
    fn one_env_by_hand() {
        // r = [1, 2], V = [0.5, 1.0], V_2 = 2.0, no done.
        // delta_1 = 2 + 0.9*2 - 1 = 2.8; A_1 = 2.8
        // delta_0 = 1 + 0.9*1 - 0.5 = 1.4; A_0 = 1.4 + 0.45*2.8 = 2.66
        let (mut a, mut r) = ([0.0; 2], [0.0; 2]);
        let x = GaeInput {
            envs: 1,
            rewards: &[1.0, 2.0],
            values: &[0.5, 1.0],
            dones: &[false, false],
            last_values: &[2.0],
        };
        gae(P, &x, &mut a, &mut r).unwrap();
        assert!((a[1] - 2.8).abs() < 1e-6 && (a[0] - 2.66).abs() < 1e-6, "{a:?}");
        assert!((r[0] - 3.16).abs() < 1e-6 && (r[1] - 3.8).abs() < 1e-6, "{r:?}");
    }

    #[test]
    fn done_cuts_the_bootstrap_and_envs_are_independent() {
        // Two envs, time-major: [t0e0, t0e1, t1e0, t1e1]. Env 0 falls at t0.
        // env 0: A_1 = 2 + 0.9*10 - 1 = 10; A_0 = 1 - 0.5 = 0.5 (done: no bootstrap).
        // env 1: r = 0, V = 0, V_2 = 1: A_1 = 0.9, A_0 = 0 + 0.45 * 0.9 = 0.405.
        let rew = [1.0, 0.0, 2.0, 0.0];
        let val = [0.5, 0.0, 1.0, 0.0];
        let done = [true, false, false, false];
        let (mut a, mut r) = ([0.0; 4], [0.0; 4]);
        let x = GaeInput { envs: 2, rewards: &rew, values: &val, dones: &done, last_values: &[10.0, 1.0] };
        gae(P, &x, &mut a, &mut r).unwrap();
        let want = [0.5, 0.405, 10.0, 0.9];
        for (x, w) in a.iter().zip(want) {
            assert!((x - w).abs() < 1e-5, "{a:?}");
        }
    }

    #[test]
    fn bad_lengths_are_errors() {
        let (mut a, mut r) = ([0.0; 3], [0.0; 3]);
        let x = GaeInput {
            envs: 2,
            rewards: &[0.0; 3],
            values: &[0.0; 3],
            dones: &[false; 3],
            last_values: &[0.0; 2],
        };
        assert!(gae(P, &x, &mut a, &mut r).is_err());
        let (mut a, mut r) = ([0.0; 2], [0.0; 2]);
        let x = GaeInput {
            envs: 1,
            rewards: &[0.0; 2],
            values: &[0.0; 1],
            dones: &[false; 2],
            last_values: &[0.0],
        };
        assert!(gae(P, &x, &mut a, &mut r).is_err());
    }

    #[test]
    fn normalisation_uses_unbiased_std() {
        // [1, 2, 3]: mean 2, unbiased std 1 -> [-1, 0, 1].
        let mut a = [1.0, 2.0, 3.0];
        normalise_advantages(&mut a);
        for (x, w) in a.iter().zip([-1.0, 0.0, 1.0]) {
            assert!((x - w).abs() < 1e-6);
        }
    }
}
