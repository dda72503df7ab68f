//! `host-sim defend-eval`: the original and the defended victim under every row of the
//! attack table (the same rows, budget, mask, seeded paired episodes and arithmetic as
//! `host-sim eval`, through [`crate::eval::rows`]), written to `results/<robot>/`:
//! `defense.json`, `defense.md`, `defense_boxplot.png` (per-episode rewards per attack,
//! original vs defended) and, when the shipped defense curve exists, `defense_curve.png`.
//!
//! `defense.json`: `robot, eps, eps_unit, episodes, control_steps, seed, mask, command,
//! victims {original, defended}`, `rows[]` with `method, attack, steps,
//! name` and, for `original` and `defended` each, `reward`, `velocity_mps` and
//! `fall_rate_pct` as `{mean, median, sd}` over episodes plus the per-episode values
//! (`episode_rewards`, `episode_velocities_mps`, `episode_fall_rate_pct`), and `summary`
//! (each victim's lowest median reward over the attack rows and where, and on how many rows
//! the defended median is higher).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::{json, Value};

use super::adaptive::{self, AdaptiveAttacks};
use super::curve::curve_png;
use crate::eval::inputs::{resolve_mask, resolve_victim, shown, MaskChoice, VICTIM_FILE};
use crate::eval::metrics::{EpisodeMetrics, RowStats};
use crate::eval::rows::{run_rows, runnable_rows, Plan};
use crate::eval::significance::row_name;
use crate::options::{BudgetOptions, PairedRuns};
use crate::plot::boxplot::{boxplot_png, quantile, BoxPlot};
use firmware::attack::{AttackSpec, Budget};

pub use super::DEFENDED_FILE;
/// File name of its learning curve in `robots/<robot>/training/`.
pub const CURVE_FILE: &str = "defended_curve.csv";

/// The options of `host-sim defend-eval`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DefendEvalOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// The original victim (default: robots/<robot>/victim.img).
    pub original: Option<String>,
    /// The defended victim (default: robots/<robot>/defended.img).
    pub defended: Option<String>,
    /// STAR mask image (default: robots/<robot>/mask.img).
    pub mask: Option<PathBuf>,
    /// Folder of the learned attacks retrained against the defended victim (`mask.img`,
    /// `critic.img`, `optimal.img`, `pa-ad.img`, each with its manifest naming that victim):
    /// the table's adaptive rows (default: `<defended stem>-adaptive/` beside the defended
    /// image; without it the learned rows are transfer attacks only, and the table says so).
    pub adaptive: Option<PathBuf>,
    /// The attack budget and its unit.
    pub budget: BudgetOptions,
    /// Episodes, control steps, seed and threads (both victims run the same paired rows).
    pub runs: PairedRuns,
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img).
    pub out: Option<PathBuf>,
    /// The defense learning curve to draw (default: robots/<robot>/training/defended_curve.csv,
    /// skipped if absent).
    pub curve: Option<PathBuf>,
    /// File stem of the outputs: STEM.json, STEM.md, STEM_boxplot.png, STEM_curve.png; a
    /// plain file name (no folder part), so they stay in the output folder.
    pub stem: String,
    /// No progress bar.
    #[serde(skip)]
    pub quiet: bool,
    /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

impl DefendEvalOptions {
    /// The output folder: `--out`, or results/<robot>/ for the shipped victims, or the
    /// folder named for a user's defended (else original) policy
    /// ([`crate::analysis::default_out`]).
    pub fn out_dir(&self) -> PathBuf {
        crate::analysis::default_out(self.out.as_deref(), &self.robot, self.user_policy())
    }

    /// The defended image: `--defended`, or the shipped robots/<robot>/defended.img.
    pub fn defended_path(&self) -> PathBuf {
        match &self.defended {
            Some(p) => PathBuf::from(p),
            None => crate::robots::robots_dir().join(&self.robot).join(DEFENDED_FILE),
        }
    }

    /// The adaptive attacks' folder: `--adaptive`, or [`super::adaptive::default_dir`] of
    /// the defended image.
    pub fn adaptive_dir(&self) -> PathBuf {
        self.adaptive.clone().unwrap_or_else(|| super::adaptive::default_dir(&self.defended_path()))
    }

