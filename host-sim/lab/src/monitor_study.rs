//! `host-sim monitor`: the firmware's sensor-consistency monitor (`firmware::monitor`,
//! issue 33) against the attacks, on paired episodes, in each budget unit.
//!
//! Every row runs twice on the same seeded episodes, with robot.toml's `[monitor]`
//! tolerances: once with the action `flag` (the tick is unchanged, so its reward is the
//! attack's without a monitor, and its alarms are the detection rate), once with
//! `substitute` (flagged channels replaced by the monitor's estimates: the reward with the
//! monitor acting). The rows:
//! - no attack on ideal sensors and under `--sensors` (default legged_gym's observation
//!   noise, `SensorModel::legged_gym_noise`): the false alarms;
//! - Random, FGSM, PGD-10, STAR and the learned attacks the robot ships;
//! - FGSM, PGD-10 and STAR projected onto what the monitor accepts (`MonitorAware`: an
//!   attacker that knows the tolerances): what the monitor then misses.
//!
//! Alarms are the share of checked control ticks with a violation (%). The clean runs'
//! largest residuals per check (ideal and noisy sensors) are reported beside the
//! tolerances, so a tolerance can be set from them. Output: `results/<robot>/monitor.{md,json}`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::AttackSpec;
use firmware::monitor::{residuals, MonitorAction, MonitorConfig, Residuals};
use firmware::obs::Observation;

use crate::batch::{run_batch, EvalSetup};
use crate::episode::{EpisodeConfig, EpisodeResult};
use crate::eval::rows::{row_setup, runnable_rows, Plan};
use crate::eval::significance::row_name;
use crate::options::{BudgetOptions, PairedRuns};
use crate::robot_config::RobotConfig;
use crate::stats::MeanSd;

/// The files `host-sim monitor` writes into its output folder.
pub const OUTPUTS: [&str; 2] = ["monitor.md", "monitor.json"];

/// The options of `host-sim monitor`.
#[derive(Clone, Debug)]
pub struct MonitorOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// Victim weights image (a victim or an imported policy), or `nominal` (default:
    /// robots/<robot>/victim.img).
    pub victim: Option<String>,
    /// The attack budget and its unit (default: both units, the robot's eps in each).
    pub budget: BudgetOptions,
    /// The sensor-noise model of the noisy clean row: a TOML file with a [sensors] table
    /// (default: legged_gym's observation noise as Gaussian noise of the same spread).
    pub sensors: Option<PathBuf>,
    /// Episodes, their length, seed and threads (as `host-sim eval`).
    pub runs: PairedRuns,
    /// Output folder and progress bar.
    pub report: crate::options::OutputOptions,
}

impl MonitorOptions {
    /// The noise model of the noisy clean row.
    pub fn noise(&self) -> Result<crate::env::sensors::SensorModel> {
        match &self.sensors {
            Some(path) => Ok(crate::robot_config::load_sensors(path)?),
            None => Ok(crate::env::sensors::SensorModel::legged_gym_noise()),
        }
    }

    /// The options of the `eval` whose inputs (victim, mask, learned attacks, budget) this
    /// study runs on.
    fn eval_options(&self) -> crate::eval::EvalOptions {
        crate::eval::EvalOptions {
            robot: self.robot.clone(),
            victim: self.victim.clone(),
            mask: None,
            budget: self.budget,
            runs: self.runs,
            sensors: None,
            json: None,
            out: self.report.out.clone(),
            quiet: self.report.quiet,
            monitor: None,
            sharding: crate::shard::ShardOptions::default(),
        }
    }
}

/// One row's figures (per-episode means, then mean and SD over the episodes).
#[derive(Clone, Debug, serde::Serialize)]
pub struct MonitorRow {
    /// What the row runs.
    pub name: String,
    /// Alarms with `flag`: % of checked control ticks.
    pub alarms_flag_pct: MeanSd,
    /// Reward per control step with `flag` (the attack's without a monitor).
    pub reward_flag: MeanSd,
    /// Reward per control step with `substitute` (the monitor acting).
    pub reward_substitute: MeanSd,
    /// Alarms with `substitute`: % of checked control ticks.
    pub alarms_substitute_pct: MeanSd,
}

/// The largest residual of each check over clean episodes.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ResidualMax {
    /// Joint velocity against the angle's finite difference, rad/s (largest joint).
    pub joint_vel: f32,
    /// The gravity axis' norm, `| |g| - 1 |`.
    pub up_norm: f32,
    /// Angular velocity against the change of orientation, rad/s.
    pub ang_vel: f32,
}

/// One budget unit's table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct UnitTable {
    /// `raw` or `normalised`.
    pub unit: String,
    /// The budget as stated.
    pub eps: f32,
    /// The rows.
    pub rows: Vec<MonitorRow>,
}

