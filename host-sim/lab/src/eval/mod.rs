//! `host-sim eval`: the attack comparison tables (the STAR paper's Tables II and III).
//!
//! Every row of [`AttackSpec::TABLE`](firmware::attack::AttackSpec::TABLE) (No Attack,
//! Random, FGSM, DI2-/MI-/NI-/R+FGSM, PGD, TPGD, EOT-PGD at 10 and 20 steps, STAR) runs
//! `--episodes` (20) episodes of `--control-steps` (400 x 10 ms) against the same victim,
//! acting on its mean action, from the same seeded starts (paired rows), with the same
//! L-infinity budget `eps`, in raw sensor units (`--eps-unit raw`: each dimension's bound is
//! `eps / std_i` of the victim's normaliser, the same physical bound on any victim) or in
//! normalised observation units (`--eps-unit normalised`, the SA-PPO convention). With
//! neither `--eps` nor `--eps-unit` every robot runs in both units, its default first.
//! Metrics and their arithmetic: [`metrics`]; STAR's paired tests: [`significance`]; the
//! paper's own tables and the rank agreement with them: [`paper`]; outputs: [`table`]
//! (terminal, `attacks_<unit>.md`, `attacks_<unit>.csv`) and [`report`]
//! (`attacks_<unit>.json`).
//!
//! ```sh
//! host-sim eval                                  # both robots, shipped victims and masks
//! host-sim eval --robot aliengo --eps 0.05 --episodes 20 --seed 2 --out /tmp/t --json all.json
//! host-sim eval --robot anymal --victim nominal --episodes 2 --control-steps 50   # smoke test
//! ```
//!
//! Defaults: `robots/<robot>/victim.img` (an error naming the path if absent), the mask of
//! the unit (`robots/<robot>/mask_<unit>.img`, else `mask.img`; the STAR row is skipped
//! with a note if absent, and a mask whose manifest names another unit or victim gets a
//! warning in the notes), eps from `robot.toml`'s `attack.eps` and `attack.eps_unit`,
//! files in `results/<robot>/`. The report's `command` field
//! reproduces the table; `--threads` changes the wall time only.

pub mod inputs;
pub mod metrics;
pub mod paper;
pub mod report;
pub mod rows;
pub mod significance;
pub mod table;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};

use crate::batch::worker_pool;
use crate::eval::inputs::{resolve_mask, resolve_victim, MaskChoice, VictimChoice, VICTIM_FILE};
use crate::eval::report::{EvalMeta, RobotEval};
use crate::eval::rows::{run_rows, runnable_rows, Plan};
use crate::options::{BudgetOptions, PairedRuns};
use crate::robot_config::RobotConfig;
use firmware::attack::{BudgetSpec, BudgetUnit};

pub use crate::robots::ALL_ROBOTS;

impl crate::shard::ShardedConfig for EvalOptions {
    fn check(&self) -> Result<()> {
        self.budget.check().and_then(|()| self.runs.check()).map_err(anyhow::Error::msg)
    }
}

/// The options of `host-sim eval`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EvalOptions {
    /// Robot: anymal, aliengo, or all.
    pub robot: String,
    /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
    pub victim: Option<String>,
    /// STAR mask image (default: robots/<robot>/mask.img; STAR is skipped with a note if
    /// that does not exist).
    pub mask: Option<PathBuf>,
    /// The attack budget and its unit.
    pub budget: BudgetOptions,
    /// Episodes, their length, seed and threads.
    pub runs: PairedRuns,
    /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table. Every row
    /// reads the same noise draw (rows stay paired).
    pub sensors: Option<PathBuf>,
    /// Also write every robot's report here as one JSON document `{"robots": [...]}`.
    pub json: Option<PathBuf>,
    /// Output folder for attacks.md/.csv/.json (default: results/<robot>/ for the shipped
    /// victim, NAME-results/<robot>/ beside a --victim image NAME.img; with --robot all,
    /// DIR/<robot>/). Wall times go to the terminal and the ignored attacks_*.timing.json.
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[serde(skip)]
    pub quiet: bool,
    /// Run every row with the firmware's sensor-consistency monitor acting, at robot.toml's
    /// `[monitor]` tolerances: `flag`, `substitute` or `safe-mode`. The tables go to
    /// attacks_<unit>_monitor-<action>.* beside the plain ones (alarm rates: `host-sim monitor`).
    #[serde(with = "plant::named::optional")]
    pub monitor: Option<firmware::monitor::MonitorAction>,
    /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

