//! `host-sim run`: evaluation episodes of a victim (a weights image, or `nominal`) on a
//! robot, optionally under attack; prints per-step reward, forward velocity and fall rate
//! as mean +- SD over episodes, and writes the JSON report and the per-step trace.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use firmware::attack::{AttackSpec, Budget, ParseAttackError};
use firmware::digest::Digest;

use crate::attack_nets::LearnedNets;
use crate::batch::{run_batch, worker_pool, EvalSetup};
use crate::episode::{EpisodeConfig, EpisodeResult, EpisodeSummary};
use crate::options::{check_in, BudgetOptions, CONTROL_STEPS, EPISODES};
use crate::robot_config::RobotConfig;
use crate::stats::MeanSd;
use crate::victim::{load_mask_for, nominal_victim, PolicyImage};

/// The options of `host-sim run`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunOptions {
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Victim: a weights image file, or `nominal` (a zero network: holds the standing pose).
    pub policy: String,
    /// Attack name (none, random, fgsm, rfgsm-single, pgd, tpgd, eot-pgd, rfgsm, mi-fgsm,
    /// ni-fgsm, di2-fgsm, star).
    pub attack: String,
    /// The attack budget and its unit (refused with --attack none, which perturbs nothing).
    pub budget: BudgetOptions,
    /// Steps of an iterative attack, in 1..=100 (default 10; refused with a single-step
    /// attack).
    pub steps: Option<u32>,
    /// STAR mask network image (required by --attack star, refused with any other).
    pub mask: Option<PathBuf>,
    /// Motor model instead of robot.toml's: ideal (the plant before issue 14, bit for bit)
    /// or dc-motor (needs the file's [actuator.dc_motor] table).
    pub actuator: Option<crate::sim::actuator::ActuatorModel>,
    /// Sensor model instead of robot.toml's ideal one: a TOML file with a [sensors] table
    /// (seeded noise per sensor group, latency in control ticks; see robot.toml).
    pub sensors: Option<PathBuf>,
    /// Episodes to run, in 1..=100000.
    pub episodes: u32,
    /// Run seed (episode starts and attack randomness derive from it); any u64.
    pub seed: u64,
    /// Control steps (10 ms) per episode, in 1..=360000 (one hour).
    pub control_steps: u32,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    #[serde(skip)]
    pub threads: Option<usize>,
    /// Write the per-step trace (CSV) here (not an input, not the --json file).
    #[serde(skip)]
    pub trace: Option<PathBuf>,
    /// Write the report (JSON) here (not an input, not the --trace file).
    pub json: Option<PathBuf>,
    /// No progress bar.
    #[serde(skip)]
    pub quiet: bool,
    /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

/// The iterative attacks' step count when `--steps` is not given.
pub const DEFAULT_ATTACK_STEPS: u32 = 10;

impl RunOptions {
    /// Defaults for `robot` (as the command line has them), quiet.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.into(),
            policy: "nominal".into(),
            attack: "none".into(),
            budget: BudgetOptions::default(),
            steps: None,
            mask: None,
            actuator: None,
            sensors: None,
            episodes: 10,
            seed: 1,
            control_steps: 400,
            threads: None,
            trace: None,
            json: None,
            quiet: true,
            sharding: Default::default(),
        }
    }

    /// The flags that would do nothing with this attack, refused with the reason (the
    /// command line checks this before running; library callers may pass extra fields).
    pub fn check_flags(&self) -> Result<()> {
        check_attack_flags(&self.attack, &self.budget, self.steps, self.mask.is_some())
    }
}

/// The options that make no sense with attack `name`: a budget with `none`, `--steps` with
/// a single-step attack, `--mask` with anything but `star`; an error saying why.
pub fn check_attack_flags(name: &str, budget: &BudgetOptions, steps: Option<u32>, mask: bool) -> Result<()> {
    let spec = parse_attack(name, steps.unwrap_or(DEFAULT_ATTACK_STEPS))?;
    if spec == AttackSpec::None && budget.given() {
        bail!("--eps / --eps-unit: attack `none` perturbs nothing, so a budget would be ignored; drop them or name an attack");
    }
    if steps.is_some() && spec.steps().is_none() {
        bail!(
            "--steps: attack `{name}` is single-step, so the count would be ignored; --steps is for the \
             iterative attacks (pgd, tpgd, eot-pgd, rfgsm, mi-fgsm, ni-fgsm, di2-fgsm)"
        );
    }
    if mask && spec != AttackSpec::Star {
        bail!("--mask: only --attack star uses a mask network, so it would be ignored with `{name}`");
    }
    Ok(())
}