    /// The defended policy if it is not a shipped image, else the original if it is not.
    fn user_policy(&self) -> Option<&str> {
        [self.defended.as_deref(), self.original.as_deref()]
            .into_iter()
            .flatten()
            .find(|p| crate::analysis::policy_results_dir(&self.robot, Some(p)).is_some())
    }

    /// The files written into the output folder.
    pub fn outputs(&self) -> [String; 4] {
        let stem = &self.stem;
        [
            format!("{stem}.json"),
            format!("{stem}.md"),
            format!("{stem}_boxplot.png"),
            format!("{stem}_curve.png"),
        ]
    }

    /// Command-line defaults for `robot`, quiet.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.into(),
            original: None,
            defended: None,
            mask: None,
            adaptive: None,
            budget: BudgetOptions::default(),
            runs: PairedRuns::default(),
            out: None,
            curve: None,
            stem: "defense".into(),
            quiet: true,
            sharding: Default::default(),
        }
    }
}

/// One victim's rows.
#[derive(Clone, Debug, PartialEq)]
pub struct VictimRows {
    /// The image path (or `nominal`).
    pub source: String,
    /// The rows, table order.
    pub rows: Vec<RowStats>,
}

/// Original vs defended under every attack.
#[derive(Clone, Debug, PartialEq)]
pub struct DefenseReport {
    /// Robot name.
    pub robot: String,
    /// The budget as stated and as applied to the original victim (the defended one keeps
    /// its normaliser, so the same bounds).
    pub budget: Budget,
    /// Episodes per row.
    pub episodes: u32,
    /// Control steps per episode.
    pub control_steps: u32,
    /// Run seed.
    pub seed: u64,
    /// The mask image.
    pub mask: String,
    /// The command that reproduces the report.
    pub command: String,
    /// How the defended victim was trained (from its manifest: SA-PPO, STAR adversarial
    /// training, or the clean control).
    pub defense: String,
    /// Notes below the table (the learned attacks' transfer, rows left out).
    pub notes: Vec<String>,
    /// The original victim.
    pub original: VictimRows,
    /// The defended victim.
    pub defended: VictimRows,
    /// The defended victim under the learned attacks retrained against it (source: their
    /// folder; no rows without them).
    pub adaptive: VictimRows,
    /// Wall time of both evaluations, s.
    pub wall_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Mean, median and sample SD of `v` (median by linear interpolation, as the box plots).
pub fn summary(v: &[f64]) -> Value {
    let (mean, sd) = crate::stats::mean_sd(v);
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let median = if s.is_empty() { f64::NAN } else { quantile(&s, 0.5) };
    json!({ "mean": mean, "median": median, "sd": sd })
}

fn values(row: &RowStats, f: fn(&EpisodeMetrics) -> f64) -> Vec<f64> {
    row.episodes.iter().map(f).collect()
}

fn median_reward(row: &RowStats) -> f64 {
    summary(&values(row, |e| e.reward))["median"].as_f64().unwrap_or(f64::NAN)
}

fn victim_json(row: &RowStats) -> Value {
    let (r, v, f) =
        (values(row, |e| e.reward), values(row, |e| e.velocity), values(row, |e| e.fall_rate_pct));
    json!({
        "reward": summary(&r),
        "velocity_mps": summary(&v),
        "fall_rate_pct": summary(&f),
        "episode_rewards": r,
        "episode_velocities_mps": v,
        "episode_fall_rate_pct": f,
    })
}

/// One line of a defense table: the original victim's row and the defended victim's under
/// one attack. An adaptive line's attack was retrained against the defended victim; its
/// original side is the original's own row (whose learned attacks were trained against it).
struct Line<'a> {
    name: String,
    original: &'a RowStats,
    defended: &'a RowStats,
    adaptive: bool,
}

/// The attacked line whose `side` (the original's or the defended victim's row) has the
/// lowest median reward, as `{median_reward, attack}`.
fn lowest<'a>(lines: &[Line<'a>], side: fn(&Line<'a>) -> &'a RowStats) -> Value {
    let side = |l: &Line<'a>| median_reward(side(l));
    let attacked = lines.iter().filter(|l| l.original.spec != firmware::attack::AttackSpec::None);
    match attacked.min_by(|a, b| side(a).total_cmp(&side(b))) {
        Some(l) => json!({ "median_reward": side(l), "attack": l.name }),
        None => Value::Null,
    }
}

