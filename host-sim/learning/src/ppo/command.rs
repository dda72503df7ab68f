//! `host-sim train-victim`: PPO on a robot's [`RobotTask`]s, with a progress bar, a log line
//! per iteration, atomic checkpoints, the learning curve (CSV), and at the end the victim
//! weights image and a manifest (JSON).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};

use super::checkpoint;
use super::config::PpoConfig;
use super::export::write_victim;
use super::robot_task::RobotTask;
use super::trainer::{run_iteration, IterationStats, TrainState};
use super::PpoError;
pub(crate) use crate::onpolicy::session::num;
use crate::onpolicy::session::{with_session_record, Learner, Session, Start};
use crate::onpolicy::PpoHyper;
use crate::trainer_run::TrainerRun;
use plant::image_io::robot_id;
use plant::robot_config::RobotConfig;

/// The options of `host-sim train-victim`.
#[derive(Clone, Debug)]
pub struct TrainVictimOptions {
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Total iterations to reach, in 1..=100000 (a resumed run continues up to this count).
    pub iterations: u64,
    /// Parallel environments, in 1..=1024 (refused with --resume: the checkpoint's count is
    /// used).
    pub envs: usize,
    /// Control steps (10 ms) per env per iteration, in 1..=10000 (refused with --resume).
    pub steps: usize,
    /// Seed of weights, action noise and episode starts, any u64 (refused with --resume).
    pub seed: u64,
    /// Discount per control step, in [0, 1] (refused with --resume); 0.996 as
    /// raisimGymTorch's runner, 0.998 is the paper's.
    pub gamma: f32,
    /// Continue from this checkpoint (all optimiser, normaliser and RNG state); it must be
    /// this robot's.
    pub resume: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, victim.bin, manifest.json).
    pub out: PathBuf,
    /// Checkpoint period, threads, progress bar.
    pub run: TrainerRun,
    /// The command line recorded as the manifest's `command`: the front end passes its
    /// own (the `host-sim` binary: its argv joined by spaces); the library reads no argv.
    pub command_line: String,
}

/// The files `train-victim` writes into `--out`.
pub const OUTPUTS: [&str; 5] = ["checkpoint.bin", "curve.csv", "curve.png", "victim.bin", "manifest.json"];

fn initial_state(o: &TrainVictimOptions, robot: &RobotConfig) -> Result<TrainState> {
    let mut state = match &o.resume {
        Some(path) => plant::victim::load_for::<TrainState>(path, robot)?,
        None => {
            let cfg = PpoConfig {
                ppo: PpoHyper { envs: o.envs, steps: o.steps, gamma: o.gamma, ..PpoConfig::default().ppo },
                seed: o.seed,
                ..PpoConfig::default()
            };
            TrainState::new(cfg)?
        }
    };
    // A version-1 checkpoint names no robot: from now on it names this one.
    state.robot = robot_id(&robot.name);
    Ok(state)
}

/// The log / progress line of one iteration.
pub(crate) fn line(s: &IterationStats) -> String {
    format!(
        "it {:>4}  reward {:>8.4}  v_x {:>6.3} m/s  falls {:>7.4}/step  lr {:.2e}  std {:.3}  {:>6.0} steps/s  sim {:.1} s  update {:.1} s",
        s.iteration, s.mean_reward, s.forward_velocity, s.fall_rate, s.lr, s.mean_std, s.steps_per_s, s.sim_s, s.update_s
    )
}

fn manifest(
    o: &TrainVictimOptions,
    robot: &RobotConfig,
    state: &TrainState,
    session_s: f64,
) -> serde_json::Value {
    let c = &state.cfg;
    let last = state.history.last().copied().unwrap_or_default();
    let doc = serde_json::json!({
        "actuator": robot.actuators.model.name(),
        "sensors": robot.sensors.describe(),
        "seed": c.seed,
        "iterations": state.iteration,
        "env_steps": state.env_steps,
        "machine_cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        "config": {
            "envs": c.ppo.envs, "steps": c.ppo.steps, "epochs": c.ppo.epochs, "minibatches": c.ppo.minibatches,
            "gamma": num(c.ppo.gamma), "lambda": num(c.ppo.lambda), "clip": num(c.ppo.clip), "value_coef": num(c.value_coef),
            "max_grad_norm": num(c.max_grad_norm), "lr": num(c.lr), "desired_kl": num(c.schedule.desired_kl),
            "init_std": num(c.init_std), "min_std": num(c.min_std), "terminal_reward": num(c.terminal_reward),
        },
        "last_iteration": {
            "mean_reward": num(last.mean_reward), "forward_velocity_mps": num(last.forward_velocity),
            "fall_rate": num(last.fall_rate), "lr": num(last.lr), "mean_std": num(last.mean_std),
            "env_steps_per_s": num(last.steps_per_s), "sim_s": num(last.sim_s), "update_s": num(last.update_s),
        },
    });
    let start = Start::resuming(o.resume.as_deref());
    with_session_record(doc, &o.command_line, &robot.name, start, (state.wall_s, session_s))
}

/// The victim's PPO in a training session: its robot tasks.
struct VictimLearner<'a> {
    o: &'a TrainVictimOptions,
    robot: &'a RobotConfig,
    tasks: Vec<RobotTask>,
}

impl Learner for VictimLearner<'_> {
    type State = TrainState;
    fn line(row: &IterationStats) -> String {
        line(row)
    }
    fn step(&mut self, state: &mut TrainState) -> Result<String> {
        Ok(line(&run_iteration(state, &mut self.tasks)?))
    }
    fn save(path: &Path, state: &TrainState) -> Result<(), PpoError> {
        checkpoint::save(path, state)
    }
    fn refresh_figure(&self, csv: &Path, _: &TrainState) {
        let title = format!("{} victim: PPO learning curve", self.robot.name);
        report::plot::curves::refresh(csv, &title, &report::plot::curves::VICTIM);
    }
    fn write_image(&self, out: &Path, state: &TrainState) -> Result<String> {
        write_victim(&out.join("victim.bin"), state, self.robot)?;
        Ok("victim.bin".into())
    }
    fn manifest(&self, state: &TrainState, session_s: f64) -> serde_json::Value {
        manifest(self.o, self.robot, state, session_s)
    }
}

/// A fresh env task per env of `robot`, seeded from `seed`.
pub(crate) fn robot_tasks(robot: &RobotConfig, envs: usize, seed: u64) -> Result<Vec<RobotTask>> {
    (0..envs)
        .map(|_| RobotTask::new(robot, seed))
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| format!("building the {} environments", robot.name))
}

fn train(o: &TrainVictimOptions) -> Result<String> {
    let started = Instant::now();
    let robot = plant::robots::load_named_in(&o.robots, &o.robot)?;
    let mut state = initial_state(o, &robot)?;
    let _lock = plant::out_lock::lock(&o.out)?;
    let tasks = robot_tasks(&robot, state.cfg.ppo.envs, state.cfg.seed)?;
    let session = Session { run: &o.run, out: &o.out, iterations: o.iterations, started };
    session.train(&mut VictimLearner { o, robot: &robot, tasks }, &mut state)
}

/// Runs `host-sim train-victim`; returns the per-iteration lines.
pub fn run(o: &TrainVictimOptions) -> Result<String> {
    o.run.install(|| train(o))
}
