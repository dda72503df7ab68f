//! `host-sim check SPEC.toml`: a robustness and timing gate for a controller's CI.
//!
//! The spec ([`spec`]) names a robot, a policy image and the paired episodes, then lists
//! assertions: clean bounds, the largest losses allowed under attacks and sensor faults
//! (paired against the clean episodes, optionally with a one-sided significance test), the
//! firmware's worst control tick in QEMU, the trajectory digests against a golden file,
//! and host/Cortex-M parity. Every row runs the same controller path as `eval` and `pil`.
//!
//! Exit codes (see `main.rs`): 0 when every assertion holds, 1 when any fails ([`Failed`]),
//! 2 when the spec or an input is unusable (the message names the field or file).

pub mod assertion;
mod output;
pub mod spec;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AttackSpec, Budget, BudgetUnit};

use self::assertion::{equal, loss_bound, safe_mode, Assertion, Better, Loss};
use self::spec::{Expectation, Fault, LossBounds, PolicyRef, Spec};
use crate::batch::{run_batch, EvalSetup};
use crate::episode::EpisodeConfig;
use crate::eval::inputs::{resolve_victim, VictimChoice, VICTIM_FILE};
use crate::eval::metrics::EpisodeMetrics;
use crate::options::BudgetOptions;
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// The options of `host-sim check`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CheckOptions {
    /// The gate's spec (TOML; the format is in host-sim/lab/src/check/spec.rs, examples in checks/).
    pub spec: PathBuf,
    /// Write a JUnit XML report here (GitLab, Jenkins and GitHub test reporters read it).
    pub junit: Option<PathBuf>,
    /// Write the report as JSON here (also a `--compare` baseline).
    pub json: Option<PathBuf>,
    /// Write a markdown summary here, fit for a pull-request comment.
    pub markdown: Option<PathBuf>,
    /// Record this run's digests and measured values as the spec's golden file.
    pub update_golden: bool,
    /// Report the change of every measured value against an earlier `--json` report or
    /// golden file (regressions in bold).
    pub compare: Option<PathBuf>,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    #[serde(skip)]
    pub threads: Option<usize>,
    /// No per-row progress lines on stderr.
    #[serde(skip)]
    pub quiet: bool,
    /// `--shard I/N` and `--partials DIR`: run one shard of the gate's tasks (episodes,
    /// timing checks, the parity check).
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

impl CheckOptions {
    /// Defaults for `spec`, quiet.
    pub fn new(spec: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            junit: None,
            json: None,
            markdown: None,
            update_golden: false,
            compare: None,
            threads: None,
            quiet: true,
            sharding: Default::default(),
        }
    }
}

/// The gate failed: at least one assertion did not hold (exit code 1). `summary` is the
/// terminal report.
#[derive(Debug, thiserror::Error)]
#[error("{failed} of {total} assertions failed")]
pub struct Failed {
    /// The terminal report.
    pub summary: String,
    /// Assertions that failed.
    pub failed: usize,
    /// Assertions in all.
    pub total: usize,
}

/// One measured value against a baseline's (`--compare`).
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// Assertion name.
    pub name: String,
    /// The baseline's value, as shown.
    pub before: String,
    /// This run's value, as shown.
    pub after: String,
    /// Whether it moved the wrong way.
    pub regression: bool,
}

/// What a gate run found.
#[derive(Clone, Debug)]
pub struct CheckReport {
    /// The spec.
    pub spec: Spec,
    /// The policy as run (`nominal` or the image path).
    pub policy: String,
    /// Every assertion, in spec order.
    pub assertions: Vec<Assertion>,
    /// Every row's trajectory digest (FNV-1a over its episodes' digests), by row name.
    pub digests: BTreeMap<String, String>,
    /// Against `--compare`'s baseline, when given.
    pub changes: Option<Vec<Change>>,
    /// Wall time (s).
    pub wall_s: f64,
}

impl CheckReport {
    /// Assertions that failed.
    pub fn failures(&self) -> usize {
        self.assertions.iter().filter(|a| !a.passed).count()
    }
}

/// Runs the gate, writes the files `o` names and the golden file when asked; `Err(Failed)`
/// (downcast it) when an assertion failed, any other error when an input is bad. With
/// `--shard`, runs only that shard's tasks and writes its partial (`host-sim merge` then
/// concludes the gate).
pub fn execute(o: &CheckOptions) -> Result<String> {
    if let Some(shard) = o.sharding.shard {
        return run_shard(o, shard);
    }
    conclude(run(o)?, o)
}

