//! `host-sim train-adversary --kind optimal|pa-ad`: PPO of a learned attack against a frozen
//! victim, with a progress bar, a log line per iteration, atomic checkpoints, the learning
//! curve (CSV and PNG), and at the end the head's weights image (kind `OptimalAdversary` or
//! `PaAdDirector`) and a manifest (JSON: victim digest, unit, eps, the command).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use firmware::attack::optimal::AdversaryBody;
use firmware::attack::paad::DirectorBody;
use firmware::obs::{NUM_JOINTS, OBS_DIM};

use super::checkpoint;
use super::config::AdvConfig;
use super::kind::{AdversaryKind, HeadDriver, OptimalDriver, PaAdDriver};
use super::rollout::EnvSlot;
use super::trainer::{run_iteration, AdvIterationStats, AdvTrainState};
use crate::ppo::curves::write_csv;
use crate::star_train::cli::resolve_victim;
use crate::star_train::rollout::Setup;
use crate::trainer_run::TrainerRun;
use plant::bounds::BudgetOptions;
use plant::env::RobotEnv;
use plant::image_io::robot_id;
use plant::params::Params;
use plant::robot_config::RobotConfig;

/// The options of `host-sim train-adversary`.
#[derive(Clone, Debug)]
pub struct TrainAdversaryOptions {
    /// Which learned attack: `optimal` (ATLA's, the perturbation itself) or `pa-ad` (a
    /// direction in action space and a gradient realiser). Refused with --resume (the
    /// checkpoint names its own).
    pub kind: Option<AdversaryKind>,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// The frozen victim: a weights image for this robot, or `nominal`; default
    /// robots/<robot>/victim.img.
    pub victim: Option<String>,
    /// The attack budget and its unit (refused with --resume).
    pub budget: BudgetOptions,
    /// PA-AD's realiser steps per tick, in 1..=100 (refused with --resume).
    pub realiser_steps: u32,
    /// Total iterations to reach, in 1..=100000 (a resumed run continues up to this count).
    pub iterations: u64,
    /// Parallel environments, in 1..=1024 (refused with --resume).
    pub envs: usize,
    /// Control steps (10 ms) per env per iteration, in 1..=10000 (refused with --resume).
    pub steps: usize,
    /// Seed of the networks, attack RNGs and episode starts (refused with --resume).
    pub seed: u64,
    /// Continue from this checkpoint (all optimiser and RNG state; same victim required).
    pub resume: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, <kind>.img, manifest.json);
    /// default target/train-adversary/<kind>.
    pub out: Option<PathBuf>,
    /// Checkpoint period, threads, progress bar.
    pub run: TrainerRun,
}

/// The image file a kind's trained head is written to: `optimal.img`, `pa-ad.img`.
pub fn image_file(kind: AdversaryKind) -> String {
    format!("{}.img", kind.name())
}

impl TrainAdversaryOptions {
    /// The kind: `--kind`, or the checkpoint's with `--resume`.
    pub fn kind(&self) -> Result<AdversaryKind> {
        match (&self.resume, self.kind) {
            (Some(path), _) => Ok(checkpoint::kind_of(path)?),
            (None, Some(k)) => Ok(k),
            (None, None) => bail!("--kind optimal|pa-ad is required (or --resume CHECKPOINT)"),
        }
    }

    fn out_dir(&self, kind: AdversaryKind) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("target/train-adversary").join(kind.name()))
    }
}

fn initial_state<const D: usize>(
    o: &TrainAdversaryOptions,
    kind: AdversaryKind,
    robot: &RobotConfig,
    digest: u64,
) -> Result<AdvTrainState<D>> {
    if let Some(path) = &o.resume {
        let s: AdvTrainState<D> = checkpoint::load(path)?;
        if s.victim_digest != digest {
            bail!("{}: the checkpoint was trained against another victim", path.display());
        }
        return Ok(s);
    }
    let b = o.budget.spec(robot).map_err(anyhow::Error::msg)?;
    let cfg = AdvConfig {
        realiser_steps: o.realiser_steps,
        envs: o.envs,
        steps: o.steps,
        seed: o.seed,
        eps: b.eps,
        eps_unit: b.unit,
        ..AdvConfig::new(kind)
    };
    Ok(AdvTrainState::new(cfg, digest)?)
}

/// The progress line of one iteration.
pub fn line(s: &AdvIterationStats) -> String {
    format!(
        "it {:>4}  victim reward {:>8.4}  v_x {:>6.3} m/s  falls {:>7.4}/step  |eta| {:>6.3}  std {:.3}  V loss {:>9.3}  {:>6.0} steps/s",
        s.iteration, s.victim_reward, s.victim_velocity, s.fall_rate, s.perturbation_linf, s.mean_std,
        s.update.value_loss, s.steps_per_s
    )
}

fn save_progress<const D: usize>(out: &Path, state: &AdvTrainState<D>, robot: &str) -> Result<()> {
    checkpoint::save(&out.join("checkpoint.bin"), state)?;
    write_csv(&out.join("curve.csv"), &state.history)?;
    let title = format!("{robot} {} adversary: learning curve", state.cfg.kind.name());
    report::plot::curves::refresh(&out.join("curve.csv"), &title, &report::plot::curves::ADVERSARY);
    Ok(())
}

