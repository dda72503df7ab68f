//! The attack objective and its gradient with respect to the (normalised) observation.
//!
//! `J(s', a) = || mu(s') - a ||^2` with `a = mu(s)` the clean deterministic action: the
//! Gaussian negative log-likelihood of the clean action under a fixed std, up to scale. Its
//! gradient is zero at `s' = s`, so every gradient attack starts from a small offset.
//! Two variants share the code: per-dimension weights `w_j` (TPGD's KL between the victim's
//! Gaussians, `w_j = 1 / (2 sigma_j^2)`), and an additive action noise `xi` (EOT-PGD).

use crate::action::Action;
use crate::obs::{NormObs, NUM_JOINTS, OBS_DIM};
use crate::policy::ControlPolicy;

/// How the action difference is weighed and perturbed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// Per-joint weight `w_j` of `(mu_j(s') + xi_j - a_j)^2`.
    pub weights: [f32; NUM_JOINTS],
    /// Additive action noise `xi` (network output units).
    pub noise: [f32; NUM_JOINTS],
}

impl Objective {
    /// `J = ||mu(s') - a||^2`.
    pub const SQUARED_ERROR: Self = Self { weights: [1.0; NUM_JOINTS], noise: [0.0; NUM_JOINTS] };

    /// The KL divergence `KL(N(a, sigma^2) || N(mu(s'), sigma^2))` for a state-independent
    /// std: `sum_j (mu_j - a_j)^2 / (2 sigma_j^2)`. A zero std counts as 1.
    pub fn gaussian_kl(std: &[f32; NUM_JOINTS]) -> Self {
        let mut weights = [1.0f32; NUM_JOINTS];
        for (w, s) in weights.iter_mut().zip(std) {
            if *s > 0.0 {
                *w = 1.0 / (2.0 * s * s);
            }
        }
        Self { weights, noise: [0.0; NUM_JOINTS] }
    }

    /// MAD's objective (SA-PPO's `action` attack): `sum_j ((mu_j - a_j) / sigma~_j)^2` with
    /// `sigma~ = sigma / mean(sigma)`, i.e. `w_j = (mean sigma / sigma_j)^2`. A zero std (or
    /// a zero mean std) counts as weight 1.
    pub fn relative_std(std: &[f32; NUM_JOINTS]) -> Self {
        let mean = std.iter().sum::<f32>() / NUM_JOINTS as f32;
        let mut weights = [1.0f32; NUM_JOINTS];
        for (w, s) in weights.iter_mut().zip(std) {
            if *s > 0.0 && mean > 0.0 {
                let r = mean / s;
                *w = r * r;
            }
        }
        Self { weights, noise: [0.0; NUM_JOINTS] }
    }

    /// The objective's value at action `mu` (the perturbed action) against `clean`.
    pub fn value(&self, mu: &Action, clean: &Action) -> f32 {
        let mut j = 0.0f32;
        for k in 0..NUM_JOINTS {
            let d = mu.0[k] + self.noise[k] - clean.0[k];
            j += self.weights[k] * d * d;
        }
        j
    }

    /// `dJ/dmu` at `mu`.
    fn cotangent(&self, mu: &Action, clean: &Action) -> Action {
        let mut g = Action::default();
        for k in 0..NUM_JOINTS {
            g.0[k] = 2.0 * self.weights[k] * (mu.0[k] + self.noise[k] - clean.0[k]);
        }
        g
    }
}

/// One forward + gradient evaluation: `(J(point), dJ/ds at point)`.
pub fn gradient<P: ControlPolicy>(
    policy: &P,
    point: &NormObs,
    clean: &Action,
    objective: &Objective,
    trace: &mut P::Trace,
) -> (f32, [f32; OBS_DIM]) {
    let mu = policy.act(point, trace);
    let g = policy.input_gradient(trace, &objective.cotangent(&mu, clean));
    (objective.value(&mu, clean), g)
}

/// The value of the plain objective `||mu(point) - clean||^2` (one forward pass).
pub fn value<P: ControlPolicy>(policy: &P, point: &NormObs, clean: &Action, trace: &mut P::Trace) -> f32 {
    Objective::SQUARED_ERROR.value(&policy.act(point, trace), clean)
}

/// `sign(x)` with `sign(0) = 0` (as `torch.sign`); NaN gives 0.
pub fn sign(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
