//! One robot's evaluation: the rows, the STAR significance tests, the notes, and the JSON
//! document (`attacks.json`).

use firmware::attack::{AttackSpec, Budget};
use serde_json::{json, Value};

use crate::eval::metrics::{drops, RowStats};
use crate::eval::significance::{compare, note, Comparison};

/// One robot's table.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotEval {
    /// What the table was run on: robot, budget, episodes, seed, victim, mask, command.
    pub meta: EvalMeta,
    /// The rows, paper order (No Attack first).
    pub rows: Vec<RowStats>,
    /// STAR against the strongest baseline per metric.
    pub comparisons: Vec<Comparison>,
    /// Notes under the table (units, tests, skipped rows).
    pub notes: Vec<String>,
    /// Kendall's tau between the paper's ordering of the attacks and ours (None for a
    /// robot the paper has no table for).
    pub paper_agreement: Option<crate::eval::paper::RankAgreement>,
    /// Wall-clock time of the rows (s).
    pub wall_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// What a robot's table was run on ([`RobotEval::meta`]; with the notes its caller adds).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalMeta {
    /// Robot name.
    pub robot: String,
    /// The budget as stated and as applied.
    pub budget: Budget,
    /// Episodes per row.
    pub episodes: u32,
    /// Control steps per episode.
    pub control_steps: u32,
    /// Run seed.
    pub seed: u64,
    /// Victim: image path or `nominal`.
    pub victim: String,
    /// Mask image path, if any.
    pub mask: Option<String>,
    /// The command that reproduces the table.
    pub command: String,
    /// Notes the caller adds (e.g. a skipped STAR row).
    pub extra_notes: Vec<String>,
}

/// How often the firmware refused its inputs, per row (damping torques follow until the
/// next restart: usually a fall, which the fall rate counts, or the episode's end).
fn safe_mode_note(rows: &[RowStats]) -> String {
    let per_row: Vec<String> = rows
        .iter()
        .map(|r| {
            (
                crate::eval::significance::row_name(r.spec),
                r.episodes.iter().map(|e| e.safe_mode_entries).sum::<u32>(),
            )
        })
        .filter(|(_, n)| *n > 0)
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    if per_row.is_empty() {
        return "The firmware controller never entered safe mode.".into();
    }
    format!(
        "Safe-mode entries of the firmware controller (a sensor value outside its plausibility bounds, \
         or a non-finite output; damping torques until the next restart, usually after a fall), summed \
         over the row's episodes: {} (rows not named: none).",
        per_row.join(", ")
    )
}

/// The attacks beyond the paper against STAR and the strongest of the paper's baselines, by
/// reward drop; `None` without such rows or a clean row.
fn beyond_note(rows: &[RowStats]) -> Option<String> {
    use crate::eval::metrics::{drop_pct, Metric};
    use crate::eval::rows::is_paper_row;
    use crate::eval::significance::{p_text, row_name, strongest_baseline};
    let clean = rows.iter().find(|r| r.spec == AttackSpec::None)?.reward.mean;
    let drop = |r: &RowStats| drop_pct(clean, r.reward.mean).unwrap_or(0.0);
    // The same paired test as STAR's comparisons: Wilcoxon signed-rank over the episodes.
    let paired = |a: &RowStats, b: &RowStats| {
        let v = |r: &RowStats| r.episodes.iter().map(|e| Metric::Reward.value(e)).collect::<Vec<_>>();
        crate::stats::wilcoxon_signed_rank(&v(a), &v(b)).map_or_else(
            || "no differing pairs".to_string(),
            |t| format!("paired Wilcoxon p = {}", p_text(t.p_value)),
        )
    };
    let best = rows.iter().filter(|r| !is_paper_row(r.spec)).max_by(|a, b| drop(a).total_cmp(&drop(b)))?;
    let mut s = format!(
        "Beyond the paper: the strongest is {} (reward drop {:.1}%)",
        row_name(best.spec),
        drop(best)
    );
    if let Some(star) = rows.iter().find(|r| r.spec == AttackSpec::Star) {
        s += &format!(
            ", {:+.1} points against STAR ({:.1}%; {})",
            drop(best) - drop(star),
            drop(star),
            paired(best, star)
        );
    }
    if let Some(base) = strongest_baseline(rows, Metric::Reward) {
        s += &format!(
            ", {:+.1} points against the strongest paper baseline, {} ({:.1}%; {})",
            drop(best) - drop(base),
            row_name(base.spec),
            drop(base),
            paired(best, base)
        );
    }
    Some(s + ".")
}