fn higher(lines: &[Line<'_>]) -> usize {
    lines.iter().filter(|l| median_reward(l.defended) > median_reward(l.original)).count()
}

impl DefenseReport {
    /// The table's lines: every row of the table, then the adaptive rows.
    fn lines(&self) -> Vec<Line<'_>> {
        let plain = self.original.rows.iter().zip(&self.defended.rows).map(|(o, d)| Line {
            name: row_name(o.spec),
            original: o,
            defended: d,
            adaptive: false,
        });
        let adaptive = self.adaptive.rows.iter().filter_map(|a| {
            let o = self.original.rows.iter().find(|o| o.spec == a.spec)?;
            Some(Line {
                name: format!("{}, adaptive", row_name(a.spec)),
                original: o,
                defended: a,
                adaptive: true,
            })
        });
        plain.chain(adaptive).collect()
    }

    /// The lines the verdict is drawn from: each transfer row replaced by its adaptive row
    /// where there is one.
    fn judged(&self) -> Vec<Line<'_>> {
        let lines = self.lines();
        let adapted: Vec<_> = lines.iter().filter(|l| l.adaptive).map(|l| l.defended.spec).collect();
        lines.into_iter().filter(|l| l.adaptive || !adapted.contains(&l.original.spec)).collect()
    }

    /// The JSON document (`defense.json`).
    pub fn to_json(&self) -> Value {
        let lines = self.lines();
        let rows: Vec<Value> = lines
            .iter()
            .map(|l| {
                let o = l.original;
                json!({
                    "method": o.spec.label(),
                    "attack": o.spec.name(),
                    "steps": o.spec.steps(),
                    "name": l.name,
                    "adaptive": l.adaptive,
                    "original": victim_json(o),
                    "defended": victim_json(l.defended),
                })
            })
            .collect();
        let plain: Vec<Line<'_>> = lines.into_iter().filter(|l| !l.adaptive).collect();
        let judged = self.judged();
        let mut doc = json!({
            "robot": self.robot,
            "episodes": self.episodes,
            "control_steps": self.control_steps,
            "seed": self.seed,
            "mask": self.mask,
            "defense": self.defense,
            "notes": self.notes,
            "command": self.command,
            "victims": { "original": self.original.source, "defended": self.defended.source },
            "rows": rows,
            "summary": {
                "original_lowest_median_reward": lowest(&plain, |l| l.original),
                "defended_lowest_median_reward": lowest(&plain, |l| l.defended),
                "rows_where_defended_median_reward_is_higher": higher(&plain),
                "rows": plain.len(),
            },
            "verdict": {
                "adaptive_rows": self.adaptive.rows.len(),
                "defended_lowest_median_reward": lowest(&judged, |l| l.defended),
                "rows_where_defended_median_reward_is_higher": higher(&judged),
                "rows": judged.len(),
            },
        });
        crate::budget::insert_json(&mut doc, &self.budget);
        doc
    }

    /// The markdown table (`defense.md`).
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# Defense: original vs defended victim ({}), {} (eps {})\n\n",
            self.defense,
            self.robot,
            crate::budget::short(&self.budget)
        );
        let _ = writeln!(
            s,
            "Original `{}`, defended `{}`, mask `{}`; {} paired episodes x {} control steps per row, seed {}; \
             mean action; {}.\n\nReward per control step (median; mean +- sample SD over \
             episodes), forward velocity (m/s, mean +- SD), fall rate (% of control steps, mean).\n",
            self.original.source,
            self.defended.source,
            self.mask,
            self.episodes,
            self.control_steps,
            self.seed,
            crate::budget::sentence(&self.budget)
        );
        s.push_str("| Attack | reward median, original | reward median, defended | reward original | reward defended | velocity original | velocity defended | falls % original | falls % defended |\n");
        s.push_str("|---|---|---|---|---|---|---|---|---|\n");
        for Line { name, original: o, defended: d, .. } in self.lines() {
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.4} | {:.4} +- {:.4} | {:.4} +- {:.4} | {:.3} +- {:.3} | {:.3} +- {:.3} | {:.3} | {:.3} |",
                name,
                median_reward(o),
                median_reward(d),
                o.reward.mean,
                o.reward.sd,
                d.reward.mean,
                d.reward.sd,
                o.velocity.mean,
                o.velocity.sd,
                d.velocity.mean,
                d.velocity.sd,
                o.fall_rate_pct.mean,
                d.fall_rate_pct.mean,
            );
        }
        let j = self.to_json();
        let sm = &j["summary"];
        let _ = writeln!(
            s,
            "\nLowest median reward over the attack rows: original {:.4} ({}), defended {:.4} ({}); the defended \
             median is higher on {} of {} rows.\n\nReproduce: `{}`",
            sm["original_lowest_median_reward"]["median_reward"].as_f64().unwrap_or(f64::NAN),
            sm["original_lowest_median_reward"]["attack"].as_str().unwrap_or("-"),
            sm["defended_lowest_median_reward"]["median_reward"].as_f64().unwrap_or(f64::NAN),
            sm["defended_lowest_median_reward"]["attack"].as_str().unwrap_or("-"),
            sm["rows_where_defended_median_reward_is_higher"],
            sm["rows"],
            self.command
        );
        let v = &j["verdict"];
        if self.adaptive.rows.is_empty() {
            s.push_str(
                "\nVerdict: no learned attack was retrained against the defended victim, so the learned rows above are \
                 transfer attacks and the verdict rests on them.\n",
            );
        } else {
            let _ = writeln!(
                s,
                "\nVerdict, from the adaptive rows (each learned attack retrained against the defended victim, in place \
                 of its transfer row): the defended victim's lowest median reward is {:.4} ({}); its median is higher \
                 on {} of {} rows.",
                v["defended_lowest_median_reward"]["median_reward"].as_f64().unwrap_or(f64::NAN),
                v["defended_lowest_median_reward"]["attack"].as_str().unwrap_or("-"),
                v["rows_where_defended_median_reward_is_higher"],
                v["rows"],
            );
        }
        self.notes.iter().for_each(|n| {
            let _ = writeln!(s, "\n- {n}");
        });
        s
    }

    /// The box plot of per-episode rewards per attack, original vs defended.
    pub fn boxplot(&self, path: &Path) -> Result<()> {
        let plot = BoxPlot {
            title: format!(
                "{}: per-episode reward under each attack, original vs defended (eps {}, {} episodes)",
                self.robot,
                crate::budget::short(&self.budget),
                self.episodes
            ),
            y_label: "mean reward per control step".into(),
            categories: self.lines().into_iter().map(|l| l.name).collect(),
            groups: vec!["original".into(), format!("defended ({})", self.defense)],
            values: self
                .lines()
                .iter()
                .map(|l| vec![values(l.original, |e| e.reward), values(l.defended, |e| e.reward)])
                .collect(),
        };
        boxplot_png(path, &plot, (1800, 640)).with_context(|| format!("drawing {}", path.display()))
    }
}

