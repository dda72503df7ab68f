//! Certified action bounds: for an observation and a per-dimension budget, guaranteed lower
//! and upper bounds of every action and every joint target any perturbation within the
//! budget can produce, for the shipped victims ([`Policy`]) and imported policies
//! ([`ImportedControl`]), allocation-free and panic-free.
//!
//! Methods ([`BoundMethod`]): interval bound propagation (IBP) and a CROWN-style
//! backward linear relaxation ([`propagate`] describes both, [`relax`] the activation
//! lines and why each is sound), over ReLU, LeakyReLU, ELU and tanh layers. On top of the
//! bounds: [`deviation`], the certified bound on the largest action deviation beside what
//! the firmware's PGD reaches, and [`radius`], the certified radius by bisection.
//!
//! # Contract
//!
//! Given an observation `obs` (raw sensor units) and a [`Budget`] (per dimension, in the
//! policy's normalised units, as every attack applies it; [`budget`] resolves a stated
//! [`BudgetSpec`] in either unit through the policy's own normaliser), let `s` be the
//! policy's normalisation of `obs` and `B` the set of perturbed inputs `s + delta`,
//! `|delta_i| <= eps_i`, computed as the controller computes them. Then for every point of
//! `B`, [`certify`]'s bounds contain:
//!
//! - the mean action the firmware's own `f32` forward pass computes there
//!   ([`ControlPolicy::act`], what the controller applies when its exploration offset is
//!   zero), and the same network's value in exact real arithmetic;
//! - the joint targets the firmware maps that action to ([`ControlPolicy::targets`]).
//!
//! This holds under the assumptions of [`margin`]: IEEE-754 binary32 with round-to-nearest,
//! and `libm`'s `tanhf`, `expf`, `expm1f` within 8 ulp. Directed rounding is not available,
//! so the guarantee is by margins: each layer's bounds are widened outward by an a-priori
//! bound on the rounding errors, relative to the magnitudes summed plus an absolute floor
//! ([`margin`], [`propagate`]). The network input box itself needs no margin: the
//! controller's input pipeline (`s + delta`; for an imported policy, its sensor scaling,
//! layout and normaliser) is a monotone `f32` function of each perturbed value, and
//! rounding to nearest is monotone, so evaluating that same pipeline at the budget's ends
//! bounds it exactly.
//!
//! **Targets.** Each target is a function of its own action only, `offset + scale * a`
//! (no clamp: torques are clamped later, in [`crate::pd`]), monotone in `a` for either sign
//! of `scale`; the bounds are the firmware's mapping of the action bounds' two ends, ordered
//! and widened by the rounding of the mapping. A clamp would be monotone too and keep this
//! argument.
//!
//! **Not covered.** The exploration offset PPO's rollouts add (zero in evaluation, PIL and on
//! the MCU); the Gaussian action noise of a stochastic evaluation; perturbations of what a
//! layout reads that is not sensed (a policy's own last action, its command), which no
//! attack can touch either.
//!
//! **Errors, never panics.** A NaN or infinite observation or budget value, a negative
//! budget, a network wider or deeper than the scratch, or a bound that overflows `f32` is a
//! [`CertifyError`].
//!
//! ```
//! use firmware::attack::{BudgetSpec, BudgetUnit};
//! use firmware::certify::{budget, certify, BoundMethod, VictimCertifyWork};
//! use firmware::demo::{random_observation, random_victim};
//! use firmware::pod::F32Pod;
//! use firmware::policy::{ControlPolicy, Policy, VictimBody, VictimTrace};
//! use firmware::rng::FirmwareRng;
//!
//! let mut storage = vec![0.0f32; VictimBody::LEN];
//! let body = VictimBody::from_flat_mut(&mut storage).unwrap();
//! random_victim(body, &mut FirmwareRng::seed_from_u64(1));
//! let policy = Policy::new(body).unwrap();
//! let obs = random_observation(&mut FirmwareRng::seed_from_u64(2));
//! let b = budget(BudgetSpec::new(0.05, BudgetUnit::Normalised), &policy).unwrap();
//! let mut work = Box::new(VictimCertifyWork::new());
//! let bounds = certify(&policy, &obs, &b, BoundMethod::Crown, &mut work).unwrap();
//! let clean = policy.act(&policy.normalise(&obs), &mut VictimTrace::default());
//! assert!(bounds.contains_action(&clean));
//! assert!(bounds.contains_targets(&policy.targets(&clean)));
//! ```

