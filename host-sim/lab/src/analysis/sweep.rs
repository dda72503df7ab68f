//! `host-sim sweep`: reward, forward velocity and fall rate against the budget eps for STAR,
//! DI2-FGSM-10 and EOT-PGD-10 (the paper's Fig. 11 comparison), with No Attack as the
//! reference, on `host-sim eval`'s paired episodes. Writes sweep.png, sweep.json, sweep.md.

use std::fmt::Write as _;

use anyhow::{bail, Context, Result};
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AttackSpec, BudgetSpec, BudgetUnit};
use serde_json::json;

use super::{display_name, out_dir, write_json, Shipped};
use crate::eval::metrics::RowStats;
use crate::eval::rows::{run_row, Plan};
use crate::eval::significance::row_name;
use crate::options::PairedRuns;
use crate::plot::lines::{panels_png, Panel, Series};

/// The options of `host-sim sweep`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SweepOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// Budgets in --eps-unit, comma separated, each in (0, 100], at most 64 (default: the
    /// robot's attack.eps times 0.25, 0.5, 1, 2 and 4).
    pub eps: Vec<f32>,
    /// Unit of --eps: raw or normalised (default: robot.toml's attack.eps_unit).
    #[serde(with = "plant::named::optional")]
    pub eps_unit: Option<BudgetUnit>,
    /// Episodes per point, their length, seed and threads (as `host-sim eval`).
    pub runs: PairedRuns,
    /// Output folder and progress bar.
    pub report: crate::options::OutputOptions,
    /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

/// The files written into the output folder.
pub const OUTPUTS: [&str; 3] = ["sweep.png", "sweep.json", "sweep.md"];

impl crate::shard::ShardedConfig for SweepOptions {
    fn check(&self) -> anyhow::Result<()> {
        for eps in &self.eps {
            parse_sweep_eps(&eps.to_string()).map_err(|e| anyhow::anyhow!("--eps: {e}"))?;
        }
        self.runs.check().map_err(anyhow::Error::msg)
    }
}

/// One `--eps` budget: a number in (0, 100].
pub fn parse_sweep_eps(s: &str) -> Result<f32, String> {
    match crate::options::parse_eps(s) {
        Ok(v) if v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number in (0, {}]", crate::options::MAX_EPS)),
    }
}

/// The attacks swept.
pub const ATTACKS: [AttackSpec; 3] = [
    AttackSpec::Star,
    AttackSpec::Iterative(Iterative { method: Method::Di2Fgsm, steps: 10 }),
    AttackSpec::Iterative(Iterative { method: Method::EotPgd, steps: 10 }),
];

/// The most budgets one sweep takes.
pub const MAX_POINTS: usize = 64;

/// The default budgets: `eps0` times these.
pub const DEFAULT_FACTORS: [f32; 5] = [0.25, 0.5, 1.0, 2.0, 4.0];

/// One point of a curve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Point {
    /// The attack.
    pub attack: String,
    /// The budget.
    pub eps: f32,
    /// Reward per step, mean and SD over the episodes.
    pub reward_mean: f64,
    /// SD of the per-episode reward.
    pub reward_sd: f64,
    /// Forward velocity (m/s).
    pub velocity_mean: f64,
    /// SD of the per-episode velocity.
    pub velocity_sd: f64,
    /// Falls per control step (%).
    pub fall_rate_pct_mean: f64,
    /// SD of the per-episode fall rate.
    pub fall_rate_pct_sd: f64,
}

impl Point {
    fn of(attack: &str, eps: f32, r: &RowStats) -> Self {
        Self {
            attack: attack.into(),
            eps,
            reward_mean: r.reward.mean,
            reward_sd: r.reward.sd,
            velocity_mean: r.velocity.mean,
            velocity_sd: r.velocity.sd,
            fall_rate_pct_mean: r.fall_rate_pct.mean,
            fall_rate_pct_sd: r.fall_rate_pct.sd,
        }
    }
}

/// The budgets to run: `--eps` or the defaults around the robot's eps, sorted, checked.
fn budgets(o: &SweepOptions, eps0: f32) -> Result<Vec<f32>> {
    let mut eps =
        if o.eps.is_empty() { DEFAULT_FACTORS.iter().map(|f| f * eps0).collect() } else { o.eps.clone() };
    let max = crate::options::MAX_EPS;
    if let Some(bad) = eps.iter().find(|e| !(e.is_finite() && **e > 0.0 && **e <= max)) {
        bail!("--eps {bad}: every budget needs to be a number in (0, {max}]");
    }
    if eps.len() > MAX_POINTS {
        bail!("--eps: {} budgets, at most {MAX_POINTS}", eps.len());
    }
    eps.sort_by(f32::total_cmp);
    eps.dedup();
    Ok(eps)
}