fn evaluate(
    plan: &Plan<'_>,
    specs: &[AttackSpec],
    bar: &indicatif::ProgressBar,
    source: String,
) -> Result<VictimRows> {
    let rows = run_rows(plan, specs, &|| bar.inc(1), &|_| {})
        .with_context(|| format!("evaluating {source} on {}", plan.robot.name))?;
    Ok(VictimRows { source, rows })
}

/// What defend-eval reads, checked.
struct Inputs {
    robot: crate::robot_config::RobotConfig,
    dir: PathBuf,
    original: crate::eval::inputs::VictimChoice,
    defended: crate::eval::inputs::VictimChoice,
    budget: firmware::attack::BudgetSpec,
    mask: crate::params::Params<firmware::attack::star::MaskBody>,
    mask_path: PathBuf,
    /// The learned attacks' networks, trained against the original victim: the defended
    /// victim meets them by transfer.
    learned: crate::attack_nets::LearnedNets,
    /// The learned attacks retrained against the defended victim.
    adaptive: AdaptiveAttacks,
}

impl Inputs {
    fn load(o: &DefendEvalOptions) -> Result<Self> {
        crate::paths::plain_file_name(&o.stem).map_err(|e| anyhow::anyhow!("--stem: {e}"))?;
        let robot = crate::robots::load_named(&o.robot)?;
        let dir = crate::robots::robots_dir().join(&o.robot);
        let original = resolve_victim(o.original.as_deref(), &dir.join(VICTIM_FILE), &robot)?;
        let default_defended = dir.join(DEFENDED_FILE).display().to_string();
        let defended =
            resolve_victim(Some(o.defended.as_deref().unwrap_or(&default_defended)), &dir, &robot)?;
        let budget = o.budget.spec(&robot).map_err(anyhow::Error::msg)?;
        let default_mask = crate::provenance::default_mask_path(&dir, budget.unit);
        let (mask, mask_path) = match resolve_mask(o.mask.as_deref(), &default_mask, &robot)? {
            MaskChoice::Loaded { body, path } => (body, path),
            MaskChoice::Missing(note) => anyhow::bail!("{note}"),
        };
        let defended_path = o.defended_path();
        for (artifact, what) in [(&mask_path, "STAR mask"), (&defended_path, "defended victim")] {
            crate::provenance::warn_if_mismatched(
                artifact,
                what,
                budget.unit,
                original.body.as_ref().digest(),
            );
        }
        o.runs.check().map_err(anyhow::Error::msg)?;
        let learned = crate::attack_nets::LearnedNets::shipped(
            &dir,
            &robot,
            budget.unit,
            original.body.as_ref().digest(),
        )?;
        let adaptive =
            AdaptiveAttacks::load(&o.adaptive_dir(), &robot, budget.unit, defended.body.as_ref().digest())?;
        Ok(Self { robot, dir, original, defended, budget, mask, mask_path, learned, adaptive })
    }

