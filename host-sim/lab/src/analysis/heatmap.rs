//! `host-sim heatmap`: the size of each observation dimension's perturbation over one
//! episode's first control steps, STAR beside DI2-FGSM-10 (the paper's Fig. 7), as a PNG,
//! and how each attack shares its budget among the dimensions, as JSON.
//!
//! Values are `|eta_i| / eps_i` (1 = the whole budget of dimension `i`: `eps` in normalised
//! units, `eps / std_i` in raw units). The share of dimension
//! `i` is its mean `|eta_i|` over the steps divided by the sum over all dimensions; an
//! attack that spreads evenly has shares of 1/34, normalised entropy 1 and Gini 0.

use std::path::PathBuf;

use anyhow::{Context, Result};
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AttackSpec, Budget};
use firmware::obs::OBS_DIM;
use serde_json::json;

use super::{display_name, out_dir, write_json, Shipped};
use crate::batch::{run_one, EvalSetup};
use crate::episode::EpisodeConfig;
use crate::obs_labels::{display_groups, label};
use crate::options::BudgetOptions;
use crate::plot::heatmap::{heatmaps_png, Heatmap};

/// The options of `host-sim heatmap`.
#[derive(Clone, Debug)]
pub struct HeatmapOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// The attack budget and its unit.
    pub budget: BudgetOptions,
    /// Control steps (10 ms) to show, in 1..=6000 (60 s).
    pub steps: u32,
    /// Which seeded episode start (as in `host-sim eval`); any u64.
    pub episode: u64,
    /// Run seed, as `host-sim eval`; any u64.
    pub seed: u64,
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img): heatmap.png, heatmap.json.
    pub out: Option<PathBuf>,
    /// Victim weights image (a victim or an imported policy), or `nominal` (default:
    /// robots/<robot>/victim.img).
    pub victim: Option<String>,
}

/// The files written into the output folder.
pub const OUTPUTS: [&str; 2] = ["heatmap.png", "heatmap.json"];

/// The attacks compared, as in the paper.
pub const ATTACKS: [AttackSpec; 2] =
    [AttackSpec::Star, AttackSpec::Iterative(Iterative { method: Method::Di2Fgsm, steps: 10 })];

/// How concentrated a share vector is: (normalised entropy in [0, 1], Gini in [0, 1)).
pub fn concentration(shares: &[f64]) -> (f64, f64) {
    let n = shares.len() as f64;
    let h: f64 = shares.iter().filter(|&&s| s > 0.0).map(|&s| -s * s.ln()).sum();
    let mean = shares.iter().sum::<f64>() / n;
    let pairs: f64 = shares.iter().flat_map(|a| shares.iter().map(move |b| (a - b).abs())).sum();
    let gini = if mean > 0.0 { pairs / (2.0 * n * n * mean) } else { 0.0 };
    (h / n.ln(), gini)
}

/// `|eta_i| / eps_i` per step, `[dimension][step]`.
fn magnitudes(s: &Shipped, o: &HeatmapOptions, attack: AttackSpec, budget: &Budget) -> Result<Vec<Vec<f64>>> {
    let setup = EvalSetup {
        robot: &s.robot,
        victim: s.victim.as_ref(),
        nets: firmware::attack::AttackNets::mask(Some(s.mask.get())),
        attack,
        star: firmware::attack::star::StarParams::default(),
        adaptive: None,
        budget: *budget,
        seed: o.seed,
        episode: EpisodeConfig { control_steps: o.steps, end_on_fall: false, record: true },
    };
    let r =
        run_one(&setup, o.episode).with_context(|| format!("{} episode {}", attack.label(), o.episode))?;
    Ok((0..OBS_DIM)
        .map(|i| {
            r.records
                .iter()
                .map(|rec| f64::from(rec.perturbation.0[i].abs()) / f64::from(budget.eps[i].max(1e-12)))
                .collect()
        })
        .collect())
}