/// Writes the report's files and says whether the gate passed.
fn conclude(report: CheckReport, o: &CheckOptions) -> Result<String> {
    output::write_files(&report, o)?;
    let text = output::terminal(&report);
    match report.failures() {
        0 => Ok(text),
        failed => Err(Failed { summary: text, failed, total: report.assertions.len() }.into()),
    }
}

/// Runs every row and assertion of the spec.
pub fn run(o: &CheckOptions) -> Result<CheckReport> {
    let t0 = Instant::now();
    let spec = spec::Spec::load(&o.spec)?;
    let gate = Gate::new(&spec, o)?;
    gate.check_inputs(o)?;
    let plans = gate.plans()?;
    let rows = plans.iter().map(|p| gate.run_row(p)).collect::<Result<Vec<_>>>()?;
    let timing = spec.timing.iter().map(|t| gate.timing(t)).collect::<Result<Vec<_>>>()?;
    let parity = spec.parity.as_ref().map(|p| gate.parity(p)).transpose()?;
    let measured = Measured { rows, timing, parity };
    gate.report(o, &plans, measured, t0.elapsed().as_secs_f64())
}

/// What the gate measured, in spec order: every row's episodes, every timing check's
/// assertions and the parity assertion.
struct Measured {
    rows: Vec<Row>,
    timing: Vec<Vec<Assertion>>,
    parity: Option<Assertion>,
}

/// One episode of a row, as the gate needs it (what a shard's partial records per task).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckEpisode {
    /// Reward, velocity and falls.
    pub metrics: EpisodeMetrics,
    /// The FNV-1a digest of its trajectory.
    pub trace_digest: u64,
}

/// The spec is read, and checked, when the gate runs.
impl crate::shard::ShardedConfig for CheckOptions {
    fn check(&self) -> Result<()> {
        Ok(())
    }
}

/// Runs shard `shard`'s tasks and writes its partial.
fn run_shard(o: &CheckOptions, shard: crate::shard::Shard) -> Result<String> {
    let spec = spec::Spec::load(&o.spec)?;
    let gate = Gate::new(&spec, o)?;
    gate.check_inputs(o)?;
    let plans = gate.plans()?;
    let setups: Vec<_> = plans.iter().map(|p| (gate.setup(p), spec.episodes)).collect();
    let tasks = || {
        let record = |_, r: &crate::episode::EpisodeResult| CheckEpisode::of(r);
        let (mut records, episodes) = crate::batch::run_episode_tasks(&setups, shard, &|| {}, &record)?;
        let tasks = episodes + spec.timing.len() + usize::from(spec.parity.is_some());
        for (j, t) in spec.timing.iter().enumerate().filter(|(j, _)| shard.owns(episodes + j)) {
            let started = Instant::now();
            records.push(crate::shard::TaskRecord::new(episodes + j, started, gate.timing(t)?)?);
        }
        if let Some(p) = spec.parity.as_ref().filter(|_| shard.owns(tasks - 1)) {
            let started = Instant::now();
            records.push(crate::shard::TaskRecord::new(tasks - 1, started, gate.parity(p)?)?);
        }
        Ok((records, tasks))
    };
    let cmd = crate::shard::ShardCommand {
        command: "check",
        config: crate::shard::config_of(o)?,
        artifacts: gate.artifacts(&plans),
    };
    crate::shard::run_shard(cmd, shard, o.sharding.partials.as_deref(), &gate.pool, tasks)
}

impl CheckOptions {
    /// The files named on the command line: the spec, `--compare` and the reports. The
    /// files the spec names are added by [`Gate::check_inputs`].
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        io.input("SPEC", &self.spec).input_opt("--compare", self.compare.as_ref());
        io.output_opt("--junit", self.junit.as_ref())
            .output_opt("--json", self.json.as_ref())
            .output_opt("--markdown", self.markdown.as_ref());
        io
    }
}

