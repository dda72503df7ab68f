//! One assertion of the gate: what was measured, against which threshold, and whether it
//! held. Pure arithmetic on episode figures, so every rule is tested here.

use serde::{Deserialize, Serialize};

use crate::eval::metrics::{drop_pct, EpisodeMetrics};
use crate::stats::wilcoxon_signed_rank;

/// Which way a measured value improves (for `--compare`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Better {
    /// More is better (reward, velocity).
    Higher,
    /// Less is better (drops, falls, instructions).
    Lower,
    /// It must not change (digests).
    Equal,
}

/// One assertion's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assertion {
    /// Dotted name: `clean.reward`, `attack.fgsm@0.1raw.reward_drop`, `timing.star.worst_instructions`.
    pub name: String,
    /// Whether it held.
    pub passed: bool,
    /// The measured value (NaN-free; digests are compared as `shown` text).
    pub measured: f64,
    /// The measured value as shown (with its unit).
    pub shown: String,
    /// The threshold as shown (`>= 0.55`, `<= 60 %`).
    pub threshold: String,
    /// Which way it improves.
    pub better: Better,
    /// Why it failed, or supporting figures (p-values, the row's digest).
    pub detail: String,
    /// Wall time of the row it belongs to (s), shared by that row's assertions.
    pub seconds: f64,
}

impl Assertion {
    /// `measured >= min` (`Higher`) or `measured <= max` (`Lower`).
    pub fn bound(name: String, measured: f64, unit: &str, bound: f64, better: Better) -> Self {
        let (passed, op) = match better {
            Better::Higher => (measured >= bound, ">="),
            _ => (measured <= bound, "<="),
        };
        Assertion {
            name,
            passed,
            measured,
            shown: format!("{} {unit}", fmt(measured)).trim_end().to_string(),
            threshold: format!("{op} {} {unit}", fmt(bound)).trim_end().to_string(),
            better,
            detail: String::new(),
            seconds: 0.0,
        }
    }
}

/// Four significant digits, no exponent for ordinary magnitudes.
pub fn fmt(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-3..1e7).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// A paired loss of a row against the clean episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Loss {
    /// Reward drop (% of the clean reward).
    RewardDrop,
    /// Velocity drop (% of the clean velocity).
    VelocityDrop,
    /// Fall-rate rise (percentage points).
    FallRateRise,
}

