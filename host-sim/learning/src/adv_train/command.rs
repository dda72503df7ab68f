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
use crate::onpolicy::attacker::{env_slots, start_state, Frozen, Start};
use crate::onpolicy::session::{num, with_session_record, Learner, Session};
use crate::onpolicy::PpoHyper;
use crate::ppo::PpoError;
use crate::trainer_run::TrainerRun;
use plant::bounds::BudgetOptions;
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
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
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
    /// Start a fresh run against `victim` from this checkpoint's settings and networks,
    /// trained against any victim ([`Start::Adapt`]: the adaptive attack on a defended
    /// victim); refused with `resume`.
    pub adapt_from: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, <kind>.img, manifest.json);
    /// default `<default_out>/<kind>`.
    pub out: Option<PathBuf>,
    /// Without `out`, the folder whose `<kind>` subfolder is the output (the kind may come
    /// from the checkpoint); the front end picks it (the `host-sim` binary:
    /// target/train-adversary).
    pub default_out: PathBuf,
    /// Checkpoint period, threads, progress bar.
    pub run: TrainerRun,
    /// The command line recorded as the manifest's `command`: the front end passes its
    /// own (the `host-sim` binary: its argv joined by spaces); the library reads no argv.
    pub command_line: String,
}

/// The image file a kind's trained head is written to: `optimal.img`, `pa-ad.img`.
pub fn image_file(kind: AdversaryKind) -> String {
    format!("{}.img", kind.name())
}

impl TrainAdversaryOptions {
    /// The kind: `--kind`, or the checkpoint's with `--resume` or `--adapt-from`.
    pub fn kind(&self) -> Result<AdversaryKind> {
        match (self.start()?.checkpoint(), self.kind) {
            (Some(path), _) => Ok(checkpoint::kind_of(path)?),
            (None, Some(k)) => Ok(k),
            (None, None) => bail!("--kind optimal|pa-ad is required (or --resume CHECKPOINT)"),
        }
    }

    /// Where the run starts ([`Start`]); `resume` and `adapt_from` together are refused.
    pub fn start(&self) -> Result<Start<'_>> {
        Start::of(self.resume.as_deref(), self.adapt_from.as_deref())
    }

    /// The output folder for `kind`: `out`, or `<default_out>/<kind>`.
    pub fn out_dir(&self, kind: AdversaryKind) -> PathBuf {
        self.out.clone().unwrap_or_else(|| self.default_out.join(kind.name()))
    }
}

fn initial_state<const D: usize>(
    o: &TrainAdversaryOptions,
    kind: AdversaryKind,
    robot: &RobotConfig,
    digest: u64,
) -> Result<AdvTrainState<D>> {
    if let Some(state) = start_state(o.start()?, digest, checkpoint::load::<D>) {
        return state;
    }
    let b = o.budget.spec(robot).map_err(anyhow::Error::msg)?;
    let cfg = AdvConfig {
        ppo: PpoHyper { envs: o.envs, steps: o.steps, ..AdvConfig::new(kind).ppo },
        realiser_steps: o.realiser_steps,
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
        s.iteration, s.victim_reward, s.victim_velocity, s.fall_rate, s.own.perturbation_linf, s.own.mean_std,
        s.update.value_loss, s.steps_per_s
    )
}