/// `host-sim merge` of check partials: the gate's report and files, from the merged tasks
/// (the spec and artifacts must still have the digests the partials name). A row's
/// seconds are the sum of its episodes' wall times.
pub fn merge_shards(o: &CheckOptions, merged: &crate::shard::Merged) -> Result<String> {
    let spec = spec::Spec::load(&o.spec)?;
    let gate = Gate::new(&spec, o)?;
    gate.check_inputs(o)?;
    let plans = gate.plans()?;
    if gate.artifacts(&plans) != merged.artifacts {
        bail!(
            "the spec, policy or masks changed since the shards ran: their digests differ from the partials'"
        );
    }
    let shape = TaskShape {
        rows: plans.len(),
        episodes: spec.episodes,
        timing: spec.timing.len(),
        parity: spec.parity.is_some(),
    };
    let measured = shape.measured(&merged.records, &merged.seconds)?;
    let report = gate.report(o, &plans, measured, merged.wall_s)?;
    conclude(report, o)
}

/// How a gate's tasks are laid out: `rows` x `episodes` episode tasks (row by row), then
/// `timing` timing checks, then the parity check if there is one.
#[derive(Clone, Copy, Debug)]
struct TaskShape {
    rows: usize,
    episodes: u32,
    timing: usize,
    parity: bool,
}

impl TaskShape {
    /// What was measured, from every task's record and wall time (task order).
    fn measured(&self, records: &[serde_json::Value], seconds: &[f64]) -> Result<Measured> {
        let episodes = self.rows * self.episodes as usize;
        let tasks = episodes + self.timing + usize::from(self.parity);
        if records.len() != tasks || seconds.len() != tasks {
            bail!("the partials hold {} tasks, the gate has {tasks}", records.len());
        }
        let (episode_records, checks) = records.split_at(episodes);
        let by_row: Vec<Vec<CheckEpisode>> =
            crate::batch::records_by_row((0..self.rows).map(|_| self.episodes), episode_records)?;
        let rows = by_row
            .into_iter()
            .zip(seconds[..episodes].chunks(self.episodes.max(1) as usize))
            .map(|(e, s)| Row::new(e, s.iter().sum()))
            .collect();
        let (timing, parity) = checks.split_at(self.timing);
        let timing = timing.iter().map(|r| serde_json::from_value(r.clone())).collect::<Result<_, _>>()?;
        let parity = parity.first().map(|r| serde_json::from_value(r.clone())).transpose()?;
        Ok(Measured { rows, timing, parity })
    }
}

/// `name`, or `name#2`, `name#3`... when a row of that name exists.
fn unique(taken: &[RowPlan], name: String) -> String {
    (1..)
        .map(|k| if k == 1 { name.clone() } else { format!("{name}#{k}") })
        .find(|n| taken.iter().all(|p| &p.name != n))
        .unwrap_or(name)
}

fn join(a: &str, b: &str) -> String {
    if a.is_empty() {
        b.into()
    } else {
        format!("{a}; {b}")
    }
}

fn timed(mut v: Vec<Assertion>, seconds: f64) -> Vec<Assertion> {
    v.iter_mut().for_each(|a| a.seconds = seconds);
    v
}

/// The loss assertions a [`LossBounds`] asks for.
fn losses(prefix: &str, clean: &[EpisodeMetrics], row: &[EpisodeMetrics], b: &LossBounds) -> Vec<Assertion> {
    [
        (Loss::RewardDrop, b.max_reward_drop_pct),
        (Loss::VelocityDrop, b.max_velocity_drop_pct),
        (Loss::FallRateRise, b.max_fall_rate_rise),
    ]
    .into_iter()
    .filter_map(|(loss, max)| max.map(|m| loss_bound(prefix, loss, clean, row, m, b.alpha)))
    .collect()
}

/// A `[clean]` assertion: name, bound, the episode figure, unit, and which way is better.
type CleanRow = (&'static str, Option<f64>, fn(&EpisodeMetrics) -> f64, &'static str, Better);

/// What a row of episodes checks.
#[derive(Clone, Debug)]
enum Role {
    /// The clean row: the `[clean]` bounds.
    Clean,
    /// An attack: its loss bounds against the clean row.
    Attack(LossBounds),
    /// A sensor fault: what it must do.
    Fault(Expectation),
}

/// One row of paired episodes the gate runs: the clean row, an attack or a sensor fault.
struct RowPlan {
    /// `clean`, `attack.fgsm@0.1raw`, `fault.dropout` (`#2`... when repeated).
    name: String,
    /// The robot, with the row's sensor fault.
    robot: RobotConfig,
    attack: AttackSpec,
    mask: Option<Params<MaskBody>>,
    budget: Budget,
    role: Role,
}