pub mod deviation;
pub mod margin;
pub mod propagate;
pub mod radius;
pub mod relax;
pub mod work;

pub use self::work::{CertifyWork, ShapedCertifyWork, VictimCertifyWork};

use crate::action::{Action, JointTargets};
use crate::attack::{Budget, BudgetSpec, MAX_EPS};
use crate::imported::ImportedControl;
use crate::obs::{NormObs, Observation, NUM_JOINTS, OBS_DIM};
use crate::pod::F32Pod;
use crate::policy::{victim_shape, ControlPolicy, Policy};
use crate::shaped::{ShapeError, ShapedMlp, MAX_WIDTH};

/// How the bounds are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundMethod {
    /// Interval bound propagation: one interval pass, the cheapest and loosest.
    Ibp,
    /// Interval bounds for the hidden layers, the backward linear relaxation for the outputs
    /// (CROWN-IBP's bound).
    CrownIbp,
    /// The backward linear relaxation for every layer after the first (CROWN).
    Crown,
}

impl BoundMethod {
    /// Every method, loosest first.
    pub const ALL: [BoundMethod; 3] = [BoundMethod::Ibp, BoundMethod::CrownIbp, BoundMethod::Crown];

    /// The name reports use: `ibp`, `crown-ibp`, `crown`.
    pub const fn name(self) -> &'static str {
        match self {
            BoundMethod::Ibp => "ibp",
            BoundMethod::CrownIbp => "crown-ibp",
            BoundMethod::Crown => "crown",
        }
    }
}

/// Why no bound was computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CertifyError {
    /// Observation value `i` is NaN or infinite (or normalises to one).
    NonFiniteObservation(usize),
    /// The budget of dimension `i` is NaN, infinite or negative.
    BadBudget(usize),
    /// A stated budget is not a finite number in `[0, MAX_EPS]`.
    BadEps,
    /// The policy's network or its input buffers are invalid.
    Network(ShapeError),
    /// The network is wider or deeper than the scratch, or has no layers.
    WorkspaceTooSmall,
    /// A bound overflowed `f32` (an input or budget too large for the network).
    NonFiniteBound,
    /// A deviation for the certified radius that is not a finite number `> 0`.
    BadDelta,
}

impl core::fmt::Display for CertifyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFiniteObservation(i) => write!(f, "observation value {i} is not finite"),
            Self::BadBudget(i) => write!(f, "the budget of dimension {i} is not a finite number >= 0"),
            Self::BadEps => write!(f, "the budget is not a finite number in [0, {MAX_EPS}]"),
            Self::Network(e) => write!(f, "network: {e:?}"),
            Self::WorkspaceTooSmall => f.write_str("the network does not fit the certifier's scratch"),
            Self::NonFiniteBound => f.write_str("a bound overflowed f32"),
            Self::BadDelta => f.write_str("the action deviation is not a finite number > 0"),
        }
    }
}

impl core::error::Error for CertifyError {}

/// Guaranteed bounds of the mean action and the joint targets over a budget box (see the
/// module's contract).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CertifiedBounds {
    /// Lower bound of each action (network output units).
    pub action_lo: Action,
    /// Upper bound of each action (network output units).
    pub action_hi: Action,
    /// Lower bound of each joint target (rad).
    pub targets_lo: JointTargets,
    /// Upper bound of each joint target (rad).
    pub targets_hi: JointTargets,
    /// The method that computed them.
    pub method: BoundMethod,
    /// Of the 24 output bounds, how many the interval bound gave tighter than the linear
    /// relaxation (kept, by intersection); 0 for [`BoundMethod::Ibp`].
    pub ibp_tighter: u32,
}

