//! Kendall's tau-b rank correlation with its two-sided p-value: exact (the null
//! distribution of the number of inversions) for up to [`EXACT_MAX_N`] untied pairs, the
//! normal approximation with the tie-corrected variance otherwise.

use std::cmp::Ordering;

use super::erfc;

/// The largest n whose untied p-value comes from the exact null distribution.
pub const EXACT_MAX_N: usize = 50;

/// Kendall's tau-b and its two-sided p-value.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct KendallResult {
    /// Tau-b: (concordant - discordant) / sqrt((pairs - x-tied) (pairs - y-tied)).
    pub tau: f64,
    /// Two-sided p-value of tau = 0.
    pub p_two_sided: f64,
    /// The number of pairs (x_i, y_i).
    pub n: usize,
}

/// Kendall's tau-b between `x` and `y` (two scores or rankings of the same n items);
/// `None` for unequal lengths, fewer than two items, a NaN, or a constant `x` or `y`
/// (tau-b undefined).
///
/// The p-value (two-sided, of no association) is
/// - without ties and n <= 50: exact, `min(1, 2 P(D <= min(d, n(n-1)/2 - d)))` with D
///   the number of inversions of a uniformly random permutation (Mahonian numbers, by
///   dynamic programming over probabilities) and d the discordant pairs; this is
///   scipy's `kendalltau(method="exact")`;
/// - with ties (in x or y) or n > 50: `erfc(|z| / sqrt 2)` with z = (concordant -
///   discordant) / sqrt(var) and the tie-corrected variance
///   var = (v0 - vx - vy) / 18 + tx ty / (2 n (n - 1)) + ux uy / (9 n (n - 1) (n - 2)),
///   v0 = n (n - 1) (2n + 5), vx = sum t (t - 1) (2t + 5), tx = sum t (t - 1),
///   ux = sum t (t - 1) (t - 2) over the groups of t tied x (likewise for y), no
///   continuity correction (scipy's `method="asymptotic"`).
///
/// Pairs are compared directly, O(n^2).
pub fn kendall_tau(x: &[f64], y: &[f64]) -> Option<KendallResult> {
    let n = x.len();
    if n != y.len() || n < 2 || x.iter().chain(y).any(|v| v.is_nan()) {
        return None;
    }
    let (mut concordant, mut discordant) = (0u64, 0u64);
    for i in 0..n {
        for j in i + 1..n {
            // No NaN here: partial_cmp is total, and -0 == 0 as in the tie groups.
            match (x[i].partial_cmp(&x[j]), y[i].partial_cmp(&y[j])) {
                (Some(Ordering::Equal), _) | (_, Some(Ordering::Equal)) => {}
                (a, b) if a == b => concordant += 1,
                _ => discordant += 1,
            }
        }
    }
    let (tx, vx, ux) = tie_sums(x);
    let (ty, vy, uy) = tie_sums(y);
    let pairs = (n * (n - 1) / 2) as f64;
    let (px, py) = (pairs - tx / 2.0, pairs - ty / 2.0);
    if px <= 0.0 || py <= 0.0 {
        return None;
    }
    let s = concordant as f64 - discordant as f64;
    let tau = (s / (px * py).sqrt()).clamp(-1.0, 1.0);
    let p_two_sided = if tx == 0.0 && ty == 0.0 && n <= EXACT_MAX_N {
        let d = discordant as usize;
        (2.0 * inversions_cdf(n, d.min(n * (n - 1) / 2 - d))).min(1.0)
    } else {
        let nf = n as f64;
        let m = nf * (nf - 1.0);
        let mut var = (m * (2.0 * nf + 5.0) - vx - vy) / 18.0 + tx * ty / (2.0 * m);
        if n > 2 {
            var += ux * uy / (9.0 * m * (nf - 2.0));
        }
        if var > 0.0 {
            erfc((s / var.sqrt()).abs() / std::f64::consts::SQRT_2)
        } else {
            1.0
        }
    };
    Some(KendallResult { tau, p_two_sided, n })
}