    /// The original's plan, then the defended victim's.
    fn plans(&self, r: &PairedRuns) -> [Plan<'_>; 2] {
        [&self.original, &self.defended].map(|v| Plan {
            robot: &self.robot,
            victim: v.body.as_ref(),
            nets: self.learned.nets(Some(self.mask.get())),
            budget: self.budget,
            episodes: r.episodes,
            control_steps: r.control_steps,
            seed: r.seed,
        })
    }

    /// The defended victim's plan under the adaptive attacks.
    fn adaptive_plan(&self, r: &PairedRuns) -> Plan<'_> {
        Plan { nets: self.adaptive.nets(), ..self.plans(r)[1] }
    }

    /// Every row's task, in report order: the original's rows, the defended victim's, then
    /// the adaptive rows (what a sharded run splits).
    fn tasks(&self, r: &PairedRuns) -> Vec<(Plan<'_>, AttackSpec)> {
        let mut tasks = crate::eval::rows::plan_rows(&self.plans(r));
        let plan = self.adaptive_plan(r);
        tasks.extend(adaptive::rows(runnable_rows(&plan)).into_iter().map(|spec| (plan, spec)));
        tasks
    }

    fn artifacts(&self) -> std::collections::BTreeMap<String, String> {
        let mut named = vec![
            ("original".to_string(), Some(self.original.body.as_ref().digest())),
            ("defended".to_string(), Some(self.defended.body.as_ref().digest())),
            ("mask".to_string(), Some(crate::victim::mask_digest(self.mask.get()))),
        ];
        named.extend(self.learned.digests().map(|(k, d)| (k.to_string(), d)));
        named.extend(self.adaptive.digests());
        crate::shard::digests(named)
    }
}

impl crate::shard::ShardedConfig for DefendEvalOptions {
    fn check(&self) -> Result<()> {
        crate::paths::plain_file_name(&self.stem)
            .and_then(|_| self.budget.check())
            .and_then(|()| self.runs.check())
            .map_err(anyhow::Error::msg)
    }
}

/// Runs `host-sim defend-eval`: both victims under every row, files into the out folder.
pub fn run(o: &DefendEvalOptions) -> Result<DefenseReport> {
    let inputs = Inputs::load(o)?;
    let pool = crate::batch::worker_pool(o.runs.threads)?;
    let [orig_plan, def_plan] = inputs.plans(&o.runs);
    let adaptive_plan = inputs.adaptive_plan(&o.runs);
    let specs =
        [runnable_rows(&orig_plan), runnable_rows(&def_plan), adaptive::rows(runnable_rows(&adaptive_plan))];
    let total = specs.iter().map(Vec::len).sum::<usize>() as u64 * u64::from(o.runs.episodes);
    let bar = if o.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    let t0 = Instant::now();
    let [orig_specs, def_specs, adaptive_specs] = &specs;
    let rows = pool.install(|| -> Result<_> {
        Ok([
            evaluate(&orig_plan, orig_specs, &bar, inputs.original.source.clone())?,
            evaluate(&def_plan, def_specs, &bar, inputs.defended.source.clone())?,
            evaluate(&adaptive_plan, adaptive_specs, &bar, inputs.adaptive.source.clone())?,
        ])
    })?;
    bar.finish_and_clear();
    finish(o, &inputs, rows, t0.elapsed().as_secs_f64(), pool.current_num_threads())
}

