//! Global gradient-norm clipping (`torch.nn.utils.clip_grad_norm_`) over all parameters
//! (actor, std and critic together).

/// Scales `grads` by `max_norm / (norm + 1e-6)` when that is below 1; returns the L2 norm
/// before clipping (summed in f64, in index order).
pub fn clip_global_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads.iter().map(|g| (*g as f64) * (*g as f64)).sum::<f64>().sqrt() as f32;
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        grads.iter_mut().for_each(|g| *g *= coef);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_a_long_gradient_to_the_max_norm() {
        let mut g = [3.0, 4.0];
        assert_eq!(clip_global_norm(&mut g, 0.5), 5.0);
        assert!((g[0] - 0.3).abs() < 1e-6 && (g[1] - 0.4).abs() < 1e-6);
    }

    #[test]
    fn leaves_a_short_gradient_alone() {
        let mut g = [0.3, 0.0];
        assert!((clip_global_norm(&mut g, 0.5) - 0.3).abs() < 1e-7);
        assert_eq!(g, [0.3, 0.0]);
    }
}