/// Over the groups of t equal values of `v`: (sum t(t-1), sum t(t-1)(2t+5), sum t(t-1)(t-2)).
fn tie_sums(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let mut sums = (0.0, 0.0, 0.0);
    for group in s.chunk_by(|a, b| a == b) {
        let t = group.len() as f64;
        sums.0 += t * (t - 1.0);
        sums.1 += t * (t - 1.0) * (2.0 * t + 5.0);
        sums.2 += t * (t - 1.0) * (t - 2.0);
    }
    sums
}

/// P(D <= c), D the number of inversions of a uniformly random permutation of n items:
/// D_k = D_{k-1} + U_k with U_k uniform on 0..k independent (where the k-th item goes),
/// so P_k(s) = (1/k) sum_{j < k} P_{k-1}(s - j), kept for s <= c only. Every term is
/// positive (no cancellation), so tails keep their relative precision (P(D = 0) = 1/n!).
fn inversions_cdf(n: usize, c: usize) -> f64 {
    let mut p = vec![0.0f64; c + 1];
    p[0] = 1.0;
    for k in 2..=n {
        let next: Vec<f64> =
            (0..=c).map(|s| p[s.saturating_sub(k - 1)..=s].iter().sum::<f64>() / k as f64).collect();
        p = next;
    }
    p.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts of inversions over all n! permutations (lexicographic enumeration).
    fn brute_inversion_counts(n: usize) -> Vec<u64> {
        let mut counts = vec![0u64; n * (n - 1) / 2 + 1];
        let mut perm: Vec<usize> = (0..n).collect();
        loop {
            let inv =
                (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).filter(|&(i, j)| perm[i] > perm[j]);
            counts[inv.count()] += 1;
            // Next permutation.
            let Some(i) = (1..n).rev().find(|&i| perm[i - 1] < perm[i]) else {
                return counts;
            };
            let j = (i..n).rev().find(|&j| perm[j] > perm[i - 1]).unwrap();
            perm.swap(i - 1, j);
            perm[i..].reverse();
        }
    }

    #[test]
    fn inversion_distribution_matches_mahonian_numbers_and_enumeration() {
        // Mahonian numbers for n = 4 (OEIS A008302): 1, 3, 5, 6, 5, 3, 1 over 4! = 24.
        let mut cum = 0.0;
        for (c, m) in [1.0, 3.0, 5.0, 6.0, 5.0, 3.0, 1.0].iter().enumerate() {
            cum += m;
            assert!((inversions_cdf(4, c) - cum / 24.0).abs() < 1e-15);
        }
        for n in 1..=8 {
            let counts = brute_inversion_counts(n);
            let total: u64 = counts.iter().sum();
            let mut cum = 0;
            for (c, k) in counts.iter().enumerate() {
                cum += k;
                let want = cum as f64 / total as f64;
                assert!((inversions_cdf(n, c) - want).abs() < 1e-14 * want.max(1e-3), "n = {n}, c = {c}");
            }
        }
    }

    #[test]
    fn perfect_and_reversed_agreement() {
        let x: Vec<f64> = (0..17).map(f64::from).collect();
        let rev: Vec<f64> = x.iter().rev().copied().collect();
        let want = 2.0 / (1..=17).map(f64::from).product::<f64>();
        for (y, tau) in [(&x, 1.0), (&rev, -1.0)] {
            let r = kendall_tau(&x, y).unwrap();
            assert_eq!((r.tau, r.n), (tau, 17));
            assert!((r.p_two_sided / want - 1.0).abs() < 1e-12, "{} vs {want}", r.p_two_sided);
        }
        // scipy 1.17.1 kendalltau(range(17), range(17)).pvalue = 5.622914508691041e-15.
        assert!((want - 5.622_914_508_691_041e-15).abs() < 1e-27);
    }

    #[test]
    fn against_scipy() {
        // Reference values from scipy 1.17.1 scipy.stats.kendalltau(x, y) (default
        // method: exact without ties for n <= 33, asymptotic otherwise) or with the
        // method named.
        let ints = |v: &[i32]| v.iter().map(|&k| f64::from(k)).collect::<Vec<f64>>();
        let range = |n: i32| (0..n).map(f64::from).collect::<Vec<f64>>();
        let cases: Vec<(Vec<f64>, Vec<f64>, f64, f64)> = vec![
            // Exact, no ties.
            (ints(&[1, 2, 3, 4, 5]), ints(&[3, 1, 2, 5, 4]), 0.4, 0.483_333_333_333_333_34),
            (
                ints(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]),
                ints(&[2, 1, 4, 3, 6, 5, 8, 10, 7, 9]),
                0.733_333_333_333_333_3,
                0.002_212_852_733_686_067,
            ),
            (ints(&[1, 2, 3]), ints(&[1, 3, 2]), 1.0 / 3.0, 1.0),
            (ints(&[1, 2]), ints(&[2, 1]), -1.0, 1.0),
            // n = 40, no ties: method="exact" (scipy's default would be asymptotic).
            (
                range(40),
                (1..=40).map(|i| f64::from((i * 17) % 41 + i)).collect(),
                0.494_871_794_871_794_9,
                2.762_374_603_342_305e-6,
            ),
            // n = 60, no ties: asymptotic.
            (
                range(60),
                (1..=60).map(|i| f64::from((i * 23) % 61)).collect(),
                0.094_915_254_237_288_14,
                0.283_948_305_910_745_05,
            ),
            // Ties: asymptotic with the tie-corrected variance.
            (
                ints(&[1, 2, 2, 3, 4, 4, 4, 5, 6, 7]),
                ints(&[2, 1, 3, 3, 5, 4, 6, 6, 7, 8]),
                0.881_202_190_224_650_7,
                0.000_676_888_139_953_756_6,
            ),
            (
                vec![1.0, 1.0, 2.0, 3.0, 3.0, 3.0, 4.0, 5.0],
                vec![0.5, 0.7, 0.7, 0.9, 1.5, 1.5, 2.0, 1.0],
                0.680_544_653_671_620_4,
                0.026_821_544_943_669_02,
            ),
            // n = 60 with ties in y.
            (
                range(60),
                (1..=60).map(|i| f64::from((i * 23) % 61 + i / 2)).collect(),
                0.366_841_815_327_598_46,
                3.761_672_141_241_421e-5,
            ),
        ];
        for (x, y, tau, p) in cases {
            let r = kendall_tau(&x, &y).unwrap();
            assert_eq!(r.n, x.len());
            assert!((r.tau - tau).abs() < 1e-12, "{x:?} {y:?}: tau {} vs {tau}", r.tau);
            // erfc's relative error is below 1.2e-7 on the asymptotic path.
            assert!((r.p_two_sided - p).abs() < 2e-7 * p, "{x:?} {y:?}: p {} vs {p}", r.p_two_sided);
        }
    }

    #[test]
    fn small_exact_case_by_hand() {
        // x = 1..5, y = [3, 1, 2, 5, 4]: discordant pairs (3,1), (3,2), (5,4) -> d = 3 of
        // 10, tau = (7 - 3) / 10 = 0.4. Inversions of 5 items, Mahonian 1, 4, 9, 15 for
        // 0..=3: P(D <= 3) = 29/120, p = 58/120 = 0.48333.
        let r = kendall_tau(&[1.0, 2.0, 3.0, 4.0, 5.0], &[3.0, 1.0, 2.0, 5.0, 4.0]).unwrap();
        assert!((r.tau - 0.4).abs() < 1e-15);
        assert!((r.p_two_sided - 58.0 / 120.0).abs() < 1e-15);
    }

    #[test]
    fn degenerate_inputs() {
        assert!(kendall_tau(&[1.0, 2.0], &[1.0]).is_none());
        assert!(kendall_tau(&[1.0], &[1.0]).is_none());
        assert!(kendall_tau(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_none());
        assert!(kendall_tau(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]).is_none());
    }
}
