//! The largest action deviation a budget allows: the certified bound
//! ([`deviation_bound`]) and what the firmware's own PGD reaches ([`reached_deviation`]),
//! the two sides of `host-sim certify`'s per-step figure (issue 33, item 2).
//!
//! The deviation of a perturbed action `a'` from the clean action `a` (both the firmware's
//! mean action, network output units) is `max_j |a'_j - a_j|`.

use super::{certify, BoundMethod, Certifiable, CertifiedBounds, CertifyError, CertifyWork};
use crate::action::Action;
use crate::attack::iterative::{Iterative, Method};
use crate::attack::{Attack, AttackContext, Budget};
use crate::obs::{Observation, Perturbation};
use crate::policy::ControlPolicy;
use crate::rng::FirmwareRng;

/// A certified bound on the action deviation at one state and budget.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviationBound {
    /// The clean action (the firmware's, at the unperturbed observation).
    pub clean: Action,
    /// The bounds it comes from.
    pub bounds: CertifiedBounds,
    /// No perturbation within the budget moves any action further from `clean` than this
    /// (network output units).
    pub bound: f32,
}

/// `max_j |b_j - a_j|` (network output units).
pub fn deviation(a: &Action, b: &Action) -> f32 {
    a.0.iter().zip(&b.0).fold(0.0f32, |m, (x, y)| m.max(libm::fabsf(*y - *x)))
}

/// The certified bound on the action deviation at `obs` under `budget`, by `method`.
pub fn deviation_bound<P: Certifiable, const W: usize, const L: usize>(
    policy: &P,
    obs: &Observation,
    budget: &Budget,
    method: BoundMethod,
    work: &mut CertifyWork<W, L>,
) -> Result<DeviationBound, CertifyError> {
    let bounds = certify(policy, obs, budget, method, work)?;
    let clean = policy.act(&policy.normalise(obs), &mut P::Trace::default());
    Ok(DeviationBound { clean, bounds, bound: bounds.max_deviation(&clean) })
}

/// The largest action deviation the firmware's PGD (`steps` steps, the tables' attack:
/// squared action error, uniform random start) reaches at `obs` under `budget`, over
/// `restarts` random starts (at least one). An empirical lower bound of the true largest
/// deviation, which [`deviation_bound`] must never be below.
pub fn reached_deviation<P: ControlPolicy>(
    policy: &P,
    obs: &Observation,
    budget: &Budget,
    steps: u32,
    restarts: u32,
    rng: &mut FirmwareRng,
) -> f32 {
    let clean = policy.normalise(obs);
    let base = policy.act(&clean, &mut P::Trace::default());
    let mut pgd = Iterative { method: Method::Pgd, steps: steps.max(1) };
    let mut worst = 0.0f32;
    for _ in 0..restarts.max(1) {
        let ctx = AttackContext { policy, clean: &clean, budget };
        let delta: Perturbation = pgd.perturb(&ctx, rng);
        let a = policy.act(&clean.perturbed(&delta), &mut P::Trace::default());
        worst = worst.max(deviation(&base, &a));
    }
    worst
}