impl crate::shard::ShardedConfig for RunOptions {
    fn check(&self) -> Result<()> {
        attack_name(&self.attack).map_err(anyhow::Error::msg)?;
        if let Some(steps) = self.steps {
            check_in("--steps", steps, &crate::options::ATTACK_STEPS).map_err(anyhow::Error::msg)?;
        }
        self.check_counts()?;
        self.budget.check().map_err(anyhow::Error::msg)?;
        self.check_flags()
    }
}

impl RunOptions {
    /// An error naming the option when the episodes or their length are out of range.
    fn check_counts(&self) -> Result<()> {
        check_in("--episodes", self.episodes, &EPISODES).map_err(anyhow::Error::msg)?;
        check_in("--control-steps", self.control_steps, &CONTROL_STEPS).map_err(anyhow::Error::msg)?;
        Ok(())
    }
}

/// `--attack`: one of [`AttackSpec::NAMES`].
pub fn attack_name(s: &str) -> Result<String, String> {
    if AttackSpec::NAMES.contains(&s) {
        Ok(s.to_string())
    } else {
        Err(format!("unknown attack '{s}' (valid: {})", AttackSpec::NAMES.join(", ")))
    }
}

/// What a run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// Robot name.
    pub robot: String,
    /// The plant's motor model (`ideal`, `dc-motor`).
    pub actuator: &'static str,
    /// The sensor model ([`SensorModel::describe`](crate::env::SensorModel::describe):
    /// `ideal`, or its noise and latency).
    pub sensors: String,
    /// `nominal` or the image path.
    pub policy: String,
    /// Attack name.
    pub attack: String,
    /// The budget as stated and as applied (per dimension, normalised units).
    pub budget: Budget,
    /// Steps of an iterative attack.
    pub attack_steps: Option<u32>,
    /// Run seed.
    pub seed: u64,
    /// Control steps per episode asked for.
    pub control_steps_per_episode: u32,
    /// Per-episode figures, in episode order.
    pub episodes: Vec<EpisodeSummary>,
    /// Mean reward per control step.
    pub reward: MeanSd,
    /// Mean forward velocity (m/s).
    pub velocity: MeanSd,
    /// Falls per control step (%).
    pub fall_rate_pct: MeanSd,
    /// Control steps run, all episodes.
    pub control_steps: u64,
    /// Wall-clock time of the episodes (s).
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// FNV-1a over the episodes' trace digests (little-endian u64s, episode order).
    pub trace_digest: u64,
    /// Plain-words warnings about the inputs (a STAR mask trained in another unit or
    /// against another victim), printed after the figures.
    pub warnings: Vec<String>,
}

/// A run's inputs, read and checked.
struct Prepared {
    robot: RobotConfig,
    spec: AttackSpec,
    victim: PolicyImage,
    mask: Option<crate::params::Params<firmware::attack::star::MaskBody>>,
    /// The learned attacks' networks the robot ships (critic, optimal, PA-AD rows only).
    learned: crate::attack_nets::LearnedNets,
    /// The mask's provenance warnings ([`crate::provenance::star_mask_warnings`]).
    warnings: Vec<String>,
}