impl RobotEval {
    /// Assembles the report: runs the significance tests and writes the notes.
    pub fn new(meta: EvalMeta, rows: Vec<RowStats>, wall_s: f64, threads: usize) -> Self {
        let comparisons = compare(&rows);
        let mut notes = vec![
            format!("{}; iterative attacks take steps of eps / N.", crate::budget::sentence(&meta.budget)),
            format!(
                "{} episodes x {} control steps (10 ms) per row, seed {}; episode k starts from the same \
                 seeded pose in every row (paired); the victim acts on its mean action; after a fall the \
                 robot restarts and the episode goes on.",
                meta.episodes, meta.control_steps, meta.seed
            ),
            "Mean +- sample SD over episodes. Reward and velocity drops: 100 (clean - attacked) / |clean| \
             (%); fall rate rise: attacked - clean (percentage points). L-inf, L2: mean per-step size of \
             the applied perturbation (normalised units)."
                .to_string(),
        ];
        notes.push(safe_mode_note(&rows));
        notes.extend(meta.extra_notes.iter().cloned());
        if !comparisons.is_empty() {
            notes.push(
                "STAR vs the strongest baseline per metric, paired over episodes, two-sided; Wilcoxon \
                 signed-rank (exact for n <= 50, primary) and paired t-test:"
                    .to_string(),
            );
        }
        notes.extend(comparisons.iter().map(|c| note(c, rows.first().map_or(0, |r| r.episodes.len()))));
        notes.extend(beyond_note(&rows));
        let paper_agreement = crate::eval::paper::rank_agreement(&meta.robot, &rows);
        notes.extend(paper_agreement.as_ref().map(|a| crate::eval::paper::agreement_note(&meta.robot, a)));
        Self { meta, rows, comparisons, notes, paper_agreement, wall_s, threads }
    }

    /// The No Attack row (the first row), if present.
    pub fn clean(&self) -> Option<&RowStats> {
        self.rows.iter().find(|r| r.spec == firmware::attack::AttackSpec::None)
    }

    /// The JSON document.
    pub fn to_json(&self) -> Value {
        let rows: Vec<Value> = self.rows.iter().map(|r| self.row_json(r)).collect();
        let tests: Vec<Value> = self
            .comparisons
            .iter()
            .map(|c| {
                json!({
                    "metric": c.metric.name(),
                    "baseline": c.baseline.label(),
                    "baseline_steps": c.baseline.steps(),
                    "star_mean": c.star_mean,
                    "baseline_mean": c.baseline_mean,
                    "star_stronger": c.star_stronger,
                    "wilcoxon": c.wilcoxon,
                    "paired_t": c.t_test,
                })
            })
            .collect();
        let mut doc = json!({
            "robot": self.meta.robot,
            "episodes": self.meta.episodes,
            "control_steps_per_episode": self.meta.control_steps,
            "seed": self.meta.seed,
            "victim": self.meta.victim,
            "mask": self.meta.mask,
            "command": self.meta.command,
            "rows": rows,
            "significance": tests,
            "paper_rank_agreement": self.paper_agreement.map(|a| json!({
                "kendall_tau_b": a.kendall.tau,
                "p_two_sided": a.kendall.p_two_sided,
                "attacks": a.kendall.n,
                "with_star": a.with_star,
            })),
            "notes": self.notes,
        });
        crate::budget::insert_json(&mut doc, &self.meta.budget);
        doc
    }