fn within(lo: &[f32; NUM_JOINTS], hi: &[f32; NUM_JOINTS], v: &[f32; NUM_JOINTS]) -> bool {
    v.iter().zip(lo).zip(hi).all(|((x, l), h)| *l <= *x && *x <= *h)
}

impl CertifiedBounds {
    /// Whether every value of `a` is within the action bounds.
    pub fn contains_action(&self, a: &Action) -> bool {
        within(&self.action_lo.0, &self.action_hi.0, &a.0)
    }

    /// Whether every value of `t` is within the target bounds.
    pub fn contains_targets(&self, t: &JointTargets) -> bool {
        within(&self.targets_lo.0, &self.targets_hi.0, &t.0)
    }

    /// The largest `|a_j - from_j|` over the joints that any action within the bounds can
    /// have (network output units): the certified bound on the action deviation from
    /// `from` (the clean action).
    pub fn max_deviation(&self, from: &Action) -> f32 {
        let mut worst = 0.0f32;
        for ((f, l), h) in from.0.iter().zip(&self.action_lo.0).zip(&self.action_hi.0) {
            worst = worst.max(margin::up(*h - *f, 0.0)).max(margin::up(*f - *l, 0.0));
        }
        worst
    }

    /// The sum over the joints of the action bounds' widths (network output units).
    pub fn action_width(&self) -> f32 {
        self.action_hi.0.iter().zip(&self.action_lo.0).map(|(h, l)| *h - *l).sum()
    }
}

/// A policy whose network the certifier can bound: the shipped victims and imported
/// policies.
pub trait Certifiable: ControlPolicy {
    /// The network the policy runs, as a [`ShapedMlp`] over its own parameters.
    fn network(&self) -> Result<ShapedMlp<'_>, ShapeError>;

    /// The network input box (the network's input width, in `lo` and `hi`) over the
    /// perturbed normalised observations `clean + delta`, `|delta_i| <= eps_i`, as the
    /// controller feeds them to the network (see the module's contract).
    fn input_box(
        &self,
        clean: &NormObs,
        eps: &[f32; OBS_DIM],
        lo: &mut [f32],
        hi: &mut [f32],
    ) -> Result<(), ShapeError>;
}

/// `clean - eps` and `clean + eps`, value by value (the controller's `clean + delta`).
fn budget_ends(clean: &NormObs, eps: &[f32; OBS_DIM]) -> (NormObs, NormObs) {
    let (mut lo, mut hi) = (*clean, *clean);
    for ((l, h), e) in lo.0.iter_mut().zip(hi.0.iter_mut()).zip(eps) {
        *l -= *e;
        *h += *e;
    }
    (lo, hi)
}

impl Certifiable for Policy<'_> {
    fn network(&self) -> Result<ShapedMlp<'_>, ShapeError> {
        ShapedMlp::new(victim_shape(), self.body().net.as_flat())
    }

    fn input_box(
        &self,
        clean: &NormObs,
        eps: &[f32; OBS_DIM],
        lo: &mut [f32],
        hi: &mut [f32],
    ) -> Result<(), ShapeError> {
        if lo.len() != OBS_DIM || hi.len() != OBS_DIM {
            return Err(ShapeError::BufferLen);
        }
        let (l, h) = budget_ends(clean, eps);
        lo.copy_from_slice(&l.0);
        hi.copy_from_slice(&h.0);
        Ok(())
    }
}