/// The whole study of one robot.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MonitorStudy {
    /// Robot name.
    pub robot: String,
    /// The victim: image path or `nominal`.
    pub victim: String,
    /// The tolerances (robot.toml's `[monitor]`).
    pub tolerances: ResidualMax,
    /// Largest clean residuals on ideal sensors.
    pub clean_ideal: ResidualMax,
    /// Largest clean residuals under the noise model.
    pub clean_noisy: ResidualMax,
    /// The noise model, in words.
    pub noise: String,
    /// Episodes per row, control steps per episode, seed.
    pub episodes: u32,
    /// Control steps (10 ms) per episode.
    pub control_steps: u32,
    /// Run seed.
    pub seed: u64,
    /// One table per budget unit.
    pub units: Vec<UnitTable>,
}

/// A row: its name, attack, and whether the attacker knows the monitor.
struct Variant {
    name: String,
    spec: AttackSpec,
    adaptive: bool,
}

/// The rows of one unit's table (the noisy clean row is added apart).
fn variants(plan: &Plan<'_>) -> Vec<Variant> {
    let pgd10 = AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 });
    let runnable = runnable_rows(plan);
    let mut plain = vec![AttackSpec::None, AttackSpec::Random, AttackSpec::Fgsm, pgd10];
    plain.extend(
        runnable.iter().copied().filter(|s| *s == AttackSpec::Star || AttackSpec::LEARNED.contains(s)),
    );
    let aware = [AttackSpec::Fgsm, pgd10, AttackSpec::Star].into_iter().filter(|s| runnable.contains(s));
    let row = |spec: AttackSpec, adaptive: bool| {
        let name = if adaptive { format!("{} (monitor-aware)", row_name(spec)) } else { row_name(spec) };
        Variant { name, spec, adaptive }
    };
    plain.into_iter().map(|s| row(s, false)).chain(aware.map(|s| row(s, true))).collect()
}

/// `robot` with its monitor's action set to `action`.
fn with_action(robot: &RobotConfig, action: MonitorAction) -> RobotConfig {
    RobotConfig { monitor: MonitorConfig { action, ..robot.monitor }, ..robot.clone() }
}

