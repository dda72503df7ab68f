//! The attack table in the paper's layout (method, steps, reward, velocity, fall rate, with
//! the drops against No Attack), plus the perturbation sizes: as terminal text, markdown
//! (best attack in bold, second underlined) and CSV.

use std::fmt::Write as _;

use firmware::attack::AttackSpec;

use crate::eval::metrics::{drops, marks, Drops, Mark, Metric, RowStats};
use crate::eval::report::RobotEval;
use crate::stats::MeanSd;

const HEADERS: [&str; 10] = [
    "Method",
    "Steps",
    "Reward",
    "Reward drop (%)",
    "Velocity (m/s)",
    "Velocity drop (%)",
    "Fall rate (%)",
    "Fall rise (pp)",
    "L-inf",
    "L2",
];

/// One row's cells (unmarked) and the marks of its three metric columns.
struct Cells {
    text: [String; 10],
    marks: [Mark; 3],
}

fn mean_sd(m: &MeanSd) -> String {
    format!("{:.4} ± {:.4}", m.mean, m.sd)
}

fn opt(v: Option<f64>, digits: usize, clean_row: bool) -> String {
    match v {
        Some(v) => format!("{v:.digits$}"),
        None if clean_row => "-".to_string(),
        None => "n/a".to_string(),
    }
}

fn cells(eval: &RobotEval) -> Vec<Cells> {
    let by_metric: Vec<Vec<Mark>> = Metric::ALL.iter().map(|m| marks(&eval.rows, *m)).collect();
    eval.rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            // No drops shown on the clean row itself (the paper's "-").
            let d = eval.clean().filter(|_| r.spec != AttackSpec::None).map(|c| drops(r, c));
            Cells { text: row_text(r, d), marks: [by_metric[0][i], by_metric[1][i], by_metric[2][i]] }
        })
        .collect()
}

fn row_text(r: &RowStats, d: Option<Drops>) -> [String; 10] {
    let clean = r.spec == AttackSpec::None;
    [
        r.spec.label().to_string(),
        r.spec.steps().map_or_else(|| "-".to_string(), |n| n.to_string()),
        mean_sd(&r.reward),
        opt(d.and_then(|d| d.reward_drop_pct), 1, clean),
        mean_sd(&r.velocity),
        opt(d.and_then(|d| d.velocity_drop_pct), 1, clean),
        format!("{:.2} ± {:.2}", r.fall_rate_pct.mean, r.fall_rate_pct.sd),
        opt(d.map(|d| d.fall_rate_rise_pp), 2, clean),
        format!("{:.4}", r.linf_mean),
        format!("{:.4}", r.l2_mean),
    ]
}

/// The first row beyond the paper's 18, if any.
fn first_beyond(eval: &RobotEval) -> Option<AttackSpec> {
    eval.rows.iter().map(|r| r.spec).find(|s| !crate::eval::rows::is_paper_row(*s))
}

/// The metric (0 reward, 1 velocity, 2 fall rate) a column is ranked by, if any.
fn column_metric(col: usize) -> Option<usize> {
    match col {
        2..=7 => Some((col - 2) / 2),
        _ => None,
    }
}

fn title(eval: &RobotEval) -> String {
    format!(
        "{}: attacks on the victim ({}), eps = {} ({} units, L-inf per dimension), \
         {} episodes x {} control steps, seed {}",
        eval.meta.robot,
        eval.meta.victim,
        eval.meta.budget.stated,
        eval.meta.budget.unit.name(),
        eval.meta.episodes,
        eval.meta.control_steps,
        eval.meta.seed
    )
}

/// The table as aligned terminal text; `*` marks the strongest attack per metric, `+` the
/// second.
pub fn terminal(eval: &RobotEval) -> String {
    let rows = cells(eval);
    let marked: Vec<Vec<String>> = rows
        .iter()
        .map(|c| {
            (0..10)
                .map(|col| {
                    let suffix = match column_metric(col).map(|m| c.marks[m]) {
                        Some(Mark::Best) => "*",
                        Some(Mark::Second) => "+",
                        _ => "",
                    };
                    format!("{}{suffix}", c.text[col])
                })
                .collect()
        })
        .collect();
    let width = |col: usize| {
        marked.iter().map(|r| r[col].chars().count()).chain([HEADERS[col].len()]).max().unwrap_or(0)
    };
    let widths: Vec<usize> = (0..10).map(width).collect();
    let line = |cells: &[String]| {
        let parts: Vec<String> = cells.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect();
        format!("{}\n", parts.join("  ").trim_end())
    };
    let mut s = format!("{}\n", title(eval));
    s.push_str(&line(&HEADERS.map(String::from)));
    for (r, row) in marked.iter().zip(&eval.rows) {
        if Some(row.spec) == first_beyond(eval) {
            s.push_str("-- beyond the paper (not ranked) --\n");
        }
        s.push_str(&line(r));
    }
    s.push_str("(* strongest of the paper's attacks on the metric, + second)\n");
    eval.notes.iter().for_each(|n| {
        let _ = writeln!(s, "- {n}");
    });
    let _ =
        writeln!(s, "- {} rows in {:.1} s wall ({} threads).", eval.rows.len(), eval.wall_s, eval.threads);
    s
}