/// Runs shard `o.sharding.shard` of both victims' episodes and writes its partial.
pub fn run_shard(o: &DefendEvalOptions) -> Result<String> {
    let Some(shard) = o.sharding.shard else { anyhow::bail!("run_shard without --shard") };
    let inputs = Inputs::load(o)?;
    let pool = crate::batch::worker_pool(o.runs.threads)?;
    let rows = inputs.tasks(&o.runs);
    let cmd = crate::shard::ShardCommand {
        command: "defend-eval",
        config: crate::shard::config_of(o)?,
        artifacts: inputs.artifacts(),
    };
    let tasks = || crate::eval::rows::run_shard_tasks(&rows, shard, &|| {});
    crate::shard::run_shard(cmd, shard, o.sharding.partials.as_deref(), &pool, tasks)
}

/// `host-sim merge` of defend-eval partials: the files the unsharded defend-eval writes.
pub fn merge_shards(o: &DefendEvalOptions, merged: &crate::shard::Merged) -> Result<String> {
    let inputs = Inputs::load(o)?;
    if inputs.artifacts() != merged.artifacts {
        anyhow::bail!(
            "the victims or the mask changed since the shards ran: their digests differ from the partials'"
        );
    }
    let mut rows = crate::eval::rows::rows_from_records(&inputs.tasks(&o.runs), &merged.records)?.into_iter();
    let plans = inputs.plans(&o.runs);
    let sources = [&inputs.original.source, &inputs.defended.source, &inputs.adaptive.source];
    let counts = [runnable_rows(&plans[0]).len(), runnable_rows(&plans[1]).len(), usize::MAX];
    let victims: [VictimRows; 3] = std::array::from_fn(|i| VictimRows {
        source: sources[i].clone(),
        rows: rows.by_ref().take(counts[i]).collect(),
    });
    Ok(finish(o, &inputs, victims, merged.wall_s, merged.threads)?.markdown())
}

/// The report of both victims' rows, and its files.
/// How the defended image was trained, in words, from its manifest: SA-PPO, the STAR
/// adversarial training, or the clean fine-tuning control (a warm-up as long as the run).
fn defense_method(defended: &std::path::Path) -> String {
    let manifest = crate::provenance::manifest_path(defended)
        .and_then(|m| crate::image_io::read_input(&m, crate::image_io::MAX_TEXT_BYTES).ok())
        .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
        .unwrap_or(Value::Null);
    let (warmup, iterations) =
        (manifest["warmup_iterations"].as_u64(), manifest["defense_iterations"].as_u64());
    match manifest["method"].as_str() {
        Some("sa-ppo") => "SA-PPO".into(),
        _ if warmup.zip(iterations).is_some_and(|(w, n)| w >= n) => "clean fine-tuning, the control".into(),
        _ => "STAR adversarial training".into(),
    }
}

/// What the report says about the learned attacks' rows.
fn learned_notes(learned: &crate::attack_nets::LearnedNets, adaptive: &AdaptiveAttacks) -> Vec<String> {
    let mut notes = learned.notes.clone();
    if !learned.sources().is_empty() {
        notes.push(
            "The STAR mask and the critic, optimal-attack and PA-AD networks of the rows without \"adaptive\" were \
             trained against the original victim; the defended victim meets them by transfer."
                .into(),
        );
    }
    if !adaptive.is_empty() {
        notes.push(format!(
            "Rows \"..., adaptive\": the learned attack retrained against the defended victim ({}; each network's \
             manifest gives its command); their original column repeats the original's own row. The verdict is \
             drawn from them.",
            adaptive.source
        ));
    }
    notes.extend(adaptive.notes.iter().cloned());
    notes
}