/// An f32 as the shortest decimal that reads back to it.
fn num(x: f32) -> serde_json::Value {
    format!("{x}").parse::<f64>().map(serde_json::Value::from).unwrap_or(serde_json::Value::Null)
}

fn manifest<const D: usize>(
    o: &TrainAdversaryOptions,
    robot: &str,
    victim: &str,
    state: &AdvTrainState<D>,
    session_s: f64,
) -> serde_json::Value {
    let c = &state.cfg;
    let last = state.history.last().copied().unwrap_or_default();
    serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "kind": c.kind.name(),
        "robot": robot,
        "victim": victim,
        "victim_digest": format!("{:016x}", state.victim_digest),
        "eps": num(c.eps),
        "eps_unit": c.eps_unit.name(),
        "seed": c.seed,
        "iterations": state.iteration,
        "env_steps": state.env_steps,
        "train_wall_s": state.wall_s,
        "this_session_wall_s": session_s,
        "resumed_from": o.resume.as_ref().map(|p| p.display().to_string()),
        "threads": rayon::current_num_threads(),
        "machine": plant::machine::record(rayon::current_num_threads()),
        "config": {
            "realiser_steps": c.realiser_steps, "envs": c.envs, "steps": c.steps, "epochs": c.epochs,
            "minibatches": c.minibatches, "gamma": num(c.gamma), "lambda": num(c.lambda), "clip": num(c.clip),
            "entropy_coef": num(c.entropy_coef), "value_coef": num(c.value_coef), "value_scale": num(c.value_scale),
            "lr": num(c.lr), "max_grad_norm": num(c.max_grad_norm), "init_std": num(c.init_std),
            "min_std": num(c.min_std), "eps": num(c.eps), "eps_unit": c.eps_unit.name(),
            "fall_penalty": num(c.fall_penalty),
        },
        "last_iteration": {
            "victim_reward_per_step": num(last.victim_reward), "victim_velocity_mps": num(last.victim_velocity),
            "fall_rate_per_step": num(last.fall_rate), "perturbation_linf": num(last.perturbation_linf),
            "mean_std": num(last.mean_std), "value_loss": num(last.update.value_loss),
            "env_steps_per_s": num(last.steps_per_s),
        },
    })
}

/// Writes the head's weights image, of the kind's image type.
fn write_head<const D: usize>(path: &Path, robot: &RobotConfig, state: &AdvTrainState<D>) -> Result<()> {
    let body = state.model.head_body();
    let flat = body.flat().to_vec();
    let id = robot_id(&robot.name);
    let written =
        match state.cfg.kind {
            AdversaryKind::Optimal => Params::<AdversaryBody>::from_flat(flat)
                .map(|p| plant::image_io::write_image(path, id, p.get())),
            AdversaryKind::PaAd => Params::<DirectorBody>::from_flat(flat)
                .map(|p| plant::image_io::write_image(path, id, p.get())),
        };
    match written {
        Some(r) => r.with_context(|| format!("writing {}", path.display())),
        None => bail!("the head's width does not match its kind {}", state.cfg.kind.name()),
    }
}

fn train<const D: usize, K: HeadDriver<D>>(o: &TrainAdversaryOptions, kind: AdversaryKind) -> Result<String> {
    let started = Instant::now();
    let robot = plant::robots::load_named(&o.robot)?;
    let (victim, victim_label) = resolve_victim(o.victim.as_deref(), &robot)?;
    let mut state = initial_state::<D>(o, kind, &robot, victim.as_ref().digest())?;
    let out = o.out_dir(kind);
    let _lock = plant::out_lock::lock(&out)?;
    let mut slots = (0..state.cfg.envs)
        .map(|i| Ok(EnvSlot { env: RobotEnv::new(&robot)?, rng: state.rngs[i].clone(), episodes: 0 }))
        .collect::<Result<Vec<_>, plant::env::EnvError>>()
        .with_context(|| format!("building the {} environments", robot.name))?;
    let setup = Setup { robot: &robot, victim: victim.as_ref() };
    o.run.drive(
        &mut state,
        o.iterations,
        |s| s.iteration,
        |s| Ok(line(&run_iteration::<D, K>(s, &setup, &mut slots)?)),
        |s| save_progress(&out, s, &robot.name),
    )?;
    save_progress(&out, &state, &robot.name)?;
    write_head(&out.join(image_file(kind)), &robot, &state)?;
    let m = manifest(o, &robot.name, &victim_label, &state, started.elapsed().as_secs_f64());
    let path = out.join("manifest.json");
    plant::image_io::write_atomic(&path, serde_json::to_string_pretty(&m)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    let mut report: String = state.history.iter().map(|s| line(s) + "\n").collect();
    report.push_str(&format!(
        "wrote {}/{{checkpoint.bin,curve.csv,{},manifest.json}}\n",
        out.display(),
        image_file(kind)
    ));
    Ok(report)
}

/// Runs `host-sim train-adversary`; returns the per-iteration lines.
pub fn run(o: &TrainAdversaryOptions) -> Result<String> {
    let kind = o.kind()?;
    o.run.install(|| match kind {
        AdversaryKind::Optimal => train::<OBS_DIM, OptimalDriver>(o, kind),
        AdversaryKind::PaAd => train::<NUM_JOINTS, PaAdDriver>(o, kind),
    })
}
