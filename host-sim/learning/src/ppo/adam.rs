//! Adam (PyTorch's `torch.optim.Adam` defaults: betas 0.9 / 0.999, eps 1e-8, bias
//! correction) over one flat parameter vector.

use super::error::{check_len, PpoError};

/// Adam's state: first and second moments and the step count.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// First-moment estimate, one per parameter.
    pub m: Vec<f32>,
    /// Second-moment estimate, one per parameter.
    pub v: Vec<f32>,
    /// Steps taken so far.
    pub t: u64,
}

/// First-moment decay.
pub const BETA1: f32 = 0.9;
/// Second-moment decay.
pub const BETA2: f32 = 0.999;
/// Added to the denominator.
pub const EPS: f32 = 1e-8;

impl Adam {
    /// Zero moments for `n` parameters.
    pub fn new(n: usize) -> Self {
        Self { m: vec![0.0; n], v: vec![0.0; n], t: 0 }
    }

    /// One step: `p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], lr: f32) -> Result<(), PpoError> {
        check_len("adam params", self.m.len(), params.len())?;
        check_len("adam grads", self.m.len(), grads.len())?;
        self.t += 1;
        let t = self.t.min(i32::MAX as u64) as i32;
        let bc1 = 1.0 - BETA1.powi(t);
        let bc2_sqrt = (1.0 - BETA2.powi(t)).sqrt();
        let step = lr / bc1;
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *p -= step * *m / (v.sqrt() / bc2_sqrt + EPS);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr_against_the_gradient_sign() {
        // After one step m_hat = g, v_hat = g^2: the step is lr * g / (|g| + eps).
        let mut a = Adam::new(3);
        let mut p = [1.0, 1.0, 1.0];
        a.step(&mut p, &[2.0, -0.5, 0.0], 0.1).unwrap();
        assert!((p[0] - 0.9).abs() < 1e-6 && (p[1] - 1.1).abs() < 1e-6 && p[2] == 1.0, "{p:?}");
    }

    #[test]
    fn second_step_by_hand() {
        // g1 = 1, g2 = 3: m = 0.9*0.1 + 0.3 = 0.39, v = 0.999*0.001 + 0.009 = 0.009999;
        // m_hat = 0.39 / 0.19 = 2.0526, v_hat = 0.009999 / 0.001999 = 5.002;
        // step = 0.1 * 2.0526 / 2.2365 = 0.09178.
        let mut a = Adam::new(1);
        let mut p = [0.0];
        a.step(&mut p, &[1.0], 0.1).unwrap();
        a.step(&mut p, &[3.0], 0.1).unwrap();
        let m_hat = 0.39f64 / 0.19;
        let v_hat = 0.009_999f64 / (1.0 - 0.999f64.powi(2));
        let want = -0.1 - 0.1 * m_hat / v_hat.sqrt();
        assert!((p[0] as f64 - want).abs() < 1e-5, "{} vs {want}", p[0]);
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let mut a = Adam::new(2);
        assert!(a.step(&mut [0.0; 3], &[0.0; 3], 0.1).is_err());
    }
}
