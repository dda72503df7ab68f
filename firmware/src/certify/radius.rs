//! The certified radius at a state: the largest budget `eps` (one unit, every dimension)
//! at which no action can move further than `delta` from the clean action, found by
//! bisection on [`deviation_bound`] (issue 33, item 2).
//!
//! The returned `eps` is one whose bound was computed and found `<= delta`, so it is
//! certified whatever the bound's shape in `eps` (and so is every smaller budget: its box is
//! inside). Bisection finds the largest such `eps` when the bound grows with `eps`, which it
//! does for IBP in exact arithmetic; the linear relaxation's adaptive slopes can in
//! principle make it non-monotone, and then the radius found is certified but may not be
//! the largest.

use super::deviation::deviation_bound;
use super::{budget, BoundMethod, Certifiable, CertifyError, CertifyWork};
use crate::attack::{BudgetSpec, BudgetUnit, MAX_EPS};
use crate::obs::Observation;

/// Most bisection steps [`certified_radius`] takes (`2^-40` of `MAX_EPS` is below `f32`'s
/// resolution of any radius of interest).
pub const MAX_BISECTIONS: u32 = 40;

/// A certified radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Radius {
    /// The certified budget (in the unit asked for): every perturbation within it keeps
    /// every action within `delta` of the clean one. 0 when even `eps = 0` is not
    /// certified (`delta` below the bounds' rounding margin), [`MAX_EPS`] when the largest
    /// budget is.
    pub eps: f32,
    /// The smallest budget tried whose bound exceeded `delta` (`None` when [`MAX_EPS`] is
    /// certified): the radius found lies in `[eps, refuted]`.
    pub refuted: Option<f32>,
    /// Bounds computed.
    pub evaluations: u32,
}

/// The certified radius at `obs` for an action deviation of at most `delta` (network output
/// units, finite and `> 0`), budgets in `unit`, by `method`, with `bisections` steps (at
/// most [`MAX_BISECTIONS`]). A bound that overflows counts as not certified; any other
/// error is returned.
pub fn certified_radius<P: Certifiable, const W: usize, const L: usize>(
    policy: &P,
    obs: &Observation,
    unit: BudgetUnit,
    delta: f32,
    method: BoundMethod,
    work: &mut CertifyWork<W, L>,
    bisections: u32,
) -> Result<Radius, CertifyError> {
    if !(delta.is_finite() && delta > 0.0) {
        return Err(CertifyError::BadDelta);
    }
    let mut evaluations = 0u32;
    let mut certified = |eps: f32, work: &mut CertifyWork<W, L>| -> Result<bool, CertifyError> {
        evaluations += 1;
        let b = budget(BudgetSpec::new(eps, unit), policy)?;
        match deviation_bound(policy, obs, &b, method, work) {
            Ok(d) => Ok(d.bound <= delta),
            Err(CertifyError::NonFiniteBound) => Ok(false),
            Err(e) => Err(e),
        }
    };
    if certified(MAX_EPS, work)? {
        return Ok(Radius { eps: MAX_EPS, refuted: None, evaluations: 1 });
    }
    if !certified(0.0, work)? {
        return Ok(Radius { eps: 0.0, refuted: Some(0.0), evaluations: 2 });
    }
    let (mut lo, mut hi) = (0.0f32, MAX_EPS);
    for _ in 0..bisections.min(MAX_BISECTIONS) {
        let mid = 0.5 * lo + 0.5 * hi;
        if !(mid > lo && mid < hi) {
            break;
        }
        if certified(mid, work)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Radius { eps: lo, refuted: Some(hi), evaluations })
}
