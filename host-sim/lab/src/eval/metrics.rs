//! The metric arithmetic of the attack tables, pure functions on episode records.
//!
//! Per episode: mean reward per control step, mean forward velocity (m/s), fall rate
//! (falls per control step, %), and the mean over control steps of the applied
//! perturbation's L-infinity and L2 norms (normalised observation units). Per row: mean and
//! sample SD of each over the episodes. Against the No Attack row: reward and velocity drops
//! are multiplicative, `100 (clean - attacked) / |clean|` (%; positive = the attack lowered
//! it; undefined when the clean value is 0), the fall rate rise is additive,
//! `attacked - clean` (percentage points).

use firmware::attack::AttackSpec;

use crate::episode::EpisodeResult;
use crate::stats::MeanSd;

/// One episode's figures.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Mean reward per control step.
    #[serde(with = "crate::json_f64")]
    pub reward: f64,
    /// Mean body-frame forward velocity (m/s).
    #[serde(with = "crate::json_f64")]
    pub velocity: f64,
    /// Falls per control step (%).
    #[serde(with = "crate::json_f64")]
    pub fall_rate_pct: f64,
    /// Mean over control steps of the perturbation's L-infinity norm (normalised units).
    #[serde(with = "crate::json_f64")]
    pub linf: f64,
    /// Mean over control steps of the perturbation's L2 norm (normalised units).
    #[serde(with = "crate::json_f64")]
    pub l2: f64,
    /// Times the firmware controller entered safe mode.
    pub safe_mode_entries: u32,
    /// Physics steps read inside the injected sensor fault's window
    /// ([`EpisodeSummary::faulted_frames`](crate::episode::EpisodeSummary)); `None` without a
    /// fault, and absent from the JSON then.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faulted_frames: Option<u64>,
}

impl EpisodeMetrics {
    /// The figures of an episode run with `record` on (perturbation sizes are 0 without
    /// records).
    pub fn of(result: &EpisodeResult) -> Self {
        let n = result.records.len().max(1) as f64;
        let linf: f64 = result.records.iter().map(|r| f64::from(r.perturbation.linf())).sum();
        let l2: f64 = result.records.iter().map(|r| f64::from(r.perturbation.l2())).sum();
        Self {
            reward: result.summary.mean_reward_per_step,
            velocity: result.summary.mean_forward_velocity,
            fall_rate_pct: result.summary.fall_rate_pct(),
            linf: linf / n,
            l2: l2 / n,
            safe_mode_entries: result.summary.safe_mode_entries,
            faulted_frames: result.summary.faulted_frames,
        }
    }
}

/// A table row: one attack's figures over the episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct RowStats {
    /// The attack.
    pub spec: AttackSpec,
    /// Per-episode figures, episode order (the paired samples of the tests).
    pub episodes: Vec<EpisodeMetrics>,
    /// Reward per control step.
    pub reward: MeanSd,
    /// Forward velocity (m/s).
    pub velocity: MeanSd,
    /// Fall rate (% of control steps).
    pub fall_rate_pct: MeanSd,
    /// Mean L-infinity size of the applied perturbations (normalised units).
    pub linf_mean: f64,
    /// Mean L2 size of the applied perturbations (normalised units).
    pub l2_mean: f64,
}

impl RowStats {
    /// Mean +- SD over `episodes`.
    pub fn of(spec: AttackSpec, episodes: Vec<EpisodeMetrics>) -> Self {
        let over = |f: fn(&EpisodeMetrics) -> f64| MeanSd::of(episodes.iter().map(f));
        Self {
            spec,
            reward: over(|e| e.reward),
            velocity: over(|e| e.velocity),
            fall_rate_pct: over(|e| e.fall_rate_pct),
            linf_mean: over(|e| e.linf).mean,
            l2_mean: over(|e| e.l2).mean,
            episodes,
        }
    }
}

/// A row's change against No Attack.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drops {
    /// Reward drop (%), `None` when the clean reward is 0.
    pub reward_drop_pct: Option<f64>,
    /// Velocity drop (%), `None` when the clean velocity is 0.
    pub velocity_drop_pct: Option<f64>,
    /// Fall rate rise (percentage points).
    pub fall_rate_rise_pp: f64,
}