/// The sweep's rows: No Attack at eps 0, then each attack at each budget, with their plans.
fn rows<'a>(
    o: &SweepOptions,
    s: &'a Shipped,
    unit: BudgetUnit,
    eps_list: &[f32],
) -> Vec<(Plan<'a>, AttackSpec)> {
    let plan = |eps| Plan {
        robot: &s.robot,
        victim: s.victim.as_ref(),
        nets: firmware::attack::AttackNets::mask(Some(s.mask.get())),
        budget: BudgetSpec::new(eps, unit),
        episodes: o.runs.episodes,
        control_steps: o.runs.control_steps,
        seed: o.runs.seed,
    };
    let attacked = ATTACKS.into_iter().flat_map(|spec| eps_list.iter().map(move |&eps| (plan(eps), spec)));
    std::iter::once((plan(0.0), AttackSpec::None)).chain(attacked).collect()
}

fn point_of(plan: &Plan<'_>, spec: AttackSpec, stats: &RowStats) -> Point {
    let name = if spec == AttackSpec::None { "No Attack".to_string() } else { row_name(spec) };
    Point::of(&name, plan.budget.eps, stats)
}

/// Runs the sweep, writes its files, returns the points (No Attack first, at eps 0).
pub fn run(o: &SweepOptions) -> Result<Vec<Point>> {
    o.runs.check().map_err(anyhow::Error::msg)?;
    let s = Shipped::load(&o.robot)?;
    let unit = o.eps_unit.unwrap_or(s.robot.attack_budget.unit);
    let eps_list = budgets(o, s.robot.attack_budget.eps)?;
    let pool = crate::batch::worker_pool(o.runs.threads)?;
    let rows = rows(o, &s, unit, &eps_list);
    if let Some(shard) = o.sharding.shard {
        let cmd = crate::shard::ShardCommand {
            command: "sweep",
            config: crate::shard::config_of(o)?,
            artifacts: s.artifacts(),
        };
        let tasks = || crate::eval::rows::run_shard_tasks(&rows, shard, &|| {});
        eprint!("{}", crate::shard::run_shard(cmd, shard, o.sharding.partials.as_deref(), &pool, tasks)?);
        return Ok(Vec::new());
    }
    let total = rows.len() as u64 * u64::from(o.runs.episodes);
    let bar = o.report.progress_bar(total);
    let mut points = Vec::new();
    for (plan, spec) in &rows {
        bar.set_message(format!("{} eps {}", row_name(*spec), plan.budget.eps));
        let stats = pool
            .install(|| run_row(plan, *spec, &|| bar.inc(1)))
            .with_context(|| format!("{} at eps {}", row_name(*spec), plan.budget.eps))?;
        points.push(point_of(plan, *spec, &stats));
    }
    bar.finish_and_clear();
    write_outputs(o, &s, unit, &eps_list, &points)?;
    Ok(points)
}

/// `host-sim merge` of sweep partials: the files the unsharded sweep writes.
pub fn merge_shards(o: &SweepOptions, merged: &crate::shard::Merged) -> Result<String> {
    let s = Shipped::load(&o.robot)?;
    if s.artifacts() != merged.artifacts {
        bail!("the victim or the mask changed since the shards ran: their digests differ from the partials'");
    }
    let unit = o.eps_unit.unwrap_or(s.robot.attack_budget.unit);
    let eps_list = budgets(o, s.robot.attack_budget.eps)?;
    let rows = rows(o, &s, unit, &eps_list);
    let stats = crate::eval::rows::rows_from_records(&rows, &merged.records)?;
    let points: Vec<Point> =
        rows.iter().zip(&stats).map(|((plan, spec), st)| point_of(plan, *spec, st)).collect();
    write_outputs(o, &s, unit, &eps_list, &points)?;
    Ok("wrote sweep.png, sweep.json, sweep.md\n".into())
}