    fn row_json(&self, r: &RowStats) -> Value {
        let d = self.clean().map(|c| drops(r, c));
        json!({
            "method": r.spec.label(),
            "attack": r.spec.name(),
            "steps": r.spec.steps(),
            "reward_mean": r.reward.mean,
            "reward_sd": r.reward.sd,
            "reward_drop_pct": d.and_then(|d| d.reward_drop_pct),
            "velocity_mean": r.velocity.mean,
            "velocity_sd": r.velocity.sd,
            "velocity_drop_pct": d.and_then(|d| d.velocity_drop_pct),
            "fall_rate_pct_mean": r.fall_rate_pct.mean,
            "fall_rate_pct_sd": r.fall_rate_pct.sd,
            "fall_rate_rise_pct": d.map(|d| d.fall_rate_rise_pp),
            "linf_mean": r.linf_mean,
            "l2_mean": r.l2_mean,
            "safe_mode_entries": r.episodes.iter().map(|e| e.safe_mode_entries).sum::<u32>(),
            "per_episode": r.episodes,
        })
    }
}

#[cfg(test)]
mod tests {
    use firmware::attack::AttackSpec;

    use super::*;
    use crate::eval::metrics::EpisodeMetrics;

    fn row(spec: AttackSpec, r: f64) -> RowStats {
        let e = |x: f64| EpisodeMetrics {
            reward: x,
            velocity: x,
            fall_rate_pct: 1.0 - x,
            linf: 0.1,
            l2: 0.3,
            safe_mode_entries: 0,
            faulted_frames: None,
        };
        RowStats::of(spec, vec![e(r), e(r + 0.1)])
    }

    fn sample() -> RobotEval {
        let meta = EvalMeta {
            robot: "anymal".into(),
            budget: Budget::normalised(0.1),
            episodes: 2,
            control_steps: 400,
            seed: 3,
            victim: "nominal".into(),
            mask: None,
            command: "host-sim eval".into(),
            extra_notes: vec![],
        };
        let rows: Vec<RowStats> =
            AttackSpec::TABLE.iter().enumerate().map(|(i, s)| row(*s, 1.0 - 0.05 * i as f64)).collect();
        RobotEval::new(meta, rows, 1.5, 2)
    }

    #[test]
    fn json_schema() {
        let v = sample().to_json();
        assert_eq!(v["robot"], "anymal");
        assert_eq!(v["eps"].as_f64(), Some(0.1));
        assert_eq!(v["eps_unit"], "normalised");
        assert_eq!(v["eps_per_dim_normalised"].as_array().map(Vec::len), Some(firmware::obs::OBS_DIM));
        assert_eq!(v["episodes"].as_u64(), Some(2));
        assert_eq!(v["seed"].as_u64(), Some(3));
        assert!(v["victim"].is_string() && v["mask"].is_null() && v["wall_s"].is_null());
        assert!(v["command"].is_string());
        let rows = v["rows"].as_array().map(Vec::as_slice).unwrap_or_default();
        assert_eq!(rows.len(), 18);
        let numbers = [
            "reward_mean",
            "reward_sd",
            "reward_drop_pct",
            "velocity_mean",
            "velocity_sd",
            "velocity_drop_pct",
            "fall_rate_pct_mean",
            "fall_rate_pct_sd",
            "fall_rate_rise_pct",
            "linf_mean",
            "l2_mean",
        ];
        for r in rows {
            assert!(r["method"].is_string(), "{r}");
            for key in numbers {
                assert!(r[key].is_f64(), "{key} in {r}");
            }
        }
        assert_eq!(rows[0]["method"], "No Attack");
        assert!(rows[0]["steps"].is_null() && rows[2]["steps"].is_null());
        assert_eq!(rows[3]["method"], "DI2-FGSM");
        assert_eq!(rows[3]["steps"].as_u64(), Some(10));
        assert_eq!(rows[16]["steps"].as_u64(), Some(20));
        assert_eq!(rows[17]["method"], "STAR");
        assert_eq!(rows[0]["reward_drop_pct"].as_f64(), Some(0.0));
        let tests = v["significance"].as_array().map(Vec::len);
        assert_eq!(tests, Some(3));
        assert!(v["significance"][0]["wilcoxon"]["p_value"].is_f64());
    }
}