/// Why a fault row says nothing of its fault: the first episode in which the fault never
/// fired (its window counts from each restart, and every run from a start fell before it),
/// as a spec error naming the fault, its window and the episode's restarts.
fn fault_never_fired(p: &RowPlan, episodes: &[EpisodeMetrics], control_steps: u32) -> Option<String> {
    let fault = p.robot.sensors.fault?;
    let (k, e) = episodes.iter().enumerate().find(|(_, e)| e.faulted_frames == Some(0))?;
    let falls = (e.fall_rate_pct * f64::from(control_steps) / 100.0).round();
    Some(format!(
        "{}: the fault ({}) never fired in episode {k}: the robot fell {falls} times in its {control_steps} \
         control steps and restarted each time, and the window counts from each restart, so no run \
         from a start reached it; start the window earlier (fault from_tick) or use a steadier policy",
        p.name,
        fault.describe()
    ))
}

impl CheckEpisode {
    fn of(r: &crate::episode::EpisodeResult) -> Self {
        Self { metrics: EpisodeMetrics::of(r), trace_digest: r.summary.trace_digest }
    }
}

/// One row's paired episodes.
struct Row {
    episodes: Vec<EpisodeMetrics>,
    digest: String,
    seconds: f64,
}

impl Row {
    /// The row of `episodes` (episode order): the digest is FNV-1a over their digests.
    fn new(episodes: Vec<CheckEpisode>, seconds: f64) -> Self {
        let mut digest = firmware::digest::Digest::new();
        for e in &episodes {
            digest.bytes(&e.trace_digest.to_le_bytes());
        }
        let digest = format!("{:#018x}", digest.value());
        Self { episodes: episodes.iter().map(|e| e.metrics).collect(), digest, seconds }
    }
}

/// The spec's resolved inputs.
struct Gate<'s> {
    spec: &'s Spec,
    robot: RobotConfig,
    victim: VictimChoice,
    pool: rayon::ThreadPool,
    quiet: bool,
}

impl<'s> Gate<'s> {
    fn new(spec: &'s Spec, o: &CheckOptions) -> Result<Self> {
        let robot = crate::robots::load_named(&spec.robot).context("field `robot`")?;
        let explicit = match &spec.policy {
            PolicyRef::Shipped => None,
            PolicyRef::Nominal => Some("nominal".to_string()),
            PolicyRef::Path(p) => Some(p.display().to_string()),
        };
        let shipped = robot.robot_dir().join(VICTIM_FILE);
        let victim = resolve_victim(explicit.as_deref(), &shipped, &robot).context("field `policy`")?;
        let pool = crate::batch::worker_pool(o.threads)?;
        Ok(Self { spec, robot, victim, pool, quiet: o.quiet })
    }

    /// Checks the gate's files before any row runs: every file it reads and writes, the
    /// spec's own paths with the flags' (policy, masks, the golden file, read or with
    /// `--update-golden` written), through the one path check ([`crate::paths::Io::check`]),
    /// so that no report overwrites an input; then the files read at the end (the golden
    /// file, the `--compare` baseline) are read once, so a bad one is named at once.
    fn check_inputs(&self, o: &CheckOptions) -> Result<()> {
        self.check_paths(o)?;
        if self.spec.determinism && !o.update_golden {
            output::read_golden_digests(&self.spec.golden)?;
        }
        if let Some(baseline) = &o.compare {
            output::read_assertions(baseline)?;
        }
        Ok(())
    }

    /// [`Gate::check_inputs`]' path check.
    fn check_paths(&self, o: &CheckOptions) -> Result<()> {
        let mut io = o.paths();
        match &self.spec.policy {
            PolicyRef::Path(p) => io.input("the spec's policy", p),
            PolicyRef::Shipped => {
                io.input("the shipped victim (the spec's policy)", self.robot.robot_dir().join(VICTIM_FILE))
            }
            PolicyRef::Nominal => &mut io,
        };
        let spec = self.spec;
        let star = spec.attacks.iter().map(|a| a.attack).chain(spec.timing.iter().map(|t| t.attack));
        if star.chain(spec.parity.iter().map(|p| p.attack)).any(|a| a == AttackSpec::Star) {
            for unit in [BudgetUnit::Raw, BudgetUnit::Normalised] {
                io.input("the spec's mask", self.mask_path(unit));
            }
        }
        if o.update_golden {
            io.output("the spec's golden file (--update-golden)", &spec.golden);
        } else if spec.determinism {
            io.input("the spec's golden file", &spec.golden);
        }
        io.check().map_err(|crate::paths::PathClash(m)| anyhow::anyhow!("{}: {m}", spec.file.display()))
    }