fn manifest<const D: usize>(
    o: &TrainAdversaryOptions,
    f: &Frozen,
    state: &AdvTrainState<D>,
    session_s: f64,
) -> serde_json::Value {
    let c = &state.cfg;
    let last = state.history.last().copied().unwrap_or_default();
    let doc = serde_json::json!({
        "kind": c.kind.name(),
        "victim": f.label,
        "victim_digest": format!("{:016x}", state.victim_digest),
        "eps": num(c.eps),
        "eps_unit": c.eps_unit.name(),
        "seed": c.seed,
        "iterations": state.iteration,
        "env_steps": state.env_steps,
        "config": {
            "realiser_steps": c.realiser_steps, "envs": c.ppo.envs, "steps": c.ppo.steps, "epochs": c.ppo.epochs,
            "minibatches": c.ppo.minibatches, "gamma": num(c.ppo.gamma), "lambda": num(c.ppo.lambda), "clip": num(c.ppo.clip),
            "entropy_coef": num(c.entropy_coef), "value_coef": num(c.value_coef), "value_scale": num(c.value_scale),
            "lr": num(c.lr), "max_grad_norm": num(c.max_grad_norm), "init_std": num(c.init_std),
            "min_std": num(c.min_std), "eps": num(c.eps), "eps_unit": c.eps_unit.name(),
            "fall_penalty": num(c.fall_penalty),
        },
        "last_iteration": {
            "victim_reward_per_step": num(last.victim_reward), "victim_velocity_mps": num(last.victim_velocity),
            "fall_rate_per_step": num(last.fall_rate), "perturbation_linf": num(last.own.perturbation_linf),
            "mean_std": num(last.own.mean_std), "value_loss": num(last.update.value_loss),
            "env_steps_per_s": num(last.steps_per_s),
        },
    });
    // The start was checked when the state was made (`initial_state`).
    let start = o.start().unwrap_or_default();
    with_session_record(doc, &o.command_line, &f.robot.name, start, (state.wall_s, session_s))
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

/// A learned attack's head in a training session: its envs against the frozen victim.
struct AdvLearner<'a, const D: usize, K> {
    o: &'a TrainAdversaryOptions,
    frozen: &'a Frozen,
    slots: Vec<EnvSlot>,
    _driver: std::marker::PhantomData<K>,
}

impl<const D: usize, K: HeadDriver<D>> Learner for AdvLearner<'_, D, K> {
    type State = AdvTrainState<D>;
    fn line(row: &AdvIterationStats) -> String {
        line(row)
    }
    fn step(&mut self, state: &mut AdvTrainState<D>) -> Result<String> {
        Ok(line(&run_iteration::<D, K>(state, &self.frozen.setup(), &mut self.slots)?))
    }
    fn save(path: &Path, state: &AdvTrainState<D>) -> Result<(), PpoError> {
        checkpoint::FORMAT.save(path, state)
    }
    fn refresh_figure(&self, csv: &Path, state: &AdvTrainState<D>) {
        let title = format!("{} {} adversary: learning curve", self.frozen.robot.name, state.cfg.kind.name());
        report::plot::curves::refresh(csv, &title, &report::plot::curves::ADVERSARY);
    }
    fn write_image(&self, out: &Path, state: &AdvTrainState<D>) -> Result<String> {
        let name = image_file(state.cfg.kind);
        write_head(&out.join(&name), &self.frozen.robot, state)?;
        Ok(name)
    }
    fn manifest(&self, state: &AdvTrainState<D>, session_s: f64) -> serde_json::Value {
        manifest(self.o, self.frozen, state, session_s)
    }
}

fn train<const D: usize, K: HeadDriver<D>>(o: &TrainAdversaryOptions, kind: AdversaryKind) -> Result<String> {
    let started = Instant::now();
    let frozen = Frozen::load(&o.robots, &o.robot, o.victim.as_deref())?;
    let mut state = initial_state::<D>(o, kind, &frozen.robot, frozen.digest())?;
    let out = o.out_dir(kind);
    let _lock = plant::out_lock::lock(&out)?;
    let slots = env_slots(&frozen.robot, &state.rngs)?;
    let session = Session { run: &o.run, out: &out, iterations: o.iterations, started };
    let mut learner = AdvLearner::<D, K> { o, frozen: &frozen, slots, _driver: std::marker::PhantomData };
    session.train(&mut learner, &mut state)
}

/// Runs `host-sim train-adversary`; returns the per-iteration lines.
pub fn run(o: &TrainAdversaryOptions) -> Result<String> {
    let kind = o.kind()?;
    o.run.install(|| match kind {
        AdversaryKind::Optimal => train::<OBS_DIM, OptimalDriver>(o, kind),
        AdversaryKind::PaAd => train::<NUM_JOINTS, PaAdDriver>(o, kind),
    })
}