/// Our rows beside the paper's (reward, its drop, velocity, fall rate), for a robot the
/// paper has a table for; empty otherwise.
pub fn paper_markdown(eval: &RobotEval) -> String {
    let Some((_, paper_eps)) = crate::eval::paper::table(&eval.meta.robot) else {
        return String::new();
    };
    let mut s = format!(
        "\n#### Beside the paper (its eps {paper_eps}, unit unstated; ours {})\n\n\
         | Method | Steps | Reward, ours | Reward, paper | Drop (%), ours | Drop (%), paper | Velocity, ours | Velocity, paper | Fall rate (%), ours | Fall rate (%), paper |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        crate::budget::short(&eval.meta.budget)
    );
    let clean = eval.clean().map(|c| c.reward.mean);
    for r in &eval.rows {
        let Some(p) = crate::eval::paper::find(&eval.meta.robot, r.spec) else { continue };
        let drop = clean.and_then(|c| crate::eval::metrics::drop_pct(c, r.reward.mean));
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.3} | {} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.spec.label(),
            r.spec.steps().map_or_else(|| "-".to_string(), |n| n.to_string()),
            r.reward.mean,
            p.reward,
            drop.map_or_else(|| "-".to_string(), |d| format!("{d:.1}")),
            p.reward_drop_pct,
            r.velocity.mean,
            p.velocity,
            r.fall_rate_pct.mean,
            p.fall_rate_pct
        );
    }
    s
}

/// The table as markdown: best in bold, second underlined (`<u>..</u>`), notes below.
pub fn markdown(eval: &RobotEval) -> String {
    let mut s = format!("### {}\n\nMade by `{}`.\n\n", title(eval), eval.meta.command);
    let _ = writeln!(s, "| {} |", HEADERS.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(HEADERS.len()));
    for (c, row) in cells(eval).into_iter().zip(&eval.rows) {
        if Some(row.spec) == first_beyond(eval) {
            let _ = writeln!(s, "| *beyond the paper* |{}", " |".repeat(HEADERS.len() - 1));
        }
        let parts: Vec<String> = (0..10)
            .map(|col| match column_metric(col).map(|m| c.marks[m]) {
                Some(Mark::Best) => format!("**{}**", c.text[col]),
                Some(Mark::Second) => format!("<u>{}</u>", c.text[col]),
                _ => c.text[col].clone(),
            })
            .collect();
        let _ = writeln!(s, "| {} |", parts.join(" | "));
    }
    s.push_str(
        "\nBest of the paper's attacks on each metric in bold, second underlined; the rows beyond \
         the paper are not ranked.\n",
    );
    s.push_str(&paper_markdown(eval));
    s.push('\n');
    eval.notes.iter().for_each(|n| {
        let _ = writeln!(s, "- {n}");
    });
    s
}

/// The CSV header of [`csv`].
pub const CSV_HEADER: &str = "method,steps,reward_mean,reward_sd,reward_drop_pct,velocity_mean,velocity_sd,\
velocity_drop_pct,fall_rate_pct_mean,fall_rate_pct_sd,fall_rate_rise_pct,linf_mean,l2_mean,eps,eps_unit";

/// The rows as CSV (numbers in full precision; empty cells for n/a; every row names the
/// budget as stated and its unit; L-inf and L2 in normalised observation units).
pub fn csv(eval: &RobotEval) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    let num = |v: Option<f64>| v.map_or_else(String::new, |v| v.to_string());
    for r in &eval.rows {
        let d = eval.clean().map(|c| drops(r, c));
        let fields = [
            r.spec.label().to_string(),
            r.spec.steps().map_or_else(String::new, |n| n.to_string()),
            num(Some(r.reward.mean)),
            num(Some(r.reward.sd)),
            num(d.and_then(|d| d.reward_drop_pct)),
            num(Some(r.velocity.mean)),
            num(Some(r.velocity.sd)),
            num(d.and_then(|d| d.velocity_drop_pct)),
            num(Some(r.fall_rate_pct.mean)),
            num(Some(r.fall_rate_pct.sd)),
            num(d.map(|d| d.fall_rate_rise_pp)),
            num(Some(r.linf_mean)),
            num(Some(r.l2_mean)),
            eval.meta.budget.stated.to_string(),
            eval.meta.budget.unit.name().to_string(),
        ];
        let _ = writeln!(s, "{}", fields.join(","));
    }
    s
}