    /// The budget of a row: the spec's eps and unit, robot.toml's where absent.
    fn budget(&self, eps: Option<f32>, unit: Option<BudgetUnit>) -> Result<firmware::attack::BudgetSpec> {
        BudgetOptions { eps, eps_unit: unit }.spec(&self.robot).map_err(anyhow::Error::msg)
    }

    /// `fgsm@0.1raw`, `pgd-20@0.5normalised`.
    fn budget_label(&self, attack: AttackSpec, eps: Option<f32>, unit: Option<BudgetUnit>) -> Result<String> {
        let b = self.budget(eps, unit)?;
        Ok(format!("{}@{}{}", crate::pil::attack_label(attack), b.eps, b.unit.name()))
    }

    /// The mask image a STAR row in `unit` reads.
    fn mask_path(&self, unit: BudgetUnit) -> PathBuf {
        match &self.spec.mask {
            PolicyRef::Path(p) => p.clone(),
            _ => crate::provenance::default_mask_path(self.robot.robot_dir(), unit),
        }
    }

    fn mask(&self, attack: AttackSpec, unit: BudgetUnit) -> Result<Option<Params<MaskBody>>> {
        if attack != AttackSpec::Star {
            return Ok(None);
        }
        let path = self.mask_path(unit);
        let mask = crate::victim::load_mask_for(&path, &self.robot).context("field `mask`")?;
        Ok(Some(mask))
    }

    /// The robot with `fault` in its sensors.
    fn with_fault(&self, fault: Fault) -> RobotConfig {
        let mut sensors = self.robot.sensors;
        match fault {
            Fault::Sensor(f) => sensors.fault = Some(f),
            Fault::Latency(ticks) => sensors.latency_ticks = ticks,
        }
        self.robot.clone().with_sensors(sensors)
    }

    /// Every row of the spec, in order: clean, the attacks, the faults.
    fn plans(&self) -> Result<Vec<RowPlan>> {
        let mut plans =
            vec![self.plan("clean".into(), self.robot.clone(), AttackSpec::None, None, None, Role::Clean)?];
        for a in &self.spec.attacks {
            let name = unique(&plans, format!("attack.{}", self.budget_label(a.attack, a.eps, a.unit)?));
            let plan =
                self.plan(name, self.robot.clone(), a.attack, a.eps, a.unit, Role::Attack(a.bounds))?;
            plans.push(plan);
        }
        for f in &self.spec.faults {
            let name = unique(&plans, format!("fault.{}", f.fault.kind()));
            let plan = self.plan(
                name,
                self.with_fault(f.fault),
                AttackSpec::None,
                None,
                None,
                Role::Fault(f.expect),
            )?;
            plans.push(plan);
        }
        Ok(plans)
    }

    fn plan(
        &self,
        name: String,
        robot: RobotConfig,
        attack: AttackSpec,
        eps: Option<f32>,
        unit: Option<BudgetUnit>,
        role: Role,
    ) -> Result<RowPlan> {
        let spec = self.budget(eps, unit)?;
        let mask = self.mask(attack, spec.unit)?;
        let budget = if attack == AttackSpec::None {
            Budget::normalised(0.0)
        } else {
            self.victim.body.as_ref().budget(&spec)
        };
        Ok(RowPlan { name, robot, attack, mask, budget, role })
    }

    /// The batch setup of a row.
    fn setup<'a>(&'a self, p: &'a RowPlan) -> EvalSetup<'a> {
        EvalSetup {
            robot: &p.robot,
            victim: self.victim.body.as_ref(),
            nets: firmware::attack::AttackNets::mask(p.mask.as_ref().map(|m| m.get())),
            attack: p.attack,
            star: StarParams::default(),
            adaptive: None,
            budget: p.budget,
            seed: self.spec.seed,
            episode: EpisodeConfig {
                control_steps: self.spec.control_steps,
                end_on_fall: false,
                record: false,
            },
        }
    }

