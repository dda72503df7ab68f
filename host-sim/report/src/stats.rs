//! Summary statistics over episodes: mean and standard deviation, the paired
//! significance tests of the attack tables (paired t-test, Wilcoxon signed-rank: exact
//! for up to 50 non-zero differences), and Kendall's tau-b rank correlation.

mod kendall;
mod wilcoxon;

pub use kendall::{kendall_tau, KendallResult};
pub use wilcoxon::{wilcoxon_signed_rank, wilcoxon_signed_rank_detail, WilcoxonResult};

/// Mean and sample SD over episodes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub sd: f64,
}

impl MeanSd {
    /// Mean and sample SD of `values`.
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.collect();
        let (mean, sd) = mean_sd(&v);
        Self { mean, sd }
    }
}

/// Mean and sample standard deviation (divisor n - 1; 0 for fewer than two values).
pub fn mean_sd(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
    (mean, (ss / (n - 1.0)).sqrt())
}

/// A test's statistic and two-sided p-value.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TestResult {
    /// The statistic (t for the t-test, the z of W+ for Wilcoxon).
    pub statistic: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Paired t-test of `a - b` (two-sided); `None` for fewer than two pairs or unequal lengths.
/// Identical samples give t = 0, p = 1.
pub fn paired_t_test(a: &[f64], b: &[f64]) -> Option<TestResult> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let (mean, sd) = mean_sd(&d);
    let n = d.len() as f64;
    if sd == 0.0 {
        let p = if mean == 0.0 { 1.0 } else { 0.0 };
        return Some(TestResult {
            statistic: if mean == 0.0 { 0.0 } else { mean.signum() * f64::INFINITY },
            p_value: p,
        });
    }
    let t = mean / (sd / n.sqrt());
    Some(TestResult { statistic: t, p_value: student_t_two_sided(t, n - 1.0) })
}

/// Two-sided p-value of Student's t with `df` degrees of freedom:
/// `I_{df / (df + t^2)}(df / 2, 1 / 2)`.
fn student_t_two_sided(t: f64, df: f64) -> f64 {
    regularized_incomplete_beta(df / (df + t * t), df / 2.0, 0.5)
}

/// `I_x(a, b)` by Lentz's continued fraction (Numerical Recipes' `betai`).
fn regularized_incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        (ln_front.exp() * beta_cf(x, a, b)) / a
    } else {
        1.0 - (ln_front.exp() * beta_cf(1.0 - x, b, a)) / b
    }
}

fn beta_cf(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    d = 1.0 / if d.abs() < TINY { TINY } else { d };
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        for aa in
            [m * (b - m) * x / ((qam + m2) * (a + m2)), -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))]
        {
            d = 1.0 + aa * d;
            d = 1.0 / if d.abs() < TINY { TINY } else { d };
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// `ln Gamma(x)` (Lanczos, g = 7, 9 terms), x > 0.
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = x - 1.0;
    let mut s = G[0];
    for (k, g) in G.iter().enumerate().skip(1) {
        s += g / (x + k as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

/// Complementary error function (Numerical Recipes' `erfcc`, relative error < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(mean_sd(&[]), (0.0, 0.0));
        assert_eq!(mean_sd(&[3.0]), (3.0, 0.0));
        let (m, s) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        assert!((s - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn t_distribution_matches_tables() {
        // Two-sided critical values: t(0.975, 10) = 2.228139, t(0.995, 19) = 2.860935.
        assert!((student_t_two_sided(2.228_139, 10.0) - 0.05).abs() < 1e-5);
        assert!((student_t_two_sided(2.860_935, 19.0) - 0.01).abs() < 1e-5);
        assert!((student_t_two_sided(0.0, 5.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn paired_t_test_on_a_hand_computed_case() {
        // d = [1, 2, 3, 4, 5]: mean 3, sd sqrt(2.5), t = 3 / (sqrt(2.5)/sqrt(5)) = 4.242641
        let a = [2.0, 4.0, 6.0, 8.0, 10.0];
        let b = [1.0, 2.0, 3.0, 4.0, 5.0];
        let r = paired_t_test(&a, &b).unwrap();
        assert!((r.statistic - 4.242_640_687).abs() < 1e-8);
        // p for t = 4.2426, df 4 is 0.0132356 (two-sided; numerical integration of the pdf).
        assert!((r.p_value - 0.013_235_6).abs() < 1e-6, "{}", r.p_value);
        assert_eq!(paired_t_test(&a, &a).unwrap().p_value, 1.0);
        assert!(paired_t_test(&a, &b[..3]).is_none());
    }
}