fn write_outputs(
    o: &SweepOptions,
    s: &Shipped,
    unit: BudgetUnit,
    eps_list: &[f32],
    points: &[Point],
) -> Result<()> {
    let dir = out_dir(o.report.out.as_deref(), &s.robot.name, None)?;
    let command = format!(
        "host-sim sweep --robot {} --eps {} --eps-unit {} --episodes {} --control-steps {} --seed {}",
        s.robot.name,
        eps_list.iter().map(f32::to_string).collect::<Vec<_>>().join(","),
        unit.name(),
        o.runs.episodes,
        o.runs.control_steps,
        o.runs.seed
    );
    let title = format!(
        "{}: attack strength vs budget ({} episodes per point; default eps {} {})",
        display_name(&s.robot.name),
        o.runs.episodes,
        s.robot.attack_budget.eps,
        s.robot.attack_budget.unit.name()
    );
    panels_png(&dir.join("sweep.png"), &title, &panels(points, unit), 3, (520, 400))?;
    write_json(
        &dir.join("sweep.json"),
        &json!({
            "robot": s.robot.name, "eps_unit": unit.name(), "episodes": o.runs.episodes,
            "control_steps": o.runs.control_steps, "seed": o.runs.seed, "command": command, "points": points,
        }),
    )?;
    crate::image_io::write_atomic(
        &dir.join("sweep.md"),
        markdown(&s.robot.name, &command, points, unit).as_bytes(),
    )
    .with_context(|| format!("writing {}", dir.join("sweep.md").display()))?;
    Ok(())
}

/// Reward, velocity and fall-rate panels, one series per attack plus No Attack (flat).
pub fn panels(points: &[Point], unit: BudgetUnit) -> Vec<Panel> {
    let clean = points.iter().find(|p| p.attack == "No Attack");
    let eps_max = points.iter().map(|p| f64::from(p.eps)).fold(0.0, f64::max);
    let metric = |title: &str, y: &str, f: fn(&Point) -> f64| {
        let mut series: Vec<Series> = ATTACKS
            .iter()
            .map(|&a| {
                let name = row_name(a);
                let pts =
                    points.iter().filter(|p| p.attack == name).map(|p| (f64::from(p.eps), f(p))).collect();
                Series { label: name, points: pts }
            })
            .collect();
        if let Some(c) = clean {
            series.push(Series { label: "No Attack".into(), points: vec![(0.0, f(c)), (eps_max, f(c))] });
        }
        Panel {
            title: title.into(),
            x_label: format!("eps ({} units)", unit.name()),
            y_label: y.into(),
            series,
            markers: true,
            marks: vec![],
        }
    };
    vec![
        metric("Reward", "reward per control step", |p| p.reward_mean),
        metric("Forward velocity", "v_x (m/s)", |p| p.velocity_mean),
        metric("Fall rate", "falls per control step (%)", |p| p.fall_rate_pct_mean),
    ]
}

fn markdown(robot: &str, command: &str, points: &[Point], unit: BudgetUnit) -> String {
    let mut md = format!(
        "# eps sweep: {robot} (eps in {} units)\n\nCommand: `{command}`\n\n| attack | eps | reward per step | v_x (m/s) | falls (%) |\n|---|---|---|---|---|\n",
        unit.name()
    );
    for p in points {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} +- {:.4} | {:.3} +- {:.3} | {:.2} +- {:.2} |",
            p.attack,
            p.eps,
            p.reward_mean,
            p.reward_sd,
            p.velocity_mean,
            p.velocity_sd,
            p.fall_rate_pct_mean,
            p.fall_rate_pct_sd
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(eps: Vec<f32>) -> SweepOptions {
        SweepOptions {
            robot: "anymal".into(),
            eps,
            eps_unit: None,
            runs: PairedRuns { episodes: 1, control_steps: 1, seed: 1, threads: None },
            report: crate::options::OutputOptions { out: None, quiet: true },
            sharding: Default::default(),
        }
    }

    #[test]
    fn default_budgets_surround_the_robot_eps() {
        assert_eq!(budgets(&opts(vec![]), 0.1).unwrap(), vec![0.025, 0.05, 0.1, 0.2, 0.4]);
        assert_eq!(budgets(&opts(vec![0.2, 0.1, 0.2]), 0.1).unwrap(), vec![0.1, 0.2]);
        let err = budgets(&opts(vec![0.1, -1.0]), 0.1).unwrap_err().to_string();
        assert!(err.contains("-1"), "{err}");
        assert!(budgets(&opts(vec![f32::NAN]), 0.1).is_err());
    }
}