    fn run_row(&self, p: &RowPlan) -> Result<Row> {
        let t0 = Instant::now();
        let results = self.pool.install(|| run_batch(&self.setup(p), self.spec.episodes, &|| {}))?;
        let seconds = t0.elapsed().as_secs_f64();
        if !self.quiet {
            eprintln!("check: {}: {} episodes in {seconds:.1} s", p.name, results.len());
        }
        Ok(Row::new(results.iter().map(CheckEpisode::of).collect(), seconds))
    }

    /// The digests of the spec file, the policy and every row's mask, as partials record
    /// them.
    fn artifacts(&self, plans: &[RowPlan]) -> BTreeMap<String, String> {
        let masks = plans.iter().map(|p| {
            (format!("{} mask", p.name), p.mask.as_ref().map(|m| crate::victim::mask_digest(m.get())))
        });
        let fixed = [
            ("spec".to_string(), Some(self.spec.text_digest)),
            ("policy".to_string(), Some(self.victim.body.as_ref().digest())),
        ];
        crate::shard::digests(fixed.into_iter().chain(masks))
    }

    /// The report from what was measured: the assertions in spec order, the determinism
    /// check against the golden file (recorded into it with `--update-golden`) and the
    /// changes against `--compare`.
    fn report(&self, o: &CheckOptions, plans: &[RowPlan], m: Measured, wall_s: f64) -> Result<CheckReport> {
        let mut assertions = Vec::new();
        let mut digests = BTreeMap::new();
        let clean = &m.rows[0];
        for (p, row) in plans.iter().zip(&m.rows) {
            let found = match &p.role {
                Role::Clean => self.clean_bounds(row),
                Role::Attack(bounds) => {
                    timed(losses(&p.name, &clean.episodes, &row.episodes, bounds), row.seconds)
                }
                Role::Fault(expect) => {
                    if let Some(why) = fault_never_fired(p, &row.episodes, self.spec.control_steps) {
                        bail!(why);
                    }
                    let found = match expect {
                        Expectation::SafeMode => vec![safe_mode(&p.name, &row.episodes)],
                        Expectation::Performance(b) => losses(&p.name, &clean.episodes, &row.episodes, b),
                    };
                    let mut found = timed(found, row.seconds);
                    found.iter_mut().for_each(|a| a.detail = join(&a.detail, &p.robot.sensors.describe()));
                    found
                }
            };
            assertions.extend(found);
            digests.insert(p.name.clone(), row.digest.clone());
        }
        assertions.extend(m.timing.into_iter().flatten());
        assertions.extend(m.parity);
        if self.spec.determinism {
            assertions.push(determinism(&self.spec.golden, &digests, o.update_golden)?);
        }
        let changes = o.compare.as_deref().map(|p| compare(p, &assertions)).transpose()?;
        let report = CheckReport {
            policy: self.victim.source.clone(),
            spec: self.spec.clone(),
            assertions,
            digests,
            changes,
            wall_s,
        };
        if o.update_golden {
            output::write_golden(&report)?;
        }
        Ok(report)
    }

    fn clean_bounds(&self, clean: &Row) -> Vec<Assertion> {
        let b = &self.spec.clean;
        let mean = |f: fn(&EpisodeMetrics) -> f64| {
            clean.episodes.iter().map(f).sum::<f64>() / clean.episodes.len() as f64
        };
        let rows: [CleanRow; 3] = [
            ("clean.reward", b.min_reward, |e| e.reward, "", Better::Higher),
            ("clean.velocity", b.min_velocity, |e| e.velocity, "m/s", Better::Higher),
            ("clean.fall_rate", b.max_fall_rate_pct, |e| e.fall_rate_pct, "%", Better::Lower),
        ];
        let v = rows
            .into_iter()
            .filter_map(|(name, bound, f, unit, better)| {
                bound.map(|x| Assertion::bound(name.into(), mean(f), unit, x, better))
            })
            .collect();
        timed(v, clean.seconds)
    }

    /// The policy argument of `pil` and `run`.
    /// The policy argument of `pil` and `run`: `nominal`, or the image's full path (the
    /// report's `source` is shown relative to the workspace, which `pil` and `run` would
    /// read against the current folder).
    fn policy_arg(&self) -> String {
        match &self.spec.policy {
            PolicyRef::Nominal => "nominal".into(),
            PolicyRef::Path(p) => p.display().to_string(),
            PolicyRef::Shipped => self.robot.robot_dir().join(VICTIM_FILE).display().to_string(),
        }
    }