impl EvalOptions {
    /// Command-line defaults for `robot`, quiet.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.into(),
            victim: None,
            mask: None,
            budget: BudgetOptions::default(),
            runs: PairedRuns::default(),
            sensors: None,
            json: None,
            out: None,
            quiet: true,
            monitor: None,
            sharding: Default::default(),
        }
    }
}

/// One robot in one budget unit, ready to run.
pub(crate) struct Job {
    robot: RobotConfig,
    pub(crate) victim: VictimChoice,
    mask: MaskChoice,
    /// The learned attacks' networks (critic, optimal, PA-AD) the robot ships.
    learned: crate::attack_nets::LearnedNets,
    pub(crate) budget: BudgetSpec,
    out: PathBuf,
    /// Plain-words warnings about the mask (trained in another unit or on another victim).
    warnings: Vec<String>,
}

/// The units to evaluate: the one `--eps-unit` names, else (with no `--eps` either) both,
/// the robot's default first, so the main job shows both conventions.
pub(crate) fn units(opts: &EvalOptions, robot: &RobotConfig) -> Vec<BudgetUnit> {
    match (opts.budget.eps_unit, opts.budget.eps) {
        (Some(u), _) => vec![u],
        (None, Some(_)) => vec![robot.attack_budget.unit],
        (None, None) => {
            let first = robot.attack_budget.unit;
            std::iter::once(first).chain(BudgetUnit::ALL.into_iter().filter(|u| *u != first)).collect()
        }
    }
}

/// The files of one table: `attacks_<unit>.{md,csv,json}`, or with the monitor acting
/// `attacks_<unit>_monitor-<action>.{md,csv,json}`.
pub fn table_stem(unit: BudgetUnit, monitor: Option<firmware::monitor::MonitorAction>) -> String {
    match monitor {
        None => format!("attacks_{}", unit.name()),
        Some(a) => format!("attacks_{}_monitor-{}", unit.name(), a.name()),
    }
}

/// Runs the evaluation `opts` asks for, writes its files, returns the reports.
pub fn run(opts: &EvalOptions) -> Result<Vec<RobotEval>> {
    check_options(opts)?;
    let mut jobs = Vec::new();
    for name in robot_names(opts)? {
        let robot = crate::robots::load_named(&name)?;
        for unit in units(opts, &robot) {
            jobs.push(prepare(opts, &name, unit)?);
        }
    }
    let pool = worker_pool(opts.runs.threads)?;
    if let Some(shard) = opts.sharding.shard {
        run_shard(opts, &jobs, shard, &pool)?;
        return Ok(Vec::new());
    }
    let total: usize = jobs.iter().map(|j| runnable_rows(&plan(j, opts)).len()).sum();
    let bar = progress_bar(opts.quiet, total as u64 * u64::from(opts.runs.episodes));
    let mut reports = Vec::new();
    for job in &jobs {
        let report =
            pool.install(|| evaluate(&plan(job, opts), meta(job, opts), pool.current_num_threads(), &bar))?;
        write_files(&report, &job.out, &table_stem(job.budget.unit, opts.monitor))?;
        reports.push(report);
    }
    bar.finish_and_clear();
    if let Some(path) = &opts.json {
        let doc = serde_json::json!({ "robots": reports.iter().map(RobotEval::to_json).collect::<Vec<_>>() });
        write_text(path, &serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(reports)
}

fn check_options(opts: &EvalOptions) -> Result<()> {
    if let Some(eps) = opts.budget.eps {
        crate::options::check_eps(eps).map_err(anyhow::Error::msg)?;
    }
    opts.runs.check().map_err(anyhow::Error::msg)?;
    Ok(())
}

fn robot_names(opts: &EvalOptions) -> Result<Vec<String>> {
    if opts.robot != "all" {
        return Ok(vec![opts.robot.clone()]);
    }
    let image_flag = opts.mask.is_some() || opts.victim.as_deref().is_some_and(|v| v != "nominal");
    if image_flag {
        bail!("--victim PATH and --mask PATH name one robot's images: use them with --robot anymal|aliengo");
    }
    Ok(ALL_ROBOTS.iter().map(|s| s.to_string()).collect())
}

pub(crate) fn prepare(opts: &EvalOptions, name: &str, unit: BudgetUnit) -> Result<Job> {
    let robot = crate::robots::load_named(name)?;
    let mut robot = crate::options::plant_overrides(robot, None, opts.sensors.as_deref())?;
    if let Some(action) = opts.monitor {
        robot.monitor.action = action;
    }
    let dir = crate::robots::robots_dir().join(name);
    let victim = resolve_victim(opts.victim.as_deref(), &dir.join(VICTIM_FILE), &robot)?;
    let mask = resolve_mask(opts.mask.as_deref(), &crate::provenance::default_mask_path(&dir, unit), &robot)?;
    let warnings = match &mask {
        MaskChoice::Loaded { path, .. } => {
            crate::provenance::star_mask_warnings(path, unit, victim.body.as_ref().digest())
        }
        MaskChoice::Missing(_) => Vec::new(),
    };
    let learned =
        crate::attack_nets::LearnedNets::shipped(&dir, &robot, unit, victim.body.as_ref().digest())?;
    let out = match &opts.out {
        Some(d) if opts.robot == "all" => d.join(name),
        Some(d) => d.clone(),
        None => {
            crate::analysis::announce_out(None, name, opts.victim.as_deref());
            crate::analysis::default_out(None, name, opts.victim.as_deref())
        }
    };
    let budget =
        BudgetOptions { eps_unit: Some(unit), ..opts.budget }.spec(&robot).map_err(anyhow::Error::msg)?;
    Ok(Job { robot, victim, mask, learned, budget, out, warnings })
}

pub(crate) fn plan<'a>(job: &'a Job, opts: &EvalOptions) -> Plan<'a> {
    Plan {
        robot: &job.robot,
        victim: job.victim.body.as_ref(),
        nets: job.learned.nets(match &job.mask {
            MaskChoice::Loaded { body, .. } => Some(body.get()),
            MaskChoice::Missing(_) => None,
        }),
        budget: job.budget,
        episodes: opts.runs.episodes,
        control_steps: opts.runs.control_steps,
        seed: opts.runs.seed,
    }
}

