//! STAR against the strongest baseline on each metric: paired tests over the episodes
//! (episode k of every row starts from the same seeded pose, so rows are paired samples).
//! Both the Wilcoxon signed-rank test (the primary test: no normality assumption; exact
//! null distribution up to 50 non-zero differences, the common 20-episode case, normal
//! approximation above) and the paired t-test are reported, two-sided.

use firmware::attack::AttackSpec;

use crate::eval::metrics::{Metric, RowStats};
use crate::stats::{paired_t_test, wilcoxon_signed_rank, TestResult};

/// One metric's comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The metric.
    pub metric: Metric,
    /// The strongest baseline on it (label, steps).
    pub baseline: AttackSpec,
    /// STAR's row mean.
    pub star_mean: f64,
    /// The baseline's row mean.
    pub baseline_mean: f64,
    /// Whether STAR's mean is a stronger attack than the baseline's.
    pub star_stronger: bool,
    /// Wilcoxon signed-rank test of STAR - baseline (`None`: every pair equal).
    pub wilcoxon: Option<TestResult>,
    /// Paired t-test of STAR - baseline (`None`: fewer than two episodes).
    pub t_test: Option<TestResult>,
}

/// The strongest row on `metric` among the baselines (neither No Attack nor STAR); the
/// first in table order on ties.
pub fn strongest_baseline(rows: &[RowStats], metric: Metric) -> Option<&RowStats> {
    let baselines = rows.iter().filter(|r| crate::eval::rows::is_paper_row(r.spec));
    baselines.filter(|r| !matches!(r.spec, AttackSpec::None | AttackSpec::Star)).fold(None, |best, r| {
        match best {
            Some(b) if metric.strength(b) >= metric.strength(r) => Some(b),
            _ => Some(r),
        }
    })
}

/// STAR against the strongest baseline on each metric; empty without a STAR row.
pub fn compare(rows: &[RowStats]) -> Vec<Comparison> {
    let Some(star) = rows.iter().find(|r| r.spec == AttackSpec::Star) else {
        return Vec::new();
    };
    Metric::ALL
        .iter()
        .filter_map(|&metric| {
            let base = strongest_baseline(rows, metric)?;
            let a: Vec<f64> = star.episodes.iter().map(|e| metric.value(e)).collect();
            let b: Vec<f64> = base.episodes.iter().map(|e| metric.value(e)).collect();
            Some(Comparison {
                metric,
                baseline: base.spec,
                star_mean: metric.mean(star),
                baseline_mean: metric.mean(base),
                star_stronger: metric.strength(star) > metric.strength(base),
                wilcoxon: wilcoxon_signed_rank(&a, &b),
                t_test: paired_t_test(&a, &b),
            })
        })
        .collect()
}

/// `label` or `label-N` for an iterative attack.
pub fn row_name(spec: AttackSpec) -> String {
    match spec.steps() {
        Some(n) => format!("{}-{n}", spec.label()),
        None => spec.label().to_string(),
    }
}

fn test_text(name: &str, t: Option<TestResult>) -> String {
    match t {
        Some(t) => format!("{name} = {:.3}, p = {}", t.statistic, p_text(t.p_value)),
        None => format!("{name}: n/a (no differing pairs)"),
    }
}

/// A p-value with 3 significant digits (`1.23e-5` below 0.001).
pub(crate) fn p_text(p: f64) -> String {
    if p >= 0.001 {
        format!("{p:.3}")
    } else {
        format!("{p:.2e}")
    }
}

/// One line of the table notes.
pub fn note(c: &Comparison, episodes: usize) -> String {
    let verdict = if c.star_stronger {
        "stronger"
    } else if c.star_mean == c.baseline_mean {
        "tied"
    } else {
        "weaker"
    };
    format!(
        "{}: STAR {:.4} vs strongest baseline {} {:.4} (STAR {verdict}); paired over {episodes} episodes: \
         Wilcoxon signed-rank {}; paired t-test {}",
        c.metric.name(),
        c.star_mean,
        row_name(c.baseline),
        c.baseline_mean,
        test_text("z", c.wilcoxon),
        test_text("t", c.t_test),
    )
}

#[cfg(test)]
mod tests {
    use firmware::attack::iterative::{Iterative, Method};

    use super::*;
    use crate::eval::metrics::EpisodeMetrics;

    fn row(spec: AttackSpec, rewards: &[f64]) -> RowStats {
        let eps = rewards
            .iter()
            .map(|&r| EpisodeMetrics {
                reward: r,
                velocity: r,
                fall_rate_pct: -r,
                linf: 0.0,
                l2: 0.0,
                safe_mode_entries: 0,
                faulted_frames: None,
            })
            .collect();
        RowStats::of(spec, eps)
    }

    #[test]
    fn star_against_the_strongest_baseline() {
        let pgd = AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 20 });
        let rows = vec![
            row(AttackSpec::None, &[5.0, 5.0, 5.0]),
            row(AttackSpec::Fgsm, &[3.0, 3.1, 2.9]),
            row(pgd, &[2.0, 2.2, 1.9]),
            row(AttackSpec::Star, &[1.0, 1.1, 0.8]),
        ];
        let cs = compare(&rows);
        assert_eq!(cs.len(), 3);
        for c in &cs {
            assert_eq!(c.baseline, pgd);
            assert!(c.star_stronger);
            assert!(c.t_test.is_some_and(|t| t.p_value < 0.05));
            assert!(c.wilcoxon.is_some());
        }
        assert!(note(&cs[0], 3).contains("PGD-20") && note(&cs[0], 3).contains("STAR stronger"));
        assert!(compare(&rows[..3]).is_empty());
    }
}