impl Prepared {
    fn load(opts: &RunOptions) -> Result<Self> {
        opts.check_counts()?;
        let robot = crate::robots::load_named(&opts.robot)?;
        let robot = crate::options::plant_overrides(robot, opts.actuator, opts.sensors.as_deref())?;
        let spec = parse_attack(&opts.attack, opts.steps.unwrap_or(DEFAULT_ATTACK_STEPS))?;
        let victim = match opts.policy.as_str() {
            "nominal" => PolicyImage::Fixed(nominal_victim(&robot)),
            path => crate::victim::load_for::<PolicyImage>(Path::new(path), &robot)?,
        };
        let mask = match (spec, &opts.mask) {
            (AttackSpec::Star, None) => bail!("attack `star` needs its mask network: --mask PATH"),
            (_, Some(path)) => Some(load_mask_for(path, &robot)?),
            (_, None) => None,
        };
        let warnings = match &opts.mask {
            Some(path) => {
                let unit = opts.budget.spec(&robot).map_err(anyhow::Error::msg)?.unit;
                crate::provenance::star_mask_warnings(path, unit, victim.as_ref().digest())
            }
            None => Vec::new(),
        };
        let learned = if AttackSpec::LEARNED.iter().any(|l| l.name() == spec.name()) {
            let unit = opts.budget.spec(&robot).map_err(anyhow::Error::msg)?.unit;
            let nets = LearnedNets::shipped(robot.robot_dir(), &robot, unit, victim.as_ref().digest())?;
            if firmware::attack::AnyAttack::with_nets(spec, &nets.nets(None), Default::default()).is_err() {
                bail!("attack `{}` has no network for this victim: {}", spec.name(), nets.notes.join(" "));
            }
            nets
        } else {
            LearnedNets::default()
        };
        Ok(Self { robot, spec, victim, mask, learned, warnings })
    }

    fn setup(&self, opts: &RunOptions) -> Result<EvalSetup<'_>> {
        let victim = self.victim.as_ref();
        let budget =
            opts.budget.spec(&self.robot).map_err(anyhow::Error::msg)?.resolve_with_std(&victim.obs_std());
        Ok(EvalSetup {
            robot: &self.robot,
            victim,
            nets: self.learned.nets(self.mask.as_ref().map(|m| m.get())),
            attack: self.spec,
            star: firmware::attack::star::StarParams::default(),
            adaptive: None,
            budget,
            seed: opts.seed,
            episode: EpisodeConfig {
                control_steps: opts.control_steps,
                end_on_fall: false,
                record: opts.trace.is_some(),
            },
        })
    }

    /// The digests a partial records.
    fn artifacts(&self) -> std::collections::BTreeMap<String, String> {
        let mask = self.mask.as_ref().map(|m| crate::victim::mask_digest(m.get()));
        let mut named = vec![("victim", Some(self.victim.as_ref().digest())), ("mask", mask)];
        named.extend(self.learned.digests());
        crate::shard::digests(named)
    }
}

/// Runs `opts` and writes the files it names.
pub fn run(opts: &RunOptions) -> Result<RunReport> {
    let prepared = Prepared::load(opts)?;
    let setup = prepared.setup(opts)?;
    let (robot, spec, budget) = (&prepared.robot, prepared.spec, setup.budget);
    let (results, wall_s, threads) = run_timed(&setup, opts)?;
    let report = summarise(opts, robot, spec, budget, &results, wall_s, threads);
    write_report(opts, robot, RunReport { warnings: prepared.warnings.clone(), ..report }, &results)
}

