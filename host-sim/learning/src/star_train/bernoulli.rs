//! The mask distribution `nu(M | s) = prod_i Bernoulli(M_i; sigmoid(z_i / T))` on the host:
//! log-probability and entropy (nats) from the mask network's logits `z` (the firmware STAR
//! step's formulas in host `f32` math; the trainer computes the rollout's and the update's
//! log-probs both here, so ratios start at exactly 1); gradients through
//! [`log_prob_logit_gradient`] and [`entropy_logit_gradient`] of the firmware.

use firmware::attack::star::{entropy_logit_gradient, log_prob_logit_gradient, StarStep};
use firmware::obs::{Perturbation, OBS_DIM};

/// `log(1 + exp(x))`, stable for large |x| (the firmware's formula).
fn softplus(x: f32) -> f32 {
    if x > 0.0 {
        x + (-x).exp().ln_1p()
    } else {
        x.exp().ln_1p()
    }
}

/// `log nu(M | s)`: bit `i` of `mask` is `M_i`.
pub fn log_prob(logits: &[f32; OBS_DIM], mask: u64, temperature: f32) -> f32 {
    let mut lp = 0.0f32;
    for (i, z) in logits.iter().enumerate() {
        let z = z / temperature;
        lp += if mask >> i & 1 == 1 { -softplus(-z) } else { -softplus(z) };
    }
    lp
}

/// `H(nu(. | s)) = -sum_i [p_i log p_i + (1 - p_i) log(1 - p_i)]`, nats.
pub fn entropy(logits: &[f32; OBS_DIM], probs: &[f32; OBS_DIM], temperature: f32) -> f32 {
    let mut h = 0.0f32;
    for (z, p) in logits.iter().zip(probs) {
        let z = z / temperature;
        h -= p * -softplus(-z) + (1.0 - p) * -softplus(z);
    }
    h
}

/// `d log nu(M | s) / dz` and `d H / dz` at the given logits and probabilities.
pub fn logit_gradients(
    logits: &[f32; OBS_DIM],
    probs: &[f32; OBS_DIM],
    mask: u64,
    temperature: f32,
) -> ([f32; OBS_DIM], [f32; OBS_DIM]) {
    let step = StarStep {
        perturbation: Perturbation::ZERO,
        mask,
        probs: *probs,
        logits: *logits,
        log_prob: 0.0,
        entropy: 0.0,
        from_prior: false,
    };
    (log_prob_logit_gradient(&step, temperature), entropy_logit_gradient(&step, temperature))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_logits_give_the_uniform_distribution() {
        let z = [0.0f32; OBS_DIM];
        let p = [0.5f32; OBS_DIM];
        let ln2 = std::f32::consts::LN_2;
        assert!((log_prob(&z, 0b1011, 1.0) + OBS_DIM as f32 * ln2).abs() < 1e-4);
        assert!((entropy(&z, &p, 1.0) - OBS_DIM as f32 * ln2).abs() < 1e-4);
    }

    #[test]
    fn log_prob_matches_the_hand_formula() {
        let mut z = [0.0f32; OBS_DIM];
        z[0] = 2.0;
        z[1] = -1.0;
        // dims 0 selected, 1 not, the rest at p = 0.5
        let want = (1.0 / (1.0 + (-2.0f64).exp())).ln() + (1.0 - 1.0 / (1.0 + 1.0f64.exp())).ln()
            - 32.0 * 2.0f64.ln();
        assert!((log_prob(&z, 0b01, 1.0) as f64 - want).abs() < 1e-4);
    }
}
