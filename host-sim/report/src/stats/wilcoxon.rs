//! Wilcoxon signed-rank test of paired samples: the exact (conditional) null distribution
//! of W+ for up to [`EXACT_MAX_N`] non-zero differences, the normal approximation above.

use super::{erfc, TestResult};

/// The largest number of non-zero differences tested with the exact null distribution.
pub const EXACT_MAX_N: usize = 50;

/// The Wilcoxon signed-rank test in full (see [`wilcoxon_signed_rank_detail`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct WilcoxonResult {
    /// W+: the sum of the (mid)ranks of |d| over the positive differences.
    pub w_plus: f64,
    /// W+ standardised with the tie-corrected null mean and variance (no continuity
    /// correction), the `statistic` of [`TestResult`] on both paths.
    pub z: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// The number of non-zero differences (the ones ranked).
    pub n: usize,
    /// Whether `p_value` comes from the exact null distribution (`n <= EXACT_MAX_N`)
    /// rather than the normal approximation.
    pub exact: bool,
}

/// Wilcoxon signed-rank test of `a - b`, two-sided; `None` for unequal lengths, when no
/// pair differs, or when a difference is NaN.
///
/// Zero differences are dropped (Wilcoxon's convention, scipy's `zero_method="wilcox"`)
/// and tied |d| get their average rank. `statistic` is the z of W+ (W+ less its null
/// mean n(n+1)/4, over the tie-corrected standard deviation, no continuity correction)
/// on both paths; the p-value is
/// - for n <= 50 non-zero differences: exact, `min(1, 2 min(P(W+ <= w), P(W+ >= w)))`
///   under the null distribution of W+ over the 2^n equally likely sign patterns with
///   the observed (mid)ranks, counted by dynamic programming over doubled ranks
///   (integers), so the distribution is exact conditional on the ties too;
/// - above 50: the normal approximation of that z, `erfc(|z| / sqrt 2)`.
pub fn wilcoxon_signed_rank(a: &[f64], b: &[f64]) -> Option<TestResult> {
    wilcoxon_signed_rank_detail(a, b).map(|r| TestResult { statistic: r.z, p_value: r.p_value })
}

/// [`wilcoxon_signed_rank`] with W+, n and which path gave the p-value.
pub fn wilcoxon_signed_rank_detail(a: &[f64], b: &[f64]) -> Option<WilcoxonResult> {
    if a.len() != b.len() {
        return None;
    }
    let mut d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).filter(|v| *v != 0.0).collect();
    if d.is_empty() || d.iter().any(|v| v.is_nan()) {
        return None;
    }
    d.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    let n = d.len();
    // Doubled midranks: the group at sorted positions i..=j (0-based) has midrank
    // (i + j) / 2 + 1, doubled i + j + 2, an integer.
    let mut doubled = Vec::with_capacity(n);
    let (mut w2_plus, mut tie_term) = (0u64, 0.0f64);
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[j + 1].abs() == d[i].abs() {
            j += 1;
        }
        let r2 = (i + j + 2) as u64;
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        w2_plus += d[i..=j].iter().filter(|v| **v > 0.0).count() as u64 * r2;
        doubled.extend(std::iter::repeat_n(r2, j - i + 1));
        i = j + 1;
    }
    let w_plus = w2_plus as f64 / 2.0;
    let nf = n as f64;
    let mean = nf * (nf + 1.0) / 4.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
    let z = if var > 0.0 { (w_plus - mean) / var.sqrt() } else { 0.0 };
    let exact = n <= EXACT_MAX_N;
    let p_value = if exact {
        exact_two_sided(&signed_rank_counts(&doubled), w2_plus)
    } else {
        erfc(z.abs() / std::f64::consts::SQRT_2)
    };
    Some(WilcoxonResult { w_plus, z, p_value, n, exact })
}

/// The null distribution of 2 W+ for the doubled ranks `doubled` (at most 63 of them):
/// `counts[s]` is the number of the 2^n sign patterns whose positive doubled ranks sum
/// to `s` (subset-sum counting; every count is at most 2^n, exact in `u64`).
fn signed_rank_counts(doubled: &[u64]) -> Vec<u64> {
    let total: u64 = doubled.iter().sum();
    let mut counts = vec![0u64; total as usize + 1];
    counts[0] = 1;
    let mut reach = 0usize;
    for &r in doubled {
        let r = r as usize;
        for s in (0..=reach).rev() {
            counts[s + r] += counts[s];
        }
        reach += r;
    }
    counts
}

