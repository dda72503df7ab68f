//! PPO's clipped surrogate for one sample (raisimGymTorch `ppo.py`):
//! `max(-A r, -A clip(r, 1 - eps, 1 + eps))`, `r = exp(log_prob - log_prob_old)`.

/// The sample's surrogate loss and its derivative with respect to the ratio `r`.
///
/// The derivative is `-A` where the unclipped term is the larger (or inside the clip range,
/// where both terms are equal) and `0` where the clipped term wins (it is constant in `r`).
pub fn clipped_surrogate(ratio: f32, advantage: f32, clip: f32) -> (f32, f32) {
    let unclipped = -advantage * ratio;
    let clipped = -advantage * ratio.clamp(1.0 - clip, 1.0 + clip);
    if unclipped >= clipped {
        (unclipped, -advantage)
    } else {
        (clipped, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_clip_range_the_gradient_is_minus_a() {
        assert_eq!(clipped_surrogate(1.1, 2.0, 0.2), (-2.2, -2.0));
        assert_eq!(clipped_surrogate(0.9, -1.0, 0.2), (0.9, 1.0));
    }

    #[test]
    fn positive_advantage_clips_above() {
        // r = 1.5, A = 1: unclipped -1.5, clipped -1.2 -> loss -1.2, no gradient.
        let (l, g) = clipped_surrogate(1.5, 1.0, 0.2);
        assert!((l + 1.2).abs() < 1e-6 && g == 0.0);
        // r = 0.5, A = 1: unclipped -0.5 > clipped -0.8 -> loss -0.5, gradient -1.
        assert_eq!(clipped_surrogate(0.5, 1.0, 0.2), (-0.5, -1.0));
    }

    #[test]
    fn negative_advantage_clips_below() {
        // r = 0.5, A = -1: unclipped 0.5, clipped 0.8 -> loss 0.8, no gradient.
        let (l, g) = clipped_surrogate(0.5, -1.0, 0.2);
        assert!((l - 0.8).abs() < 1e-6 && g == 0.0);
        // r = 1.5, A = -1: unclipped 1.5 > clipped 1.2 -> loss 1.5, gradient +1.
        assert_eq!(clipped_surrogate(1.5, -1.0, 0.2), (1.5, 1.0));
    }
}