fn meta(job: &Job, opts: &EvalOptions) -> EvalMeta {
    let (mask, mut extra_notes) = match &job.mask {
        MaskChoice::Loaded { path, .. } => (Some(inputs::shown(path)), vec![]),
        MaskChoice::Missing(note) => (None, vec![note.clone()]),
    };
    extra_notes.extend(job.warnings.iter().map(|w| format!("Warning: {w}")));
    extra_notes.extend(job.learned.notes.iter().cloned());
    if opts.monitor.is_some() {
        let m = &job.robot.monitor;
        extra_notes.push(format!(
            "Sensor-consistency monitor: {} at robot.toml's tolerances (joint velocity {} rad/s, gravity-axis norm {}, angular velocity {} rad/s); its alarm rates per attack: `host-sim monitor`.",
            m.action.name(),
            m.joint_vel_tol,
            m.up_norm_tol,
            m.ang_vel_tol
        ));
    }
    if !job.robot.sensors.is_ideal() {
        extra_notes
            .push(format!("Sensors: {}; every row reads the same draw.", job.robot.sensors.describe()));
    }
    EvalMeta {
        robot: job.robot.name.clone(),
        budget: job.victim.body.as_ref().budget(&job.budget),
        episodes: opts.runs.episodes,
        control_steps: opts.runs.control_steps,
        seed: opts.runs.seed,
        victim: job.victim.source.clone(),
        command: command_line(job, opts, mask.as_deref()),
        mask,
        extra_notes,
    }
}

/// The command that reproduces one robot's table (everything explicit but the thread
/// count, which does not change the results).
fn command_line(job: &Job, opts: &EvalOptions, mask: Option<&str>) -> String {
    let mask = mask.map(|m| format!(" --mask {m}")).unwrap_or_default();
    let sensors = opts.sensors.as_ref().map(|p| format!(" --sensors {}", p.display())).unwrap_or_default();
    let monitor = opts.monitor.map(|a| format!(" --monitor {}", a.name())).unwrap_or_default();
    format!(
        "host-sim eval --robot {} --victim {}{mask}{sensors}{} --episodes {} --control-steps {} --seed {}{monitor}",
        job.robot.name,
        job.victim.source,
        crate::options::budget_tail(&job.budget),
        opts.runs.episodes,
        opts.runs.control_steps,
        opts.runs.seed
    )
}

