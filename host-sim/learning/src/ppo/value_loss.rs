//! The clipped value loss for one sample (raisimGymTorch `use_clipped_value_loss`):
//! `v_c = v_old + clamp(v - v_old, -eps, eps)`, loss `max((v - R)^2, (v_c - R)^2)`.
//! The trainer multiplies it by the value coefficient (0.5) and averages over the batch.

/// The sample's value loss and its derivative with respect to the new value `v`.
pub fn clipped_value_loss(value: f32, value_old: f32, ret: f32, clip: f32) -> (f32, f32) {
    let diff = value - value_old;
    let clipped = value_old + diff.clamp(-clip, clip);
    let l_plain = (value - ret) * (value - ret);
    let l_clip = (clipped - ret) * (clipped - ret);
    if l_plain >= l_clip {
        (l_plain, 2.0 * (value - ret))
    } else if diff.abs() <= clip {
        (l_clip, 2.0 * (clipped - ret))
    } else {
        // Outside the clip range the clipped value is constant in `value`.
        (l_clip, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_range_it_is_the_squared_error() {
        // v = 1.1, v_old = 1, R = 2: both terms 0.81, gradient 2 * (1.1 - 2) = -1.8.
        let (l, g) = clipped_value_loss(1.1, 1.0, 2.0, 0.2);
        assert!((l - 0.81).abs() < 1e-5 && (g + 1.8).abs() < 1e-5);
    }

    #[test]
    fn moving_past_the_clip_towards_the_return_is_not_rewarded() {
        // v = 1.9, v_old = 1, R = 2: plain 0.01, clipped (1.2 - 2)^2 = 0.64 -> 0.64, grad 0.
        let (l, g) = clipped_value_loss(1.9, 1.0, 2.0, 0.2);
        assert!((l - 0.64).abs() < 1e-5 && g == 0.0);
    }

    #[test]
    fn moving_past_the_clip_away_from_the_return_is_penalised() {
        // v = 0.0, v_old = 1, R = 2: plain 4, clipped (0.8 - 2)^2 = 1.44 -> 4, grad -4.
        let (l, g) = clipped_value_loss(0.0, 1.0, 2.0, 0.2);
        assert!((l - 4.0).abs() < 1e-5 && (g + 4.0).abs() < 1e-5);
    }
}
