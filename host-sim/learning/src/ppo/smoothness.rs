//! SA-PPO's state-smoothness regulariser (Zhang et al. 2020): `kappa * max over s' in B(s)
//! of KL(pi(s) || pi(s'))`, added to the PPO loss.
//!
//! - **The inner max** is solved by the firmware's TPGD ([`Method::Tpgd`]): `steps` sign
//!   steps of `eps / steps` from a tiny Gaussian start on exactly this KL,
//!   `sum_j (mu_j(s') - mu_j(s))^2 / (2 sigma_j^2)` (the victim's Gaussians share their
//!   state-independent std), each iterate projected onto the budget box (per dimension, in
//!   normalised units: the defense's budget through the frozen normaliser). SA-PPO climbs
//!   with SGLD; TPGD is the same sign ascent without the Langevin noise.
//! - **Once per iteration**: the adversarial states are found for every sample under the
//!   rollout's policy, before the epochs, and held fixed through them (SA-PPO searches
//!   again at every minibatch; once per iteration costs `steps` gradient passes per sample
//!   instead of `steps x epochs`).
//! - **Its gradient** goes to the actor only, through both `mu(s)` and `mu(s')` at the
//!   fixed `s'`: `d/d theta` of `kappa / n sum_j (mu_j(s') - mu_j(s))^2 / (2 sigma_j^2)`,
//!   with `sigma` held fixed (a stop-gradient: through the std the term would only push
//!   the std up, which makes every KL smaller without making the policy smoother).
//! - Each sample's search draws from its own RNG, seeded from the run's seed and the sample
//!   index, so the result does not depend on the thread count.

use rayon::prelude::*;

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{Attack, AttackContext, Budget};
use firmware::obs::{NormObs, NUM_JOINTS, OBS_DIM};
use firmware::policy::{Policy, VictimBody, VictimTrace};
use firmware::rng::FirmwareRng;

use super::model::ActorCritic;
use plant::params::Params;

/// The regulariser's settings for one iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct Smoothness {
    /// Weight `kappa` of the regulariser in the loss.
    pub kappa: f32,
    /// The ball `B(s)`: per dimension, in normalised units.
    pub budget: Budget,
    /// TPGD steps of the inner max.
    pub steps: u32,
    /// Seed of this iteration's searches.
    pub seed: u64,
}

/// The actor as a firmware policy on normalised states (identity normaliser, the current
/// std): what the search climbs.
pub fn actor_body(model: &ActorCritic) -> Params<VictimBody> {
    let mut p = Params::<VictimBody>::zeroed();
    let b = p.get_mut();
    b.obs_var = [1.0; OBS_DIM];
    b.out_scale = [1.0; NUM_JOINTS];
    b.out_std = *model.std();
    b.net.clone_from(model.actor());
    p
}

/// The KL of the module docs between the actor's Gaussians at `s` and `s_adv` (std fixed).
pub fn kl(model: &ActorCritic, s: &[f32; OBS_DIM], s_adv: &[f32; OBS_DIM]) -> f32 {
    let (mut tr, sigma) = (VictimTrace::default(), model.std());
    let (mut mu, mut mu_adv) = ([0.0f32; NUM_JOINTS], [0.0f32; NUM_JOINTS]);
    model.actor().forward(s, &mut tr, &mut mu);
    model.actor().forward(s_adv, &mut tr, &mut mu_adv);
    (0..NUM_JOINTS).map(|j| (mu_adv[j] - mu[j]).powi(2) / (2.0 * sigma[j] * sigma[j])).sum()
}

/// `s'` for every state: TPGD on the KL under the current actor (in parallel, each sample
/// with its own RNG).
pub fn adversarial_states(
    model: &ActorCritic,
    states: &[[f32; OBS_DIM]],
    sm: &Smoothness,
) -> Vec<[f32; OBS_DIM]> {
    let body = actor_body(model);
    let Ok(policy) = Policy::new(body.get()) else {
        // A non-finite actor: no search (the update's own finiteness check reports it).
        return states.to_vec();
    };
    states
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let clean = NormObs(*s);
            let ctx = AttackContext { policy: &policy, clean: &clean, budget: &sm.budget };
            let mut rng =
                FirmwareRng::seed_from_u64(sm.seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let eta = Iterative { method: Method::Tpgd, steps: sm.steps }.perturb(&ctx, &mut rng);
            clean.perturbed(&eta).0
        })
        .collect()
}