/// Runs every runnable row of `plan` on the current rayon pool (`threads` workers, for the
/// report), advancing `bar` per episode.
pub fn evaluate(
    plan: &Plan<'_>,
    meta: EvalMeta,
    threads: usize,
    bar: &indicatif::ProgressBar,
) -> Result<RobotEval> {
    let specs = runnable_rows(plan);
    let t0 = Instant::now();
    let on_row = |spec: firmware::attack::AttackSpec| {
        bar.set_message(format!("{} {}", plan.robot.name, significance::row_name(spec)));
    };
    let rows = run_rows(plan, &specs, &|| bar.inc(1), &on_row)
        .with_context(|| format!("evaluating attacks on {}", plan.robot.name))?;
    Ok(RobotEval::new(meta, rows, t0.elapsed().as_secs_f64(), threads))
}

pub(crate) fn progress_bar(quiet: bool, len: u64) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg:<20} episodes {pos}/{len} [{elapsed}, eta {eta}]")
    {
        bar.set_style(style);
    }
    bar
}

/// Writes STEM.md, STEM.csv and STEM.json into `dir` (created if needed), the same bytes
/// on every run of the same command, and the wall time to the ignored STEM.timing.json
/// ([`crate::timing`]).
pub fn write_files(report: &RobotEval, dir: &Path, stem: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_text(&dir.join(format!("{stem}.md")), &table::markdown(report))?;
    write_text(&dir.join(format!("{stem}.csv")), &table::csv(report))?;
    write_text(&dir.join(format!("{stem}.json")), &serde_json::to_string_pretty(&report.to_json())?)?;
    crate::timing::write(dir, stem, report.wall_s, report.threads)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::image_io::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// The digests of every job's victim, mask and learned attacks' networks, as partials
/// record them.
fn artifacts(jobs: &[Job]) -> std::collections::BTreeMap<String, String> {
    crate::shard::digests(jobs.iter().flat_map(|job| {
        let key = format!("{} {}", job.robot.name, job.budget.unit.name());
        let mask = match &job.mask {
            MaskChoice::Loaded { body, .. } => Some(crate::victim::mask_digest(body.get())),
            MaskChoice::Missing(_) => None,
        };
        let mut named = vec![
            (format!("{key} victim"), Some(job.victim.body.as_ref().digest())),
            (format!("{key} mask"), mask),
        ];
        named.extend(job.learned.digests().map(|(what, d)| (format!("{key} {what}"), d)));
        named
    }))
}

/// Runs shard `shard`'s episodes and writes its partial.
fn run_shard(
    opts: &EvalOptions,
    jobs: &[Job],
    shard: crate::shard::Shard,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    let plans: Vec<Plan<'_>> = jobs.iter().map(|j| plan(j, opts)).collect();
    let bar = progress_bar(opts.quiet, 0);
    let rows = crate::eval::rows::plan_rows(&plans);
    let cmd = crate::shard::ShardCommand {
        command: "eval",
        config: crate::shard::config_of(opts)?,
        artifacts: artifacts(jobs),
    };
    let line = crate::shard::run_shard(cmd, shard, opts.sharding.partials.as_deref(), pool, || {
        crate::eval::rows::run_shard_tasks(&rows, shard, &|| bar.inc(1))
    })?;
    bar.finish_and_clear();
    eprint!("{line}");
    Ok(())
}

/// `host-sim merge` of eval partials: the reports the unsharded `eval` writes, from the
/// merged episodes (the artifacts must still have the digests the partials name).
pub fn merge_shards(opts: &EvalOptions, merged: &crate::shard::Merged) -> Result<String> {
    let mut jobs = Vec::new();
    for name in robot_names(opts)? {
        let robot = crate::robots::load_named(&name)?;
        for unit in units(opts, &robot) {
            jobs.push(prepare(opts, &name, unit)?);
        }
    }
    if artifacts(&jobs) != merged.artifacts {
        bail!("the victims or masks changed since the shards ran: their digests differ from the partials'");
    }
    let plans: Vec<Plan<'_>> = jobs.iter().map(|j| plan(j, opts)).collect();
    let rows = crate::eval::rows::plan_rows_from_records(&plans, &merged.records)?;
    let mut reports = Vec::new();
    for (job, rows) in jobs.iter().zip(rows) {
        let report = RobotEval::new(meta(job, opts), rows, merged.wall_s, merged.threads);
        write_files(&report, &job.out, &table_stem(job.budget.unit, opts.monitor))?;
        reports.push(report);
    }
    if let Some(path) = &opts.json {
        let doc = serde_json::json!({ "robots": reports.iter().map(RobotEval::to_json).collect::<Vec<_>>() });
        write_text(path, &serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(reports.iter().map(|r| format!("{}\n", table::terminal(r))).collect())
}
