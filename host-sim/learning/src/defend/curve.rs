//! The defense learning curve as a figure: four panels of `curve.csv` (the training reward,
//! under STAR after the warm-up; the mean-action reward under STAR and clean; the
//! mean-action velocity under STAR) against the PPO iteration, with a mark where STAR was
//! switched on, through [`report::plot::curves::CurveTable::draw`].

use std::path::Path;

use anyhow::{Context, Result};
use firmware::attack::BudgetSpec;

use report::plot::curves::{Column, CurveTable};

/// The defense curve's panels (the curve CSV of `host-sim defend`).
pub const CURVE_COLUMNS: [Column; 4] = [
    Column {
        name: "mean_reward",
        title: "Training reward (under STAR after the warm-up)",
        y_label: "reward per control step",
        scale: 1.0,
    },
    Column {
        name: "eval_star_reward",
        title: "Mean-action reward under STAR",
        y_label: "reward per control step",
        scale: 1.0,
    },
    Column {
        name: "eval_clean_reward",
        title: "Mean-action reward, no attack",
        y_label: "reward per control step",
        scale: 1.0,
    },
    Column {
        name: "eval_star_velocity_mps",
        title: "Mean-action velocity under STAR",
        y_label: "v_x (m/s)",
        scale: 1.0,
    },
];

/// An SA-PPO run's panels: its rollouts stay clean, so the first panel is the clean training
/// reward.
pub const SA_PPO_COLUMNS: [Column; 4] = [
    Column {
        name: "mean_reward",
        title: "Training reward (clean rollouts)",
        y_label: "reward per control step",
        scale: 1.0,
    },
    CURVE_COLUMNS[1],
    CURVE_COLUMNS[2],
    CURVE_COLUMNS[3],
];

/// Draws a defense learning curve CSV as a PNG, with a mark where the robust training (STAR,
/// or SA-PPO's regulariser: a curve with a nonzero `smoothness_kl`) was switched on.
pub fn curve_png(csv: &Path, png: &Path, robot: &str, budget: BudgetSpec) -> Result<()> {
    let table = CurveTable::read(csv)?;
    let on = table
        .column("attacked")
        .zip(table.column("iteration"))
        .and_then(|(a, it)| a.iter().zip(&it).find(|(a, _)| **a > 0.5).map(|(_, it)| *it - 0.5));
    let sa_ppo = table.column("smoothness_kl").is_some_and(|k| k.iter().any(|v| *v > 0.0));
    let (what, mark, columns) = if sa_ppo {
        ("SA-PPO (state-smoothness regulariser)", "regulariser on", &SA_PPO_COLUMNS)
    } else {
        ("adversarial training under STAR", "STAR on", &CURVE_COLUMNS)
    };
    let marks: Vec<(f64, String)> = on.map(|x| (x, mark.to_string())).into_iter().collect();
    let title = format!("{robot}: {what} (eps {} {})", budget.eps, budget.unit.name());
    table.draw(png, &title, columns, &marks).with_context(|| format!("drawing {}", png.display()))
}

/// Redraws `curve.png` beside a defense `curve.csv`; a figure that cannot be drawn is
/// logged, not fatal (as the other trainers).
pub fn refresh(csv: &Path, robot: &str, budget: BudgetSpec) {
    if let Err(e) = curve_png(csv, &csv.with_extension("png"), robot, budget) {
        log::warn!("defense learning-curve figure not updated: {e:#}");
    }
}