/// Runs shard `opts.sharding.shard` of the episodes and writes its partial; returns what it prints.
pub fn run_shard(opts: &RunOptions) -> Result<String> {
    use rayon::prelude::*;
    let Some(shard) = opts.sharding.shard else { bail!("run_shard without --shard") };
    if opts.trace.is_some() {
        bail!("--trace with --shard: a sharded run keeps per-episode figures only; trace an unsharded run");
    }
    let prepared = Prepared::load(opts)?;
    let setup = prepared.setup(opts)?;
    crate::batch::check_setup(&setup)?;
    let pool = worker_pool(opts.threads)?;
    let mine: Vec<u64> = (0..u64::from(opts.episodes)).filter(|k| shard.owns(*k as usize)).collect();
    let tasks = || {
        let records = mine
            .par_iter()
            .map(|&k| {
                let started = Instant::now();
                let summary = crate::batch::run_one(&setup, k)?.summary;
                crate::shard::TaskRecord::new(k as usize, started, summary)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((records, opts.episodes as usize))
    };
    let cmd = crate::shard::ShardCommand {
        command: "run",
        config: crate::shard::config_of(opts)?,
        artifacts: prepared.artifacts(),
    };
    crate::shard::run_shard(cmd, shard, opts.sharding.partials.as_deref(), &pool, tasks)
}

/// `host-sim merge` of run partials: the report and `--json` file of the unsharded run.
pub fn merge_shards(opts: &RunOptions, merged: &crate::shard::Merged) -> Result<String> {
    let prepared = Prepared::load(opts)?;
    if prepared.artifacts() != merged.artifacts {
        bail!("the victim or mask changed since the shards ran: their digests differ from the partials'");
    }
    let setup = prepared.setup(opts)?;
    let results = merged
        .records
        .iter()
        .map(|r| Ok(EpisodeResult { summary: serde_json::from_value(r.clone())?, records: Vec::new() }))
        .collect::<Result<Vec<_>>>()?;
    let report = summarise(
        opts,
        &prepared.robot,
        prepared.spec,
        setup.budget,
        &results,
        merged.wall_s,
        merged.threads,
    );
    let report = RunReport { warnings: prepared.warnings.clone(), ..report };
    Ok(write_report(opts, &prepared.robot, report, &results)?.text())
}

fn write_report(
    opts: &RunOptions,
    robot: &RobotConfig,
    report: RunReport,
    results: &[EpisodeResult],
) -> Result<RunReport> {
    if let Some(path) = &opts.trace {
        crate::trace_csv::write(path, &robot.legs, results)
            .with_context(|| format!("writing trace {}", path.display()))?;
    }
    if let Some(path) = &opts.json {
        let text = serde_json::to_string_pretty(&report.to_json())?;
        crate::image_io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}

/// The attack a name means (steps in [`crate::options::ATTACK_STEPS`]), or an error
/// listing the valid names or giving the range.
pub fn parse_attack(name: &str, steps: u32) -> Result<AttackSpec> {
    match AttackSpec::parse_checked(name, steps) {
        Ok(spec) => Ok(spec),
        Err(ParseAttackError::UnknownName) => {
            bail!("unknown attack '{name}' (valid: {})", AttackSpec::NAMES.join(", "))
        }
        Err(_) => bail!(
            "--steps {steps}: an iterative attack takes 1..={} steps",
            firmware::attack::MAX_ATTACK_STEPS
        ),
    }
}

fn run_timed(setup: &EvalSetup<'_>, opts: &RunOptions) -> Result<(Vec<EpisodeResult>, f64, usize)> {
    let pool = worker_pool(opts.threads)?;
    let bar = progress_bar(opts);
    log::info!(
        "{} x {} control steps on {} ({} threads)",
        opts.episodes,
        opts.control_steps,
        setup.robot.name,
        pool.current_num_threads()
    );
    let t0 = Instant::now();
    let results = pool.install(|| run_batch(setup, opts.episodes, &|| bar.inc(1)))?;
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    Ok((results, wall_s, pool.current_num_threads()))
}

fn progress_bar(opts: &RunOptions) -> indicatif::ProgressBar {
    if opts.quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(u64::from(opts.episodes));
    if let Ok(style) = indicatif::ProgressStyle::with_template("episodes {pos}/{len} [{elapsed}, eta {eta}]")
    {
        bar.set_style(style);
    }
    bar
}

pub(crate) fn summarise(
    opts: &RunOptions,
    robot: &RobotConfig,
    spec: AttackSpec,
    budget: Budget,
    results: &[EpisodeResult],
    wall_s: f64,
    threads: usize,
) -> RunReport {
    let episodes: Vec<EpisodeSummary> = results.iter().map(|r| r.summary).collect();
    let mut digest = Digest::new();
    for e in &episodes {
        digest.bytes(&e.trace_digest.to_le_bytes());
    }
    RunReport {
        robot: robot.name.clone(),
        actuator: robot.actuators.model.name(),
        sensors: robot.sensors.describe(),
        policy: opts.policy.clone(),
        attack: spec.name().to_string(),
        budget,
        attack_steps: spec.steps(),
        seed: opts.seed,
        control_steps_per_episode: opts.control_steps,
        reward: MeanSd::of(episodes.iter().map(|e| e.mean_reward_per_step)),
        velocity: MeanSd::of(episodes.iter().map(|e| e.mean_forward_velocity)),
        fall_rate_pct: MeanSd::of(episodes.iter().map(|e| e.fall_rate_pct())),
        control_steps: episodes.iter().map(|e| u64::from(e.control_steps)).sum(),
        wall_s,
        threads,
        trace_digest: digest.value(),
        episodes,
        warnings: Vec::new(),
    }
}

impl RunReport {
    /// Control steps per second of wall time, all threads together.
    pub fn control_steps_per_s(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.control_steps as f64 / self.wall_s
        } else {
            0.0
        }
    }

    /// The JSON report (figures as numbers, digests as `0x`-prefixed hex strings).
    pub fn to_json(&self) -> serde_json::Value {
        let per_episode: Vec<serde_json::Value> = self
            .episodes
            .iter()
            .map(|e| {
                serde_json::json!({
                    "reward_per_step": e.mean_reward_per_step,
                    "velocity": e.mean_forward_velocity,
                    "falls": e.falls,
                    "safe_mode_entries": e.safe_mode_entries,
                    "control_steps": e.control_steps,
                    "fall_rate_pct": e.fall_rate_pct(),
                    "trace_digest": format!("{:#018x}", e.trace_digest),
                })
            })
            .collect();
        let mut doc = serde_json::json!({
            "robot": self.robot,
            "actuator": self.actuator,
            "sensors": self.sensors,
            "policy": self.policy,
            "attack": self.attack,
            "attack_steps": self.attack_steps,
            "episodes": self.episodes.len(),
            "seed": self.seed,
            "control_steps_per_episode": self.control_steps_per_episode,
            "reward_mean": self.reward.mean,
            "reward_sd": self.reward.sd,
            "velocity_mean": self.velocity.mean,
            "velocity_sd": self.velocity.sd,
            "fall_rate_pct_mean": self.fall_rate_pct.mean,
            "fall_rate_pct_sd": self.fall_rate_pct.sd,
            "control_steps": self.control_steps,
            "wall_s": self.wall_s,
            "threads": self.threads,
            "control_steps_per_s": self.control_steps_per_s(),
            "trace_digest": format!("{:#018x}", self.trace_digest),
            "per_episode": per_episode,
        });
        crate::budget::insert_json(&mut doc, &self.budget);
        doc
    }

    /// The printed summary.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let steps = self.attack_steps.map(|n| format!(", {n} steps")).unwrap_or_default();
        let _ = writeln!(
            s,
            "{} ({} motors) | policy {} | attack {} (eps {} {}{steps}) | {} episodes x {} control steps | seed {}",
            self.robot,
            self.actuator,
            self.policy,
            self.attack,
            self.budget.stated,
            self.budget.unit.name(),
            self.episodes.len(),
            self.control_steps_per_episode,
            self.seed
        );
        if self.sensors != "ideal" {
            let _ = writeln!(s, "  sensors: {}", self.sensors);
        }
        let row = |name: &str, m: &MeanSd| format!("  {name:<24} {:>10.4} +- {:.4}\n", m.mean, m.sd);
        s.push_str(&row("reward per step", &self.reward));
        s.push_str(&row("forward velocity (m/s)", &self.velocity));
        s.push_str(&row("fall rate (%)", &self.fall_rate_pct));
        let safe: u32 = self.episodes.iter().map(|e| e.safe_mode_entries).sum();
        let _ = writeln!(
            s,
            "  {:<24} {safe:>10} (firmware refused a sensor value: damping until the next restart)",
            "safe-mode entries"
        );
        let _ = writeln!(
            s,
            "  {} control steps in {:.2} s ({:.0} /s, {} threads); trace digest {:#018x}",
            self.control_steps,
            self.wall_s,
            self.control_steps_per_s(),
            self.threads,
            self.trace_digest
        );
        self.warnings.iter().for_each(|w| s.push_str(&format!("Warning: {w}\n")));
        s
    }
}