/// `min(1, 2 min(P(S <= s), P(S >= s)))` for the counts of [`signed_rank_counts`].
fn exact_two_sided(counts: &[u64], s: u64) -> f64 {
    let s = s as usize;
    let le: u64 = counts[..=s].iter().sum();
    let ge: u64 = counts[s..].iter().sum();
    let all: u64 = counts.iter().sum();
    (2.0 * le.min(ge) as f64 / all as f64).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P(T <= t) for the untied signed-rank statistic with n differences (ranks 1..=n).
    fn cdf(n: usize, t: usize) -> f64 {
        let doubled: Vec<u64> = (1..=n as u64).map(|r| 2 * r).collect();
        let counts = signed_rank_counts(&doubled);
        counts[..=2 * t].iter().sum::<u64>() as f64 / (1u64 << n) as f64
    }

    /// Counts of 2 W+ by enumerating all 2^n sign patterns.
    fn brute_counts(doubled: &[u64]) -> Vec<u64> {
        let total: u64 = doubled.iter().sum();
        let mut counts = vec![0u64; total as usize + 1];
        for mask in 0u32..(1 << doubled.len()) {
            let s: u64 = doubled.iter().enumerate().filter(|(k, _)| mask >> k & 1 == 1).map(|(_, r)| r).sum();
            counts[s as usize] += 1;
        }
        counts
    }

    #[test]
    fn exact_distribution_matches_published_critical_values() {
        // Two-sided alpha = 0.05 critical values of the smaller rank sum T: the largest t
        // with P(T <= t) <= 0.025. n = 10, 15, 20, 30, 50 -> 8, 25, 52, 137, 434 are the
        // values printed in the usual tables of Wilcoxon signed-rank critical values;
        // n = 6, 25, 40 -> 0, 89, 264 are added. Every pair was cross-checked with scipy
        // 1.17.1 (wilcoxon(method="exact") p <= 0.05 for a sample with T = t, > 0.05 for
        // T = t + 1) and with an independent subset-sum count in Python.
        for (n, t) in [(6, 0), (10, 8), (15, 25), (20, 52), (25, 89), (30, 137), (40, 264), (50, 434)] {
            assert!(cdf(n, t) <= 0.025, "n = {n}: P(T <= {t}) = {}", cdf(n, t));
            assert!(cdf(n, t + 1) > 0.025, "n = {n}: P(T <= {}) = {}", t + 1, cdf(n, t + 1));
        }
    }

    #[test]
    fn exact_counts_match_brute_force_enumeration() {
        for n in 1..=16u64 {
            let doubled: Vec<u64> = (1..=n).map(|r| 2 * r).collect();
            assert_eq!(signed_rank_counts(&doubled), brute_counts(&doubled), "n = {n}");
        }
        // Midranks: |d| = [1, 1, 2, 3, 3, 3, 4, 4, 5, 6, 6, 6, 6, 7] (doubled ranks below).
        let tied = [3, 3, 6, 10, 10, 10, 15, 15, 18, 23, 23, 23, 23, 28];
        assert_eq!(signed_rank_counts(&tied), brute_counts(&tied));
    }

    #[test]
    fn against_scipy_exact_p_values() {
        // scipy 1.17.1: scipy.stats.wilcoxon(d, method="exact").pvalue (no ties or zeros).
        let cases: [(&[f64], f64); 3] = [
            (&[1.0, -2.0, 3.0, 4.0, 5.0, 6.0], 0.09375),
            (&[0.5, -1.25, 2.0, 3.5, -4.0, 5.5, 6.25, -7.0, 8.0, 9.5], 0.232_421_875),
            (
                &[
                    1.1, -2.2, 3.3, 4.4, 5.5, -6.6, 7.7, 8.8, 9.9, 10.1, -11.1, 12.2, 13.3, 14.4, 15.5, 16.6,
                    -17.7, 18.8, 19.9, 20.2,
                ],
                0.008_308_410_644_531_25,
            ),
        ];
        for (d, p) in cases {
            let r = wilcoxon_signed_rank_detail(d, &vec![0.0; d.len()]).unwrap();
            assert!(r.exact);
            assert!((r.p_value - p).abs() < 1e-12 * p.max(1e-3), "{d:?}: {} vs {p}", r.p_value);
        }
    }

    #[test]
    fn exact_small_case_by_hand() {
        // d = [1, -2, 3, 4, 5, 6]: ranks 1..6, W+ = 19; P(W+ >= 19) = P(W+ <= 2) = 3/64
        // (sign patterns with positive ranks {}, {1}, {2}), p = 6/64 = 0.09375.
        // z = (19 - 10.5) / sqrt(6*7*13/24 = 22.75) = 1.782082.
        let a = [1.0, -2.0, 3.0, 4.0, 5.0, 6.0];
        let r = wilcoxon_signed_rank(&a, &[0.0; 6]).unwrap();
        assert!((r.statistic - 1.782_082).abs() < 1e-5);
        assert_eq!(r.p_value, 0.093_75);
        let r = wilcoxon_signed_rank_detail(&a, &[0.0; 6]).unwrap();
        assert_eq!((r.w_plus, r.n, r.exact), (19.0, 6, true));
        assert!(wilcoxon_signed_rank(&a, &a).is_none());
        assert!(wilcoxon_signed_rank(&a, &a[..3]).is_none());
        assert!(wilcoxon_signed_rank(&[f64::NAN, 1.0], &[0.0, 0.0]).is_none());
    }

    #[test]
    fn exact_tied_cases() {
        // By hand: d = [1, -1, 2, 2, -3] (and a zero, dropped): |d| midranks 1.5, 1.5,
        // 3.5, 3.5, 5, W+ = 1.5 + 3.5 + 3.5 = 8.5. Of the 32 sign patterns, the positive
        // midrank sums are 0, 1.5 (x2), 3, 3.5 (x2), 5 (x5), 6.5 (x4), 7, 8, 8.5 (x4),
        // 10 (x5), 11.5 (x2), 12, 13.5 (x2), 15: 21 of them <= 8.5 and 15 >= 8.5,
        // so p = 2 * 15/32 = 0.9375.
        let a = [1.0, -1.0, 2.0, 0.0, 2.0, -3.0];
        let r = wilcoxon_signed_rank_detail(&a, &[0.0; 6]).unwrap();
        assert_eq!((r.w_plus, r.n, r.exact), (8.5, 5, true));
        assert_eq!(r.p_value, 0.9375);
        // scipy 1.17.1: scipy.stats.permutation_test((d,), W+, permutation_type="samples",
        // n_resamples=inf) over all 2^16 sign flips, midranks from rankdata(|d|) (the exact
        // conditional distribution; scipy's wilcoxon(method="exact") does not condition on
        // ties): p = 0.00616455078125 = 404 / 2^16, W+ = 118.5.
        let d = [0.5, 0.5, 1.0, 1.0, 1.0, -2.0, 3.0, 3.0, 3.0, 3.0, 4.0, -4.0, 5.0, 6.0, 6.0, 6.0];
        let r = wilcoxon_signed_rank_detail(&d, &[0.0; 16]).unwrap();
        assert_eq!((r.w_plus, r.n, r.exact), (118.5, 16, true));
        assert_eq!(r.p_value, 404.0 / 65536.0);
    }

    #[test]
    fn all_positive_and_symmetric_extremes() {
        // n = 20, every difference positive: only the all-positive pattern reaches
        // W+ = 210, p = 2 / 2^20.
        let a: Vec<f64> = (1..=20).map(f64::from).collect();
        let r = wilcoxon_signed_rank_detail(&a, &[0.0; 20]).unwrap();
        assert_eq!((r.w_plus, r.exact), (210.0, true));
        assert_eq!(r.p_value, 2.0 / f64::from(1 << 20));
        // Symmetric: d = [1, -1, 2, -2, ..., 10, -10], W+ = 105 = n(n+1)/4, p = 1.
        let d: Vec<f64> = (1..=10).flat_map(|k| [f64::from(k), -f64::from(k)]).collect();
        let r = wilcoxon_signed_rank_detail(&d, &[0.0; 20]).unwrap();
        assert_eq!((r.w_plus, r.z, r.p_value), (105.0, 0.0, 1.0));
        // Untied, W+ at the centre: d = [1, -2, -3, -4, -5, 6, 7], W+ = 14 = 7*8/4, p = 1.
        let d = [1.0, -2.0, -3.0, -4.0, -5.0, 6.0, 7.0];
        let r = wilcoxon_signed_rank_detail(&d, &[0.0; 7]).unwrap();
        assert_eq!((r.w_plus, r.p_value), (14.0, 1.0));
    }

    #[test]
    fn normal_approximation_above_fifty() {
        // 51 differences +-1..=51, negative for the multiples of 3:
        // W+ = 1326 - 3 * (1 + ... + 17) = 867, mean 663, var 51*52*103/24 = 11381.5,
        // z = 204 / 106.684 = 1.912187; scipy 1.17.1 wilcoxon(d, method="approx")
        // gives z = 1.9121872410435017, p = 0.055852182035584695.
        let d: Vec<f64> = (1..=51).map(|k| if k % 3 == 0 { -f64::from(k) } else { f64::from(k) }).collect();
        let r = wilcoxon_signed_rank_detail(&d, &[0.0; 51]).unwrap();
        assert_eq!((r.w_plus, r.n, r.exact), (867.0, 51, false));
        assert!((r.z - 1.912_187_241_043_501_7).abs() < 1e-12, "{}", r.z);
        assert!((r.p_value - 0.055_852_182_035_584_695).abs() < 1e-7, "{}", r.p_value);
    }
}