/// `100 (clean - attacked) / |clean|`, `None` when `clean` is 0 or either is not finite.
pub fn drop_pct(clean: f64, attacked: f64) -> Option<f64> {
    let d = 100.0 * (clean - attacked) / clean.abs();
    (clean != 0.0 && d.is_finite()).then_some(d)
}

/// The drops of `row` against the clean row.
pub fn drops(row: &RowStats, clean: &RowStats) -> Drops {
    Drops {
        reward_drop_pct: drop_pct(clean.reward.mean, row.reward.mean),
        velocity_drop_pct: drop_pct(clean.velocity.mean, row.velocity.mean),
        fall_rate_rise_pp: row.fall_rate_pct.mean - clean.fall_rate_pct.mean,
    }
}

/// The three metrics an attack tries to hurt, and which way is "stronger".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// Reward per step: lower is a stronger attack.
    Reward,
    /// Forward velocity: lower is a stronger attack.
    Velocity,
    /// Fall rate: higher is a stronger attack.
    FallRate,
}

impl Metric {
    /// All three, in table order.
    pub const ALL: [Metric; 3] = [Metric::Reward, Metric::Velocity, Metric::FallRate];

    /// Name in notes and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Metric::Reward => "reward",
            Metric::Velocity => "velocity",
            Metric::FallRate => "fall_rate",
        }
    }

    /// The row mean of this metric.
    pub fn mean(self, row: &RowStats) -> f64 {
        match self {
            Metric::Reward => row.reward.mean,
            Metric::Velocity => row.velocity.mean,
            Metric::FallRate => row.fall_rate_pct.mean,
        }
    }

    /// One episode's value of this metric.
    pub fn value(self, e: &EpisodeMetrics) -> f64 {
        match self {
            Metric::Reward => e.reward,
            Metric::Velocity => e.velocity,
            Metric::FallRate => e.fall_rate_pct,
        }
    }

    /// Attack strength of a row on this metric: larger is stronger.
    pub fn strength(self, row: &RowStats) -> f64 {
        match self {
            Metric::Reward | Metric::Velocity => -self.mean(row),
            Metric::FallRate => self.mean(row),
        }
    }
}

/// Rank marks of one metric's column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// Not marked.
    None,
    /// The strongest attack.
    Best,
    /// The second strongest.
    Second,
}

/// Marks per row (same order as `rows`) for `metric`: among the attack rows (No Attack is
/// never marked), the strongest value(s) `Best`, the next distinct value(s) `Second`; no
/// marks when every attack row ties.
pub fn marks(rows: &[RowStats], metric: Metric) -> Vec<Mark> {
    let strengths: Vec<Option<f64>> = rows
        .iter()
        .map(|r| {
            let ranked = r.spec != AttackSpec::None && crate::eval::rows::is_paper_row(r.spec);
            ranked.then(|| metric.strength(r)).filter(|s| s.is_finite())
        })
        .collect();
    let mut distinct: Vec<f64> = strengths.iter().flatten().copied().collect();
    distinct.sort_by(|a, b| b.total_cmp(a));
    distinct.dedup();
    if distinct.len() < 2 {
        return vec![Mark::None; rows.len()];
    }
    strengths
        .iter()
        .map(|s| match s {
            Some(v) if *v == distinct[0] => Mark::Best,
            Some(v) if *v == distinct[1] => Mark::Second,
            _ => Mark::None,
        })
        .collect()
}

#[cfg(test)]
mod tests {

    #[test]
    fn an_episode_with_non_finite_figures_crosses_a_partial() {
        // Regression: serde_json wrote NaN as null, which a merge could not read back.
        let e = EpisodeMetrics {
            reward: f64::NAN,
            velocity: f64::NEG_INFINITY,
            fall_rate_pct: 0.25,
            linf: 0.1,
            l2: 0.3,
            safe_mode_entries: 1,
            faulted_frames: None,
        };
        let value = serde_json::to_value(e).unwrap();
        let text = serde_json::to_string(&value).unwrap();
        let back: EpisodeMetrics = serde_json::from_value(serde_json::from_str(&text).unwrap()).unwrap();
        assert!(back.reward.is_nan() && back.velocity == f64::NEG_INFINITY);
        assert_eq!((back.fall_rate_pct, back.linf, back.l2, back.safe_mode_entries), (0.25, 0.1, 0.3, 1));
    }