/// Adds `scale * d KL(s, s_adv) / d actor` to `grad_actor` (std held fixed) and returns the
/// KL.
pub fn accumulate_grad(
    model: &ActorCritic,
    s: &[f32; OBS_DIM],
    s_adv: &[f32; OBS_DIM],
    scale: f32,
    grad_actor: &mut firmware::policy::VictimNet,
) -> f32 {
    let sigma = model.std();
    let (mut tr, mut tr_adv) = (VictimTrace::default(), VictimTrace::default());
    let (mut mu, mut mu_adv) = ([0.0f32; NUM_JOINTS], [0.0f32; NUM_JOINTS]);
    model.actor().forward(s, &mut tr, &mut mu);
    model.actor().forward(s_adv, &mut tr_adv, &mut mu_adv);
    let mut d = [0.0f32; NUM_JOINTS];
    let mut kl = 0.0f32;
    for j in 0..NUM_JOINTS {
        let diff = mu_adv[j] - mu[j];
        kl += diff * diff / (2.0 * sigma[j] * sigma[j]);
        d[j] = scale * diff / (sigma[j] * sigma[j]);
    }
    let mut dx = [0.0f32; OBS_DIM];
    model.actor().accumulate_grad(s_adv, &tr_adv, &d, grad_actor, &mut dx);
    d.iter_mut().for_each(|v| *v = -*v);
    model.actor().accumulate_grad(s, &tr, &d, grad_actor, &mut dx);
    kl
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ActorCritic {
        let mut m = ActorCritic::init(4, 0.6);
        m.parts_mut().std.iter_mut().enumerate().for_each(|(j, s)| *s = 0.4 + 0.03 * j as f32);
        m
    }

    #[test]
    fn regulariser_gradient_matches_finite_differences() {
        let m = model();
        let mut rng = FirmwareRng::seed_from_u64(3);
        let s: [f32; OBS_DIM] = core::array::from_fn(|_| rng.gaussian());
        let s_adv: [f32; OBS_DIM] = core::array::from_fn(|i| s[i] + 0.3 * rng.uniform_symmetric());
        let mut g = ActorCritic::zeroed();
        accumulate_grad(&m, &s, &s_adv, 1.0, g.parts_mut().actor);
        let kl64 = |m: &ActorCritic| kl(m, &s, &s_adv) as f64;
        let actor = <firmware::policy::VictimNet as firmware::pod::F32Pod>::LEN;
        let mut nonzero = 0;
        for k in [0, 7, 300, 4351, 4400, 9000, 20000, actor - 13, actor - 1] {
            let h = 1e-3f32;
            let (mut p, mut q) = (m.clone(), m.clone());
            p.flat_mut()[k] += h;
            q.flat_mut()[k] -= h;
            let fd = (kl64(&p) - kl64(&q)) / (2.0 * h as f64);
            let an = g.flat()[k] as f64;
            assert!((fd - an).abs() <= 1e-3 + 0.02 * an.abs(), "param {k}: fd {fd} vs analytic {an}");
            nonzero += usize::from(an.abs() > 1e-6);
        }
        assert!(nonzero >= 6, "too many zero gradients: {nonzero}");
        assert!(g.flat()[actor..].iter().all(|v| *v == 0.0), "the std and critic get no gradient");
    }

    #[test]
    fn the_search_raises_the_kl_over_random_points_in_the_ball_and_stays_inside() {
        let m = model();
        let mut rng = FirmwareRng::seed_from_u64(5);
        let states: Vec<[f32; OBS_DIM]> = (0..40).map(|_| core::array::from_fn(|_| rng.gaussian())).collect();
        let sm = Smoothness { kappa: 1.0, budget: Budget::normalised(0.2), steps: 10, seed: 9 };
        let adv = adversarial_states(&m, &states, &sm);
        let (mut searched, mut random) = (0.0f64, 0.0f64);
        for (s, a) in states.iter().zip(&adv) {
            assert!(s.iter().zip(a).all(|(x, y)| (x - y).abs() <= 0.2 + 1e-6));
            let r: [f32; OBS_DIM] = core::array::from_fn(|i| s[i] + 0.2 * rng.uniform_symmetric());
            searched += kl(&m, s, a) as f64;
            random += kl(&m, s, &r) as f64;
        }
        assert!(searched > 2.0 * random, "searched KL {searched} vs random {random}");
        let again = adversarial_states(&m, &states, &sm);
        assert_eq!(adv, again, "same seed, same states");
    }
}