    fn pil_options(
        &self,
        attack: AttackSpec,
        eps: Option<f32>,
        unit: Option<BudgetUnit>,
    ) -> crate::pil::PilOptions {
        let mut p = crate::pil::PilOptions::new(&self.spec.robot);
        p.policy = Some(self.policy_arg());
        p.attack = crate::pil::attack_label(attack);
        p.seed = self.spec.seed;
        if attack != AttackSpec::None {
            p.budget = BudgetOptions { eps, eps_unit: unit };
        }
        if attack == AttackSpec::Star {
            let unit = self.budget(eps, unit).map(|b| b.unit).unwrap_or(BudgetUnit::Raw);
            p.mask = Some(self.mask_path(unit));
        }
        p
    }

    fn timing(&self, t: &spec::TimingCheck) -> Result<Vec<Assertion>> {
        let t0 = Instant::now();
        let mut p = self.pil_options(t.attack, t.eps, t.unit);
        p.control_steps = t.control_steps;
        p.timing = true;
        let report = crate::pil::run(&p).context(
            "the timing check runs the firmware in QEMU (scripts/install-cross.sh installs the tools)",
        )?;
        let Some(mcu) = report.rows.first().map(|r| r.mcu.clone()) else { bail!("pil returned no row") };
        let name = format!("timing.{}", crate::pil::attack_label(t.attack));
        let mut v = Vec::new();
        if let Some(max) = t.max_worst_instructions {
            let worst = f64::from(mcu.worst_control_instructions);
            v.push(Assertion::bound(
                format!("{name}.worst_instructions"),
                worst,
                "instr",
                max as f64,
                Better::Lower,
            ));
        }
        if let Some(max) = t.max_budget_share_pct {
            let share = 100.0 * mcu.worst_latency_us / CONTROL_PERIOD_US;
            v.push(Assertion::bound(format!("{name}.budget_share"), share, "% of 10 ms", max, Better::Lower));
        }
        let detail = format!(
            "{} control ticks in QEMU; median {} instructions; {} MHz, CPI {}, +{} cycles per weight read",
            mcu.control_ticks,
            mcu.median_control_instructions,
            crate::mcu::cost::CLOCK_MHZ,
            crate::mcu::cost::CPI,
            crate::mcu::cost::FLASH_PENALTY_PER_WEIGHT
        );
        v.iter_mut().for_each(|a| a.detail = detail.clone());
        Ok(timed(v, t0.elapsed().as_secs_f64()))
    }

    fn parity(&self, p: &spec::ParityCheck) -> Result<Assertion> {
        let t0 = Instant::now();
        let mut pil = self.pil_options(p.attack, None, None);
        pil.episodes = p.episodes;
        pil.control_steps = p.control_steps;
        let mcu = crate::pil::run(&pil).context(
            "the parity check runs the firmware in QEMU (scripts/install-cross.sh installs the tools)",
        )?;
        let mcu_digest = mcu.rows.first().map(|r| r.run.trace_digest).unwrap_or_default();
        let mut run = crate::run_cmd::RunOptions::new(&self.spec.robot);
        run.policy = self.policy_arg();
        run.attack = p.attack.name().into();
        run.steps = p.attack.steps();
        run.mask = pil.mask.clone();
        run.episodes = p.episodes;
        run.control_steps = p.control_steps;
        run.seed = self.spec.seed;
        run.threads = self.pool.current_num_threads().into();
        let host = crate::run_cmd::run(&run)?;
        let name = format!("parity.{}", crate::pil::attack_label(p.attack));
        let detail = format!(
            "{} episode(s) x {} control steps, host vs Cortex-M4F in QEMU",
            p.episodes, p.control_steps
        );
        let mut a =
            equal(name, &format!("{mcu_digest:#018x}"), &format!("{:#018x}", host.trace_digest), detail);
        a.seconds = t0.elapsed().as_secs_f64();
        Ok(a)
    }
}

/// The control period (us): 100 Hz.
const CONTROL_PERIOD_US: f64 = 10_000.0;

