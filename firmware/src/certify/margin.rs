//! The floating-point margins that keep the certified bounds sound in `f32`.
//!
//! Directed (outward) rounding is not available through `libm` or portable Rust, so every
//! bound is computed with round-to-nearest and then widened by an a-priori bound on the
//! rounding errors of what produced it (Higham, *Accuracy and Stability of Numerical
//! Algorithms*, 2nd ed., eq. 3.5: a sum of `n` terms computed in binary32 in any order,
//! each product rounded, is within `gamma_n * sum |terms|` of the exact sum, with
//! `gamma_n = n u / (1 - n u)` and `u = 2^-24`). Each margin here is at least twice the
//! bound it stands for, so one margin covers both this module's own arithmetic and the
//! firmware forward pass whose value it must contain (see [`super`]'s contract).
//!
//! Assumptions, stated once: IEEE-754 binary32 arithmetic with round-to-nearest for `+ - * /`
//! (the host and the Cortex-M4F FPU; a flush-to-zero mode is covered by the absolute
//! terms), and `libm`'s `tanhf`, `expf` and `expm1f` within 8 ulp (relative `2^-20`) of the
//! exact function; musl's, which `libm` ports, are within 2 ulp.

/// `2^-k` as an `f32`, for the small powers of two the margins use.
const fn pow2_neg(k: i32) -> f32 {
    f32::from_bits(((127 - k) as u32) << 23)
}

/// The absolute error floor of one operation (subnormal or flushed results): `2^-125`.
pub(crate) const TINY: f32 = pow2_neg(125);

/// Relative error allowed for one activation value, this module's and the firmware's
/// together: `2^-19` (8 ulp each).
pub(crate) const ACT_REL: f32 = pow2_neg(19);

/// Relative slack of a relaxation line's construction (a computed slope and intercept):
/// `2^-17`, four times the error of an 8-ulp derivative (see [`super::relax`]).
pub(crate) const LINE_REL: f32 = pow2_neg(17);

/// Relative rounding of one product (twice the unit roundoff): `2^-23`.
pub(crate) const PRODUCT_REL: f32 = pow2_neg(23);

/// `2 gamma_{n+4}` to first order: `(n + 4) 2^-23`, the relative error of an `n`-term dot
/// product (with a bias and the final operations), counted twice (this module's and the
/// firmware's). Exact in `f32` for the widths used (`n` below `2^20`).
pub(crate) fn gamma(n: usize) -> f32 {
    (n as f32 + 4.0) * PRODUCT_REL
}

/// The absolute error floor of an `n`-term sum: `(n + 4) 2^-125`.
pub(crate) fn tiny(n: usize) -> f32 {
    (n as f32 + 4.0) * TINY
}

/// `v - m`, rounded so that the result is at most the exact `v - m` (for `m >= 0`): the
/// margin is enlarged by `2^-20` of itself and of `|v|` and by [`TINY`], more than the two
/// roundings of the enlarged margin and of the subtraction can take back.
pub(crate) fn down(v: f32, m: f32) -> f32 {
    let slack = pow2_neg(20);
    v - (m + m * slack + libm::fabsf(v) * slack + TINY)
}

/// `v + m`, rounded so that the result is at least the exact `v + m` (see [`down`]).
pub(crate) fn up(v: f32, m: f32) -> f32 {
    -down(-v, m)
}

/// The error bound of an activation value `y` (this module's evaluation and the firmware's).
pub(crate) fn act_slack(y: f32) -> f32 {
    libm::fabsf(y) * ACT_REL + TINY
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_are_the_powers_of_two_they_name() {
        assert_eq!(pow2_neg(23), f32::EPSILON);
        assert_eq!(TINY, 2.0 * f32::MIN_POSITIVE);
        assert_eq!(gamma(0), 4.0 * f32::EPSILON);
    }

    #[test]
    fn down_and_up_are_outward_even_with_large_margins() {
        for (v, m) in [(1.0f32, 0.0f32), (1.0, 1e-30), (-3.5, 1e-3), (1e30, 1e20), (1e-40, 0.0), (0.0, 0.0)] {
            let (lo, hi) = (down(v, m), up(v, m));
            assert!(f64::from(lo) <= f64::from(v) - f64::from(m) && lo < v, "{v} {m}: {lo}");
            assert!(f64::from(hi) >= f64::from(v) + f64::from(m) && hi > v, "{v} {m}: {hi}");
        }
    }
}