impl Loss {
    /// The name suffix.
    pub fn key(self) -> &'static str {
        match self {
            Loss::RewardDrop => "reward_drop",
            Loss::VelocityDrop => "velocity_drop",
            Loss::FallRateRise => "fall_rate_rise",
        }
    }

    fn unit(self) -> &'static str {
        match self {
            Loss::FallRateRise => "pp",
            _ => "%",
        }
    }

    fn value(self, e: &EpisodeMetrics) -> f64 {
        match self {
            Loss::RewardDrop => e.reward,
            Loss::VelocityDrop => e.velocity,
            Loss::FallRateRise => e.fall_rate_pct,
        }
    }

    /// The loss of the means: a relative drop for reward and velocity (0 when the clean
    /// mean is 0), the difference for the fall rate.
    fn of_means(self, clean: f64, row: f64) -> f64 {
        match self {
            Loss::FallRateRise => row - clean,
            _ => drop_pct(clean, row).unwrap_or(0.0),
        }
    }

    /// The value an episode may fall to (or rise to, for falls) with loss `max` from its
    /// clean twin `c`.
    fn allowed(self, c: f64, max: f64) -> f64 {
        match self {
            Loss::FallRateRise => c + max,
            _ => c - max / 100.0 * c.abs(),
        }
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

/// `loss` of `row` against the paired `clean` episodes, at most `max`. With `alpha`, an
/// excess over `max` fails only when a one-sided Wilcoxon signed-rank test of each episode
/// against its allowed level (clean twin less `max`) gives p < alpha.
pub fn loss_bound(
    prefix: &str,
    loss: Loss,
    clean: &[EpisodeMetrics],
    row: &[EpisodeMetrics],
    max: f64,
    alpha: Option<f64>,
) -> Assertion {
    let measured =
        loss.of_means(mean(clean.iter().map(|e| loss.value(e))), mean(row.iter().map(|e| loss.value(e))));
    let mut a =
        Assertion::bound(format!("{prefix}.{}", loss.key()), measured, loss.unit(), max, Better::Lower);
    if let (Some(alpha), false) = (alpha, a.passed) {
        let p = one_sided_p(loss, clean, row, max);
        a.passed = p >= alpha;
        a.detail = format!("one-sided Wilcoxon p = {} against alpha {}", fmt(p), fmt(alpha));
        a.threshold += &format!(" (p < {})", fmt(alpha));
    }
    a
}

/// P-value of "the row is beyond the allowed level": each episode's value against its
/// allowed level, one-sided (half the two-sided p when the differences lean that way).
fn one_sided_p(loss: Loss, clean: &[EpisodeMetrics], row: &[EpisodeMetrics], max: f64) -> f64 {
    // Signed so that negative differences are the bad side for every loss.
    let sign = if loss == Loss::FallRateRise { -1.0 } else { 1.0 };
    let observed: Vec<f64> = row.iter().map(|e| sign * loss.value(e)).collect();
    let allowed: Vec<f64> = clean.iter().map(|c| sign * loss.allowed(loss.value(c), max)).collect();
    match wilcoxon_signed_rank(&observed, &allowed) {
        Some(t) if t.statistic < 0.0 => t.p_value / 2.0,
        Some(t) => 1.0 - t.p_value / 2.0,
        None => 1.0,
    }
}

/// Every episode entered safe mode at least once: measured as the share of them (%).
pub fn safe_mode(prefix: &str, row: &[EpisodeMetrics]) -> Assertion {
    let entered = row.iter().filter(|e| e.safe_mode_entries > 0).count();
    let share = 100.0 * entered as f64 / row.len().max(1) as f64;
    let mut a =
        Assertion::bound(format!("{prefix}.safe_mode"), share, "% of episodes", 100.0, Better::Higher);
    a.detail = format!("{entered} of {} episodes entered safe mode", row.len());
    a
}

/// A value that must equal `expected` (digests).
pub fn equal(name: String, measured: &str, expected: &str, detail: String) -> Assertion {
    Assertion {
        name,
        passed: measured == expected,
        measured: 0.0,
        shown: measured.into(),
        threshold: format!("= {expected}"),
        better: Better::Equal,
        detail,
        seconds: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(reward: f64, fall_rate_pct: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            reward,
            velocity: 2.0 * reward,
            fall_rate_pct,
            linf: 0.0,
            l2: 0.0,
            safe_mode_entries: 0,
            faulted_frames: None,
        }
    }

    #[test]
    fn bounds_hold_at_the_threshold_and_fail_past_it() {
        assert!(Assertion::bound("r".into(), 0.55, "", 0.55, Better::Higher).passed);
        assert!(!Assertion::bound("r".into(), 0.549, "", 0.55, Better::Higher).passed);
        assert!(Assertion::bound("f".into(), 0.5, "%", 0.5, Better::Lower).passed);
        assert!(!Assertion::bound("f".into(), 0.51, "%", 0.5, Better::Lower).passed);
        assert_eq!(Assertion::bound("f".into(), 0.5, "%", 0.5, Better::Lower).threshold, "<= 0.5000 %");
    }

    #[test]
    fn losses_are_paired_drops_and_rises() {
        let clean = [ep(1.0, 0.0), ep(1.0, 0.5)];
        let row = [ep(0.7, 1.0), ep(0.8, 1.5)];
        let drop = loss_bound("a", Loss::RewardDrop, &clean, &row, 25.001, None);
        assert!((drop.measured - 25.0).abs() < 1e-9 && drop.passed, "{drop:?}");
        assert!(!loss_bound("a", Loss::RewardDrop, &clean, &row, 24.999, None).passed);
        let rise = loss_bound("a", Loss::FallRateRise, &clean, &row, 1.0, None);
        assert!((rise.measured - 1.0).abs() < 1e-9 && rise.passed);
        assert_eq!(rise.name, "a.fall_rate_rise");
    }

    #[test]
    fn significance_forgives_noise_but_not_a_consistent_excess() {
        // Mean drop 11% against 10% allowed, episodes spread on both sides of the allowed
        // 0.9 (+0.03k and -(0.03k + 0.02)): not significant.
        let clean: Vec<_> = (0..20).map(|_| ep(1.0, 0.0)).collect();
        let noisy: Vec<_> = (1..=10)
            .flat_map(|k| [ep(0.9 + 0.03 * k as f64, 0.0), ep(0.9 - 0.03 * k as f64 - 0.02, 0.0)])
            .collect();
        let a = loss_bound("a", Loss::RewardDrop, &clean, &noisy, 10.0, Some(0.05));
        assert!(a.measured > 10.0 && a.passed, "{a:?}");
        // Every episode 12% down: significant.
        let worse: Vec<_> = (0..20).map(|k| ep(0.88 - 0.001 * k as f64, 0.0)).collect();
        let b = loss_bound("a", Loss::RewardDrop, &clean, &worse, 10.0, Some(0.05));
        assert!(!b.passed, "{b:?}");
        assert!(b.detail.contains("Wilcoxon"));
    }

    #[test]
    fn safe_mode_needs_every_episode() {
        let mut row = vec![ep(0.0, 0.0); 4];
        row.iter_mut().for_each(|e| e.safe_mode_entries = 1);
        assert!(safe_mode("f", &row).passed);
        row[2].safe_mode_entries = 0;
        let a = safe_mode("f", &row);
        assert!(!a.passed && (a.measured - 75.0).abs() < 1e-9, "{a:?}");
    }

    #[test]
    fn numbers_are_shown_readably() {
        assert_eq!(fmt(0.59481), "0.5948");
        assert_eq!(fmt(369920.0), "369920");
        assert_eq!(fmt(-12.346), "-12.35");
        assert_eq!(fmt(0.0), "0");
        assert_eq!(fmt(2.5e-5), "2.500e-5");
    }
}