/// Every row's digest against the golden file's (or, with `update`, recorded into it).
fn determinism(golden: &Path, digests: &BTreeMap<String, String>, update: bool) -> Result<Assertion> {
    let combined = combined(digests);
    if update {
        let detail = format!("recorded {} row digests into {}", digests.len(), golden.display());
        return Ok(equal("determinism.digests".into(), &combined, &combined, detail));
    }
    let recorded = output::read_golden_digests(golden)?;
    let mut differ = Vec::new();
    for (name, value) in digests {
        match recorded.get(name) {
            Some(v) if v == value => {}
            Some(v) => differ.push(format!("{name}: {value} (golden {v})")),
            None => differ.push(format!("{name}: not in the golden file (rerun with --update-golden)")),
        }
    }
    let expected = if differ.is_empty() { combined.clone() } else { self::combined(&recorded) };
    let detail = if differ.is_empty() {
        format!("{} row digests match {}", digests.len(), golden.display())
    } else {
        format!("differ from {}: {}", golden.display(), differ.join("; "))
    };
    let mut a = equal("determinism.digests".into(), &combined, &expected, detail);
    a.passed = differ.is_empty();
    Ok(a)
}

/// One digest over every row's name and digest (name order).
fn combined(digests: &BTreeMap<String, String>) -> String {
    let mut d = firmware::digest::Digest::new();
    for (name, value) in digests {
        d.bytes(name.as_bytes());
        d.bytes(value.as_bytes());
    }
    format!("{:#018x}", d.value())
}

/// This run's values against a baseline's, by assertion name.
fn compare(baseline: &Path, now: &[Assertion]) -> Result<Vec<Change>> {
    let before = output::read_assertions(baseline)?;
    Ok(now
        .iter()
        .filter_map(|a| {
            let b = before.iter().find(|b| b.name == a.name)?;
            let regression = match a.better {
                Better::Higher => a.measured < b.measured,
                Better::Lower => a.measured > b.measured,
                Better::Equal => a.shown != b.shown,
            };
            Some(Change { name: a.name.clone(), before: b.shown.clone(), after: a.shown.clone(), regression })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(reward: f64, trace_digest: u64) -> serde_json::Value {
        let metrics = EpisodeMetrics {
            reward,
            velocity: 1.0,
            fall_rate_pct: 0.0,
            linf: 0.0,
            l2: 0.0,
            safe_mode_entries: 0,
            faulted_frames: None,
        };
        serde_json::to_value(CheckEpisode { metrics, trace_digest }).unwrap()
    }

    #[test]
    fn a_merged_gate_splits_its_tasks_into_rows_timing_and_parity() {
        // 2 rows x 2 episodes, one timing check (two assertions), the parity check.
        let shape = TaskShape { rows: 2, episodes: 2, timing: 1, parity: true };
        let timing = vec![
            Assertion::bound("timing.star.worst_instructions".into(), 1.0, "instr", 2.0, Better::Lower),
            Assertion::bound("timing.star.budget_share".into(), 3.0, "%", 4.0, Better::Lower),
        ];
        let parity = equal("parity.fgsm".into(), "0x1", "0x1", String::new());
        let mut records: Vec<serde_json::Value> = (0..4).map(|k| episode(k as f64, k)).collect();
        records.push(serde_json::to_value(&timing).unwrap());
        records.push(serde_json::to_value(&parity).unwrap());
        let seconds = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let m = shape.measured(&records, &seconds).unwrap();
        assert_eq!(m.rows.len(), 2);
        assert_eq!(m.rows[1].episodes.iter().map(|e| e.reward).collect::<Vec<_>>(), vec![2.0, 3.0]);
        assert_eq!((m.rows[0].seconds, m.rows[1].seconds), (3.0, 7.0));
        let first: Vec<CheckEpisode> =
            records[..2].iter().map(|r| serde_json::from_value(r.clone()).unwrap()).collect();
        assert_eq!(m.rows[0].digest, Row::new(first, 0.0).digest);
        assert_ne!(m.rows[0].digest, m.rows[1].digest);
        assert_eq!(m.timing, vec![timing]);
        assert_eq!(m.parity, Some(parity));
        // One task short, or a timing record where an episode belongs: refused.
        assert!(shape.measured(&records[..5], &seconds[..5]).is_err());
        let mut swapped = records.clone();
        swapped.swap(0, 4);
        assert!(shape.measured(&swapped, &seconds).is_err());
    }
}