/// Runs one variant with the monitor's action `action`; the episodes' results.
fn run_variant(
    plan: &Plan<'_>,
    v: &Variant,
    action: MonitorAction,
    record: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>> {
    let robot = with_action(plan.robot, action);
    let base = row_setup(&Plan { robot: &robot, ..*plan }, v.spec);
    let setup = EvalSetup {
        adaptive: v.adaptive.then_some(robot.monitor),
        episode: EpisodeConfig { record, ..base.episode },
        ..base
    };
    run_batch(&setup, plan.episodes, progress).with_context(|| format!("{} on {}", v.name, robot.name))
}

/// A row's figures from its `flag` and `substitute` runs.
fn row(name: String, flag: &[EpisodeResult], substitute: &[EpisodeResult]) -> MonitorRow {
    let alarms =
        |r: &[EpisodeResult]| MeanSd::of(r.iter().map(|e| e.summary.monitor.unwrap_or_default().alarm_pct()));
    let reward = |r: &[EpisodeResult]| MeanSd::of(r.iter().map(|e| e.summary.mean_reward_per_step));
    MonitorRow {
        name,
        alarms_flag_pct: alarms(flag),
        reward_flag: reward(flag),
        reward_substitute: reward(substitute),
        alarms_substitute_pct: alarms(substitute),
    }
}

/// The largest residual of each check over the episodes' recorded readings (the readings
/// the controller got; consecutive control ticks, not across a restart after a fall).
fn largest_residuals(episodes: &[EpisodeResult], dt: f32) -> ResidualMax {
    let mut m = ResidualMax::default();
    for e in episodes {
        let mut prev: Option<Observation> = None;
        for r in &e.records {
            let res: Residuals = residuals(prev.as_ref().map(|p| (p, dt)), &r.obs);
            if res.compared {
                m.joint_vel = m.joint_vel.max(res.joint.iter().copied().fold(0.0, f32::max));
                m.ang_vel = m.ang_vel.max(res.ang_vel);
            }
            m.up_norm = m.up_norm.max(res.up_norm);
            prev = if r.fallen { None } else { Some(r.obs) };
        }
    }
    m
}

/// Runs the study of one robot.
pub fn run(o: &MonitorOptions) -> Result<MonitorStudy> {
    let eval = o.eval_options();
    let robot = crate::robots::load_named(&o.robot)?;
    let noise = o.noise()?;
    let units = crate::eval::units(&eval, &robot);
    let dt = (crate::env::PHYSICS_STEPS_PER_CONTROL as f32) * robot.monitor.servo_period_s;
    let mut tables = Vec::new();
    let (mut clean_ideal, mut clean_noisy) = (ResidualMax::default(), ResidualMax::default());
    let bar = crate::eval::progress_bar(o.report.quiet, 0);
    let mut victim = String::new();
    for unit in units {
        let job = crate::eval::prepare(&eval, &o.robot, unit)?;
        victim.clone_from(&job.victim.source);
        let plan = crate::eval::plan(&job, &eval);
        let variants = variants(&plan);
        bar.inc_length(u64::from(plan.episodes) * 2 * (variants.len() as u64 + 1));
        let tick = || bar.inc(1);
        let mut rows = Vec::new();
        for v in &variants {
            bar.set_message(format!("{} {}", o.robot, v.name));
            let clean = v.spec == AttackSpec::None;
            let flag = run_variant(&plan, v, MonitorAction::Flag, clean, &tick)?;
            let substitute = run_variant(&plan, v, MonitorAction::Substitute, false, &tick)?;
            if clean {
                clean_ideal = largest_residuals(&flag, dt);
            }
            rows.push(row(v.name.clone(), &flag, &substitute));
        }
        let noisy_robot = robot_with_sensors(plan.robot, noise);
        let noisy_plan = Plan { robot: &noisy_robot, ..plan };
        let v = Variant { name: "No Attack, sensor noise".into(), spec: AttackSpec::None, adaptive: false };
        let flag = run_variant(&noisy_plan, &v, MonitorAction::Flag, true, &tick)?;
        let substitute = run_variant(&noisy_plan, &v, MonitorAction::Substitute, false, &tick)?;
        clean_noisy = largest_residuals(&flag, dt);
        rows.insert(1, row(v.name, &flag, &substitute));
        tables.push(UnitTable { unit: unit.name().into(), eps: job.budget.eps, rows });
    }
    bar.finish_and_clear();
    let m = robot.monitor;
    Ok(MonitorStudy {
        robot: o.robot.clone(),
        victim,
        tolerances: ResidualMax {
            joint_vel: m.joint_vel_tol,
            up_norm: m.up_norm_tol,
            ang_vel: m.ang_vel_tol,
        },
        clean_ideal,
        clean_noisy,
        noise: noise.describe(),
        episodes: o.runs.episodes,
        control_steps: o.runs.control_steps,
        seed: o.runs.seed,
        units: tables,
    })
}

fn robot_with_sensors(robot: &RobotConfig, sensors: crate::env::sensors::SensorModel) -> RobotConfig {
    robot.clone().with_sensors(sensors)
}

/// Runs `host-sim monitor` and writes its files ([`OUTPUTS`]); returns the study.
pub fn execute(o: &MonitorOptions) -> Result<MonitorStudy> {
    let study = run(o)?;
    let dir = crate::analysis::out_dir(o.report.out.as_deref(), &o.robot, o.victim.as_deref())?;
    crate::image_io::write_atomic(&dir.join(OUTPUTS[0]), markdown(&study).as_bytes())
        .with_context(|| format!("writing {}", dir.join(OUTPUTS[0]).display()))?;
    crate::analysis::write_json(&dir.join(OUTPUTS[1]), &serde_json::to_value(&study)?)?;
    Ok(study)
}

/// The report.
pub fn markdown(s: &MonitorStudy) -> String {
    let mut md = format!(
        "# Sensor-consistency monitor, {}\n\nVictim `{}`; {} episodes x {} control steps per row, seed {}, \
         paired across rows. Each row runs with the monitor flagging (the tick unchanged: the attack's \
         reward without a monitor, and its alarms) and substituting (flagged channels replaced by the \
         monitor's estimates). Alarms: share of the checked control ticks with a violation (mean +- SD \
         over episodes). Monitor-aware rows project each perturbation onto what the monitor accepts \
         (`firmware::attack::adaptive`). Sensor noise: {}.\n\n",
        crate::analysis::display_name(&s.robot),
        s.victim,
        s.episodes,
        s.control_steps,
        s.seed,
        s.noise
    );
    let res =
        |r: &ResidualMax| format!("{:.3} rad/s | {:.4} | {:.3} rad/s", r.joint_vel, r.up_norm, r.ang_vel);
    let _ = write!(
        md,
        "| | joint velocity | gravity-axis norm | angular velocity |\n|---|---|---|---|\n\
         | tolerance (robot.toml `[monitor]`) | {} |\n| largest clean residual, ideal sensors | {} |\n\
         | largest clean residual, sensor noise | {} |\n\n",
        res(&s.tolerances),
        res(&s.clean_ideal),
        res(&s.clean_noisy)
    );
    let ms = |m: &MeanSd, d: usize| format!("{:.d$} +- {:.d$}", m.mean, m.sd);
    for t in &s.units {
        let _ = write!(
            md,
            "## {} units, eps {}\n\n| row | alarms, flag (%) | reward, no monitor | reward, substitute | alarms, substitute (%) |\n|---|---|---|---|---|\n",
            t.unit, t.eps
        );
        for r in &t.rows {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                r.name,
                ms(&r.alarms_flag_pct, 1),
                ms(&r.reward_flag, 3),
                ms(&r.reward_substitute, 3),
                ms(&r.alarms_substitute_pct, 1)
            );
        }
        md.push('\n');
    }
    md
}