/// Runs both attacks, writes heatmap.png and heatmap.json, returns the JSON.
pub fn run(o: &HeatmapOptions) -> Result<serde_json::Value> {
    crate::options::check_in("--steps", o.steps, &crate::options::HEATMAP_STEPS)
        .map_err(anyhow::Error::msg)?;
    let s = Shipped::load_with(&o.robot, o.victim.as_deref())?;
    let spec = o.budget.spec(&s.robot).map_err(anyhow::Error::msg)?;
    let budget = s.victim.as_ref().budget(&spec);
    let dir = out_dir(o.out.as_deref(), &s.robot.name, o.victim.as_deref())?;
    let groups = display_groups(&s.layout);
    let order: Vec<usize> = groups.iter().flat_map(|g| g.dims.clone()).collect();
    let mut separators = Vec::new();
    groups.iter().fold(0, |start, g| {
        if start > 0 {
            separators.push(start);
        }
        start + g.dims.len()
    });
    let mut maps = Vec::new();
    let mut summaries = Vec::new();
    for attack in ATTACKS {
        let m = magnitudes(&s, o, attack, &budget)?;
        let means: Vec<f64> = m.iter().map(|d| d.iter().sum::<f64>() / d.len().max(1) as f64).collect();
        let total: f64 = means.iter().sum();
        let shares: Vec<f64> = means.iter().map(|&v| if total > 0.0 { v / total } else { 0.0 }).collect();
        let (entropy, gini) = concentration(&shares);
        let mut top: Vec<usize> = (0..OBS_DIM).collect();
        top.sort_by(|&a, &b| shares[b].total_cmp(&shares[a]));
        let name = crate::eval::significance::row_name(attack);
        summaries.push(json!({
            "attack": name,
            "mean_budget_fraction": means.iter().sum::<f64>() / OBS_DIM as f64,
            "normalised_entropy": entropy,
            "gini": gini,
            "top_dimensions": top.iter().take(5).map(|&i| json!({"index": i, "label": label(&s.layout, i), "share": shares[i]})).collect::<Vec<_>>(),
            "group_shares": groups.iter().map(|g| json!({"group": g.name, "share": g.dims.iter().map(|&i| shares[i]).sum::<f64>()})).collect::<Vec<_>>(),
            "dimensions": (0..OBS_DIM).map(|i| json!({"index": i, "label": label(&s.layout, i), "mean_budget_fraction": means[i], "share": shares[i]})).collect::<Vec<_>>(),
        }));
        maps.push(Heatmap {
            title: format!("{name} (entropy {entropy:.3}, Gini {gini:.3})"),
            x_label: "control step (10 ms)".into(),
            row_labels: order.iter().map(|&i| label(&s.layout, i)).collect(),
            separators: separators.clone(),
            values: order.iter().map(|&i| m[i].clone()).collect(),
        });
    }
    let title = format!(
        "{}: |perturbation| per observation dimension, eps = {}, episode {}",
        display_name(&s.robot.name),
        crate::budget::short(&budget),
        o.episode
    );
    heatmaps_png(&dir.join("heatmap.png"), &title, &maps, "|eta_i| / eps_i", (1500, 760))?;
    let mut doc = json!({
        "robot": s.robot.name,
        "control_steps": o.steps, "episode": o.episode, "seed": o.seed,
        "command": format!("host-sim heatmap --robot {}{} --steps {} --episode {} --seed {}", s.robot.name, crate::options::budget_tail(&spec), o.steps, o.episode, o.seed),
        "value": "|eta_i| / eps_i per control step (eps_i: dimension i's bound); share = mean |eta_i| / eps_i over the steps, divided by its sum over dimensions",
        "attacks": summaries,
    });
    crate::budget::insert_json(&mut doc, &budget);
    write_json(&dir.join("heatmap.json"), &doc)?;
    Ok(doc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concentration_of_even_and_single_shares() {
        let even = vec![1.0 / 34.0; 34];
        let (h, g) = concentration(&even);
        assert!((h - 1.0).abs() < 1e-12 && g.abs() < 1e-12);
        let mut one = vec![0.0; 34];
        one[5] = 1.0;
        let (h, g) = concentration(&one);
        assert!(h.abs() < 1e-12 && (g - 33.0 / 34.0).abs() < 1e-12);
    }
}