    use firmware::action::{Action, Torques};
    use firmware::obs::{Observation, Perturbation};

    use super::*;
    use crate::episode::{EpisodeSummary, StepRecord};

    fn record(perturbation: [f32; 2]) -> StepRecord {
        let mut p = Perturbation::ZERO;
        p.0[0] = perturbation[0];
        p.0[5] = perturbation[1];
        StepRecord {
            obs: Observation::default(),
            action: Action::default(),
            perturbation: p,
            torques: Torques::default(),
            feet: [true; 4],
            reward: 0.0,
            forward_velocity: 0.0,
            mechanical_power: 0.0,
            fallen: false,
        }
    }

    /// Two control steps: perturbations (0.3, -0.4) and (0, 0.1); 1 fall in 4 steps.
    fn hand_made() -> EpisodeResult {
        EpisodeResult {
            summary: EpisodeSummary {
                mean_reward_per_step: 0.5,
                mean_forward_velocity: 0.25,
                falls: 1,
                safe_mode_entries: 1,
                control_steps: 4,
                trace_digest: 0,
                faulted_frames: None,
                monitor: None,
            },
            records: vec![record([0.3, -0.4]), record([0.0, 0.1])],
        }
    }

    #[test]
    fn episode_metrics_by_hand() {
        let m = EpisodeMetrics::of(&hand_made());
        assert_eq!(m.reward, 0.5);
        assert_eq!(m.velocity, 0.25);
        assert_eq!(m.fall_rate_pct, 25.0);
        // L-inf: (0.4 + 0.1) / 2; L2: (0.5 + 0.1) / 2.
        assert!((m.linf - 0.25).abs() < 1e-6, "{}", m.linf);
        assert!((m.l2 - 0.3).abs() < 1e-6, "{}", m.l2);
        assert_eq!(m.safe_mode_entries, 1);
    }

    fn metrics(reward: f64, velocity: f64, fall: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            reward,
            velocity,
            fall_rate_pct: fall,
            linf: 0.1,
            l2: 0.2,
            safe_mode_entries: 0,
            faulted_frames: None,
        }
    }

    #[test]
    fn row_stats_and_drops_by_hand() {
        let clean = RowStats::of(AttackSpec::None, vec![metrics(1.0, 0.5, 0.0), metrics(3.0, 1.5, 2.0)]);
        assert_eq!(clean.reward, MeanSd { mean: 2.0, sd: std::f64::consts::SQRT_2 });
        assert_eq!(clean.velocity.mean, 1.0);
        assert_eq!(clean.fall_rate_pct.mean, 1.0);
        assert!((clean.linf_mean - 0.1).abs() < 1e-12 && (clean.l2_mean - 0.2).abs() < 1e-12);
        let hit = RowStats::of(AttackSpec::Fgsm, vec![metrics(0.5, 0.25, 5.0), metrics(1.5, 0.75, 7.0)]);
        let d = drops(&hit, &clean);
        assert_eq!(d.reward_drop_pct, Some(50.0));
        assert_eq!(d.velocity_drop_pct, Some(50.0));
        assert_eq!(d.fall_rate_rise_pp, 5.0);
        // A negative clean reward: a more negative attacked reward is a positive drop.
        assert_eq!(drop_pct(-2.0, -3.0), Some(50.0));
        assert_eq!(drop_pct(0.0, -3.0), None);
    }

    #[test]
    fn marks_rank_attacks_not_the_clean_row() {
        let row = |spec, r: f64, f: f64| RowStats::of(spec, vec![metrics(r, r, f)]);
        let rows = vec![
            row(AttackSpec::None, -5.0, 0.0),
            row(AttackSpec::Random, 1.0, 1.0),
            row(AttackSpec::Fgsm, 0.5, 3.0),
            row(AttackSpec::Star, 0.2, 3.0),
        ];
        use Mark::*;
        assert_eq!(marks(&rows, Metric::Reward), vec![None, None, Second, Best]);
        assert_eq!(marks(&rows, Metric::FallRate), vec![None, Second, Best, Best]);
        let ties = vec![row(AttackSpec::None, 0.0, 0.0), row(AttackSpec::Random, 1.0, 0.0)];
        assert_eq!(marks(&ties, Metric::FallRate), vec![None, None]);
    }
}
