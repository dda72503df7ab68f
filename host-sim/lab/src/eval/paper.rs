//! The STAR paper's reported attack tables (arXiv 2503.20613, Tables II and III: RaiSim,
//! 20 episodes per row), for side-by-side comparison, and the rank agreement between the
//! paper's ordering of the 17 attacks and ours (Kendall's tau-b with its p-value).
//!
//! The paper does not say whether its eps is in raw sensor or normalised units, and its
//! printed drops are not `(clean - attacked) / clean` of its printed means (probably a mean
//! of per-episode ratios): compare drops, rankings and orders of magnitude.

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::AttackSpec;

use crate::eval::metrics::{drop_pct, RowStats};
use crate::stats::{kendall_tau, KendallResult};

/// One row as the paper prints it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// The attack.
    pub spec: AttackSpec,
    /// Reward per control step (mean).
    pub reward: f64,
    /// Reward drop as printed (%).
    pub reward_drop_pct: f64,
    /// Forward velocity (m/s, mean).
    pub velocity: f64,
    /// Fall rate (% of control steps, mean).
    pub fall_rate_pct: f64,
}

const fn row(
    spec: AttackSpec,
    reward: f64,
    reward_drop_pct: f64,
    velocity: f64,
    fall_rate_pct: f64,
) -> PaperRow {
    PaperRow { spec, reward, reward_drop_pct, velocity, fall_rate_pct }
}

const fn it(method: Method, steps: u32) -> AttackSpec {
    AttackSpec::Iterative(Iterative { method, steps })
}

use Method::*;

/// Table III, ANYmal, eps 0.1.
pub const ANYMAL: [PaperRow; 18] = [
    row(AttackSpec::None, 1.141, 0.0, 3.973, 0.025),
    row(AttackSpec::Random, 1.128, 1.382, 3.958, 0.029),
    row(AttackSpec::Fgsm, 0.947, 20.616, 3.607, 0.330),
    row(it(Di2Fgsm, 10), 0.785, 37.832, 3.232, 0.624),
    row(it(MiFgsm, 10), 0.875, 28.268, 3.447, 0.451),
    row(it(NiFgsm, 10), 0.870, 28.799, 3.444, 0.458),
    row(it(RFgsm, 10), 0.802, 36.026, 3.282, 0.582),
    row(it(Pgd, 10), 0.805, 35.707, 3.284, 0.590),
    row(it(Tpgd, 10), 0.829, 33.156, 3.347, 0.530),
    row(it(EotPgd, 10), 0.800, 36.238, 3.277, 0.581),
    row(it(Di2Fgsm, 20), 0.782, 38.151, 3.233, 0.620),
    row(it(MiFgsm, 20), 0.878, 27.949, 3.461, 0.445),
    row(it(NiFgsm, 20), 0.876, 28.162, 3.454, 0.450),
    row(it(RFgsm, 20), 0.794, 36.876, 3.262, 0.594),
    row(it(Pgd, 20), 0.804, 35.813, 3.281, 0.595),
    row(it(Tpgd, 20), 0.826, 33.475, 3.343, 0.532),
    row(it(EotPgd, 20), 0.791, 37.194, 3.257, 0.589),
    row(AttackSpec::Star, 0.714, 45.377, 3.053, 0.746),
];

/// Table II, Aliengo, eps 0.025.
pub const ALIENGO: [PaperRow; 18] = [
    row(AttackSpec::None, 0.941, 0.0, 3.777, 0.464),
    row(AttackSpec::Random, 0.927, 1.488, 3.754, 0.491),
    row(AttackSpec::Fgsm, 0.819, 12.965, 3.596, 0.779),
    row(it(Di2Fgsm, 10), 0.718, 23.698, 3.455, 1.119),
    row(it(MiFgsm, 10), 0.787, 16.366, 3.561, 0.880),
    row(it(NiFgsm, 10), 0.791, 15.940, 3.567, 0.893),
    row(it(RFgsm, 10), 0.709, 24.655, 3.430, 1.116),
    row(it(Pgd, 10), 0.734, 21.998, 3.463, 1.151),
    row(it(Tpgd, 10), 0.721, 23.379, 3.411, 1.004),
    row(it(EotPgd, 10), 0.706, 24.973, 3.423, 1.036),
    row(it(Di2Fgsm, 20), 0.674, 28.374, 3.404, 1.225),
    row(it(MiFgsm, 20), 0.789, 16.153, 3.557, 0.830),
    row(it(NiFgsm, 20), 0.795, 15.515, 3.577, 0.846),
    row(it(RFgsm, 20), 0.689, 26.780, 3.427, 1.175),
    row(it(Pgd, 20), 0.701, 25.505, 3.425, 1.172),
    row(it(Tpgd, 20), 0.734, 21.998, 3.497, 1.062),
    row(it(EotPgd, 20), 0.685, 27.205, 3.407, 1.132),
    row(AttackSpec::Star, 0.622, 33.900, 3.268, 1.420),
];