impl Certifiable for ImportedControl<'_> {
    fn network(&self) -> Result<ShapedMlp<'_>, ShapeError> {
        Ok(*self.policy().network())
    }

    /// Each network input reads at most one sensed value, through `s * obs_std`, the
    /// layout's `scale * (value - offset)` and the normaliser: monotone in it (either
    /// direction), so the two ends of the budget give each input's two ends.
    fn input_box(
        &self,
        clean: &NormObs,
        eps: &[f32; OBS_DIM],
        lo: &mut [f32],
        hi: &mut [f32],
    ) -> Result<(), ShapeError> {
        let (l, h) = budget_ends(clean, eps);
        let policy = self.policy();
        policy.input(&self.observation(&l), self.last_action(), lo)?;
        policy.input(&self.observation(&h), self.last_action(), hi)?;
        for (a, b) in lo.iter_mut().zip(hi.iter_mut()) {
            if *a > *b {
                core::mem::swap(a, b);
            }
        }
        Ok(())
    }
}

/// A stated budget (either unit) as the per-dimension budget against `policy`, through the
/// attacks' own conversion ([`BudgetSpec::resolve`]); a scalar that is not a finite number
/// in `[0, MAX_EPS]` is [`CertifyError::BadEps`] (where the attacks' conversion would take
/// it as 0).
pub fn budget(spec: BudgetSpec, policy: &impl ControlPolicy) -> Result<Budget, CertifyError> {
    if !(spec.eps.is_finite() && (0.0..=MAX_EPS).contains(&spec.eps)) {
        return Err(CertifyError::BadEps);
    }
    Ok(spec.resolve(policy))
}

/// Guaranteed bounds of `policy`'s mean action and joint targets at `obs` (raw units) under
/// any perturbation within `budget` (the module's contract), by `method`, in `work`.
pub fn certify<P: Certifiable, const W: usize, const L: usize>(
    policy: &P,
    obs: &Observation,
    budget: &Budget,
    method: BoundMethod,
    work: &mut CertifyWork<W, L>,
) -> Result<CertifiedBounds, CertifyError> {
    if let Some(i) = obs.as_array().iter().position(|v| !v.is_finite()) {
        return Err(CertifyError::NonFiniteObservation(i));
    }
    if let Some(i) = budget.eps.iter().position(|e| !(e.is_finite() && *e >= 0.0)) {
        return Err(CertifyError::BadBudget(i));
    }
    let clean = policy.normalise(obs);
    if let Some(i) = clean.0.iter().position(|v| !v.is_finite()) {
        return Err(CertifyError::NonFiniteObservation(i));
    }
    let net = policy.network().map_err(CertifyError::Network)?;
    let n = net.shape().inputs();
    if n > W || n > MAX_WIDTH {
        return Err(CertifyError::WorkspaceTooSmall);
    }
    let state = &mut work.state;
    policy
        .input_box(&clean, &budget.eps, &mut state.input_lo[..n], &mut state.input_hi[..n])
        .map_err(CertifyError::Network)?;
    let box_finite = state.input_lo[..n].iter().chain(&state.input_hi[..n]).all(|v| v.is_finite());
    if !box_finite {
        return Err(CertifyError::NonFiniteBound);
    }
    if net.shape().outputs() != NUM_JOINTS {
        return Err(CertifyError::Network(ShapeError::BufferLen));
    }
    let (mut lo, mut hi) = ([0.0f32; NUM_JOINTS], [0.0f32; NUM_JOINTS]);
    let ibp_tighter = propagate::propagate(&net, method, work, &mut lo, &mut hi)?;
    let (ta, tb) = (policy.targets(&Action(lo)), policy.targets(&Action(hi)));
    let (mut t_lo, mut t_hi) = ([0.0f32; NUM_JOINTS], [0.0f32; NUM_JOINTS]);
    for j in 0..NUM_JOINTS {
        let (a, b) = (ta.0[j], tb.0[j]);
        t_lo[j] = margin::down(a.min(b), 0.0);
        t_hi[j] = margin::up(a.max(b), 0.0);
    }
    if !t_lo.iter().chain(&t_hi).all(|v| v.is_finite()) {
        return Err(CertifyError::NonFiniteBound);
    }
    Ok(CertifiedBounds {
        action_lo: Action(lo),
        action_hi: Action(hi),
        targets_lo: JointTargets(t_lo),
        targets_hi: JointTargets(t_hi),
        method,
        ibp_tighter,
    })
}