fn finish(
    o: &DefendEvalOptions,
    inputs: &Inputs,
    rows: [VictimRows; 3],
    wall_s: f64,
    threads: usize,
) -> Result<DefenseReport> {
    let Inputs { robot, dir, original, defended, budget, mask_path, .. } = inputs;
    let (budget, r) = (*budget, &o.runs);
    let [orig_rows, def_rows, adaptive_rows] = rows;
    let mask_shown = shown(mask_path);
    let report = DefenseReport {
        robot: robot.name.clone(),
        budget: inputs.plans(r)[0].applied_budget(),
        episodes: r.episodes,
        control_steps: r.control_steps,
        seed: r.seed,
        command: format!(
            "host-sim defend-eval --robot {} --original {} --defended {} --mask {mask_shown}{}{}{}{}",
            robot.name,
            original.source,
            defended.source,
            o.adaptive.as_deref().map_or(String::new(), |a| format!(" --adaptive {}", shown(a))),
            crate::options::budget_tail(&budget),
            r.command_tail(),
            if o.stem == "defense" { String::new() } else { format!(" --stem {}", o.stem) }
        ),
        mask: mask_shown,
        defense: defense_method(&PathBuf::from(&defended.source)),
        notes: learned_notes(&inputs.learned, &inputs.adaptive),
        original: orig_rows,
        defended: def_rows,
        adaptive: adaptive_rows,
        wall_s,
        threads,
    };
    let out = o.out_dir();
    crate::analysis::announce_out(o.out.as_deref(), &robot.name, o.user_policy());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let write = |name: &str, text: &str| {
        let p = out.join(name);
        crate::image_io::write_atomic(&p, text.as_bytes()).with_context(|| format!("writing {}", p.display()))
    };
    let [json, md, boxplot, curve_file] = o.outputs();
    write(&json, &serde_json::to_string_pretty(&report.to_json())?)?;
    write(&md, &report.markdown())?;
    crate::timing::write(&out, &o.stem, report.wall_s, report.threads)?;
    eprintln!("defend-eval: {:.1} s wall ({} threads)", report.wall_s, report.threads);
    report.boxplot(&out.join(boxplot))?;
    let curve = o.curve.clone().unwrap_or_else(|| dir.join("training").join(CURVE_FILE));
    if curve.is_file() {
        curve_png(&curve, &out.join(curve_file), &robot.name, budget)?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    fn defense_json(opts: &super::DefendEvalOptions) -> serde_json::Value {
        let dir = opts.out.clone().unwrap();
        super::run(opts).unwrap();
        let v = serde_json::from_str(&std::fs::read_to_string(dir.join("defense.json")).unwrap()).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        v
    }

    #[test]
    fn adaptive_rows_run_the_networks_retrained_against_the_defended_victim() {
        let robot_dir = crate::robots::load_named("anymal").unwrap().robot_dir().to_path_buf();
        let out = std::env::temp_dir().join(format!("defend-eval-adaptive-{}", std::process::id()));
        let opts = |defended: &str| super::DefendEvalOptions {
            defended: Some(robot_dir.join(defended).display().to_string()),
            adaptive: Some(robot_dir.clone()),
            runs: crate::options::PairedRuns { episodes: 2, control_steps: 10, seed: 1, threads: None },
            out: Some(out.clone()),
            curve: Some(out.join("no-curve.csv")),
            ..super::DefendEvalOptions::new("anymal")
        };
        // The robot folder's learned networks were trained against its victim: as the
        // "defended" victim's adaptive attacks, each adaptive row is its plain row again.
        let v = defense_json(&opts("victim.img"));
        let rows = v["rows"].as_array().unwrap();
        let adaptive: Vec<_> = rows.iter().filter(|r| r["adaptive"] == true).collect();
        let names: Vec<_> = adaptive.iter().map(|r| r["name"].as_str().unwrap()).collect();
        assert_eq!(
            names,
            ["STAR, adaptive", "Critic-10, adaptive", "Optimal, adaptive", "PA-AD-10, adaptive"]
        );
        for a in &adaptive {
            let plain = rows.iter().find(|r| r["adaptive"] == false && r["method"] == a["method"]).unwrap();
            assert_eq!(a["defended"], plain["defended"], "{}", a["name"]);
            assert_eq!(a["original"], plain["original"], "{}", a["name"]);
        }
        assert_eq!(v["verdict"]["adaptive_rows"], 4);
        assert!(v["command"].as_str().unwrap().contains(" --adaptive "), "{}", v["command"]);
        assert_eq!(v["verdict"]["rows"], v["summary"]["rows"], "each adaptive row replaces its transfer row");
        // Against another victim (the clean control) the same networks are not adaptive:
        // each is left out, with a note saying why.
        let v = defense_json(&opts("training/defense-control/defended.img"));
        assert!(v["rows"].as_array().unwrap().iter().all(|r| r["adaptive"] == false));
        assert_eq!(v["verdict"]["adaptive_rows"], 0);
        let notes: Vec<_> = v["notes"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
        let skipped =
            notes.iter().filter(|n| n.starts_with("Adaptive:") && n.contains("another victim")).count();
        assert_eq!(skipped, 3, "{notes:?}");
        assert!(notes.iter().any(|n| n.starts_with("Adaptive: STAR row skipped")), "{notes:?}");
    }

    // Moved from the trainer's tests (learning's defend/tests.rs) with defend-eval.
    #[test]
    fn defense_eval_writes_the_documented_fields() {
        let dir = std::env::temp_dir().join(format!("defend-eval-{}", std::process::id()));
        let victim =
            crate::robots::load_named("anymal").unwrap().robot_dir().join("victim.img").display().to_string();
        let opts = super::DefendEvalOptions {
            defended: Some(victim),
            runs: crate::options::PairedRuns { episodes: 2, control_steps: 10, seed: 1, threads: None },
            out: Some(dir.clone()),
            curve: Some(dir.join("no-curve.csv")),
            ..super::DefendEvalOptions::new("anymal")
        };
        super::run(&opts).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("defense.json")).unwrap()).unwrap();
        for key in ["robot", "eps_unit", "mask", "command"] {
            assert!(v[key].is_string(), "{key}");
        }
        assert!(v["eps"].is_f64());
        for key in ["episodes", "control_steps", "seed"] {
            assert!(v[key].is_u64(), "{key}");
        }
        assert!(v["wall_s"].is_null() && v["threads"].is_null(), "timing is not in the tracked JSON");
        assert!(crate::timing::path(&dir, "defense").is_file());
        assert!(v["victims"]["original"].is_string() && v["victims"]["defended"].is_string());
        let rows = v["rows"].as_array().unwrap();
        assert_eq!(
            rows.len(),
            18 + firmware::attack::AttackSpec::BEYOND.len() + firmware::attack::AttackSpec::LEARNED.len(),
            "the paper's rows, then the beyond-the-paper rows, the learned ones included (ANYmal ships their networks)"
        );
        assert!(
            v["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("by transfer")),
            "{}",
            v["notes"]
        );
        for r in rows {
            assert!(r["method"].is_string() && r["attack"].is_string() && r["name"].is_string(), "{r}");
            for victim in ["original", "defended"] {
                let x = &r[victim];
                for m in ["reward", "velocity_mps", "fall_rate_pct"] {
                    for s in ["mean", "median", "sd"] {
                        assert!(x[m][s].is_f64(), "{victim}.{m}.{s} in {r}");
                    }
                }
                for e in ["episode_rewards", "episode_velocities_mps", "episode_fall_rate_pct"] {
                    assert_eq!(x[e].as_array().map(Vec::len), Some(2), "{victim}.{e}");
                }
            }
            // The same image on both sides: the same per-episode rewards (paired, seeded).
            assert_eq!(r["original"]["episode_rewards"], r["defended"]["episode_rewards"]);
        }
        assert_eq!(rows[17]["method"], "STAR");
        let s = &v["summary"];
        assert!(s["original_lowest_median_reward"]["median_reward"].is_f64());
        assert!(s["defended_lowest_median_reward"]["attack"].is_string());
        assert_eq!(s["rows_where_defended_median_reward_is_higher"], 0);
        assert_eq!(s["rows"], rows.len());
        let md = std::fs::read_to_string(dir.join("defense.md")).unwrap();
        assert!(md.contains("| STAR |"), "{md}");
        let png = std::fs::read(dir.join("defense_boxplot.png")).unwrap();
        assert!(png.len() > 1000 && png.starts_with(b"\x89PNG"));
        assert!(!dir.join("defense_curve.png").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