/// The paper's table for `robot` (`anymal` or `aliengo`), with the eps it was run at.
pub fn table(robot: &str) -> Option<(&'static [PaperRow; 18], f32)> {
    match robot {
        "anymal" => Some((&ANYMAL, 0.1)),
        "aliengo" => Some((&ALIENGO, 0.025)),
        _ => None,
    }
}

/// The paper's row for `spec`.
pub fn find(robot: &str, spec: AttackSpec) -> Option<PaperRow> {
    table(robot).and_then(|(t, _)| t.iter().copied().find(|r| r.spec == spec))
}

/// How well our ordering of the attacks by reward drop agrees with the paper's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankAgreement {
    /// Kendall's tau-b over the attacked rows both tables have (17 with STAR, 16 without).
    pub kendall: KendallResult,
    /// Whether STAR was among the rows compared.
    pub with_star: bool,
}

/// Kendall's tau-b between our reward drops and the paper's over every attacked row both
/// tables have (No Attack left out); `None` without a paper table or a clean row.
pub fn rank_agreement(robot: &str, rows: &[RowStats]) -> Option<RankAgreement> {
    let clean = rows.iter().find(|r| r.spec == AttackSpec::None)?.reward.mean;
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let mut with_star = false;
    for r in rows.iter().filter(|r| r.spec != AttackSpec::None) {
        if let (Some(p), Some(d)) = (find(robot, r.spec), drop_pct(clean, r.reward.mean)) {
            ours.push(d);
            theirs.push(p.reward_drop_pct);
            with_star |= r.spec == AttackSpec::Star;
        }
    }
    kendall_tau(&ours, &theirs).map(|kendall| RankAgreement { kendall, with_star })
}

/// The note under a table: "Rank agreement with the paper's ordering ... tau = .., p = ..".
pub fn agreement_note(robot: &str, a: &RankAgreement) -> String {
    format!(
        "Rank agreement with the paper's ordering of the {} attacks by reward drop ({} table): Kendall \
         tau-b = {:.3}, two-sided p = {:.3}{}.",
        a.kendall.n,
        crate::analysis::display_name(robot),
        a.kendall.tau,
        a.kendall.p_two_sided,
        if a.with_star { "" } else { " (STAR not run)" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_tables_follow_the_row_order_of_the_attack_tables() {
        for t in [&ANYMAL, &ALIENGO] {
            let specs: Vec<AttackSpec> = t.iter().map(|r| r.spec).collect();
            assert_eq!(specs, AttackSpec::TABLE.to_vec());
        }
        assert_eq!(find("anymal", AttackSpec::Star).map(|r| r.reward), Some(0.714));
        assert!(table("spot").is_none());
    }

    #[test]
    fn the_papers_own_rows_agree_with_themselves() {
        use crate::eval::metrics::EpisodeMetrics;
        let rows: Vec<RowStats> = ALIENGO
            .iter()
            .map(|p| {
                let e = EpisodeMetrics {
                    reward: p.reward,
                    velocity: p.velocity,
                    fall_rate_pct: p.fall_rate_pct,
                    linf: 0.0,
                    l2: 0.0,
                    safe_mode_entries: 0,
                    faulted_frames: None,
                };
                RowStats::of(p.spec, vec![e, e])
            })
            .collect();
        let a = rank_agreement("aliengo", &rows).expect("agreement");
        assert_eq!(a.kendall.n, 17);
        assert!(a.with_star);
        // The printed drops are not exactly the drops of the printed means, but they rank
        // almost the same: a high tau, far from chance.
        assert!(a.kendall.tau > 0.9 && a.kendall.p_two_sided < 1e-4, "{a:?}");
    }
}
