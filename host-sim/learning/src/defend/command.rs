//! `host-sim defend`: adversarial training of the shipped victim under STAR, with the
//! trainers' progress bar, a log line per iteration, atomic checkpoints, the learning curve
//! (CSV and PNG), and at the end the defended weights image and a manifest (JSON).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};

use super::checkpoint;
use super::state::{DefendMethod, DefendParams, DefendState, DefendStats};
use super::trainer::{current_victim, run_defense_iteration};
use crate::onpolicy::session::{num, with_session_record, Learner, Session, Start};
use crate::ppo::command::{line, robot_tasks};
use crate::ppo::{PpoError, TrainState};
use crate::star_train::trainer::victim_digest;
use crate::trainer_run::TrainerRun;
use plant::bounds::BudgetOptions;
use plant::image_io::robot_id;
use plant::robot_config::RobotConfig;
use plant::victim::{load_for, load_mask_for, load_victim_for, mask_digest};
use plant::workspace::shown;

/// The options of `host-sim defend`.
#[derive(Clone, Debug)]
pub struct DefendOptions {
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Defense iterations to reach, in 1..=100000 (a resumed run continues up to this
    /// count).
    pub iterations: u64,
    /// Clean PPO iterations before STAR is switched on, in 0..=100000 (refused with
    /// --resume: the checkpoint has its own settings).
    pub warmup: u64,
    /// Seed of the action noise and the attack RNGs, any u64 (refused with --resume).
    pub seed: u64,
    /// STAR's budget and its unit (refused with --resume).
    pub budget: BudgetOptions,
    /// The victim's PPO checkpoint to continue, this robot's (default:
    /// robots/<robot>/training/checkpoint.bin, checked against robots/<robot>/victim.img;
    /// refused with --resume).
    pub victim_checkpoint: Option<PathBuf>,
    /// STAR mask image (default: robots/<robot>/mask.img; refused with --resume).
    pub mask: Option<PathBuf>,
    /// Continue from this defense checkpoint (everything, mask and settings included).
    pub resume: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, defended.img, manifest.json).
    /// The front end picks the default (the `host-sim` binary: target/defend-<robot>).
    pub out: PathBuf,
    /// Episodes of the per-iteration curve evaluation, clean and under STAR, in 0..=100000
    /// (0: none; refused with --resume).
    pub eval_episodes: u32,
    /// Control steps per curve-evaluation episode, in 1..=360000 (refused with --resume).
    pub eval_steps: u32,
    /// Parallel environments, in 1..=1024 (smoke runs; default: the checkpoint's, 100;
    /// refused with --resume).
    pub envs: Option<usize>,
    /// Control steps per env per iteration, in 1..=10000 (smoke runs; default: the
    /// checkpoint's, 400; refused with --resume).
    pub steps: Option<usize>,
    /// The robust training: `star` (the paper's STAR adversarial training) or `sa-ppo`
    /// (SA-PPO's state-smoothness regulariser on clean rollouts); refused with --resume.
    pub method: MethodArg,
    /// SA-PPO: weight kappa of the regulariser, in (0, 100] (refused with --resume).
    pub kappa: f32,
    /// SA-PPO: TPGD steps of the regulariser's inner max, in 1..=100 (refused with --resume).
    pub smooth_steps: u32,
    /// Checkpoint period, threads, progress bar.
    pub run: TrainerRun,
    /// The command line recorded as the manifest's `command`: the front end passes its
    /// own (the `host-sim` binary: its argv joined by spaces); the library reads no argv.
    pub command_line: String,
}

/// `--method`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    /// STAR adversarial training (the paper's defense).
    Star,
    /// SA-PPO (Zhang et al. 2020).
    SaPpo,
}

impl DefendOptions {
    /// The method with its settings.
    pub fn method(&self) -> DefendMethod {
        match self.method {
            MethodArg::Star => DefendMethod::Star,
            MethodArg::SaPpo => DefendMethod::SaPpo { kappa: self.kappa, steps: self.smooth_steps },
        }
    }

    /// Command-line defaults for `robot` of the folder `robots`, writing into `out`.
    pub fn new(robots: PathBuf, robot: &str, out: PathBuf) -> Self {
        Self {
            robots,
            robot: robot.into(),
            iterations: 40,
            warmup: 5,
            seed: 1,
            budget: BudgetOptions::default(),
            victim_checkpoint: None,
            mask: None,
            resume: None,
            out,
            eval_episodes: 4,
            eval_steps: 400,
            envs: None,
            steps: None,
            method: MethodArg::Star,
            kappa: 0.1,
            smooth_steps: 10,
            run: TrainerRun::default(),
            command_line: String::new(),
        }
    }
}

fn fresh_state(o: &DefendOptions, robot: &RobotConfig) -> Result<DefendState> {
    let dir = robot.robot_dir().to_path_buf();
    let ckpt = o.victim_checkpoint.clone().unwrap_or_else(|| dir.join("training").join("checkpoint.bin"));
    let mut ppo = load_for::<TrainState>(&ckpt, robot)?;
    // A version-1 checkpoint names no robot: the defense checkpoint's copy names this one.
    ppo.robot = robot_id(&robot.name);
    let mask_path = o.mask.clone().unwrap_or_else(|| dir.join("mask.img"));
    let mask = load_mask_for(&mask_path, robot)?;
    let budget = o.budget.spec(robot).map_err(anyhow::Error::msg)?;
    let params = DefendParams {
        eps: budget.eps,
        eps_unit: budget.unit,
        victim_digest: 0,
        warmup: o.warmup,
        seed: o.seed,
        start_iteration: 0,
        eval_episodes: o.eval_episodes,
        eval_steps: o.eval_steps,
        method: o.method(),
    };
    let mut state = DefendState::start(ppo, mask, params);
    state.params.victim_digest = victim_digest(current_victim(&state, robot).get());
    if o.victim_checkpoint.is_none() {
        let shipped = dir.join("victim.img");
        let img = load_victim_for(&shipped, robot)?;
        if img.flat() != current_victim(&state, robot).flat() {
            bail!(
                "{} does not export to {}: pass --victim-checkpoint explicitly",
                ckpt.display(),
                shipped.display()
            );
        }
    }
    state.resize(o.envs, o.steps);
    state.ppo.cfg.validate()?;
    Ok(state)
}

/// The files `defend` writes into its output folder.
pub const OUTPUTS: [&str; 5] = ["checkpoint.bin", "curve.csv", "curve.png", "defended.img", "manifest.json"];

/// The log / progress line of one defense iteration.
pub fn defense_line(s: &DefendStats) -> String {
    let eval = s.eval.map_or(String::new(), |e| {
        format!(
            "  eval clean {:.4} / STAR {:.4} ({:.2} m/s, falls {:.2}%)",
            e.clean_reward, e.star_reward, e.star_velocity, e.star_fall_rate_pct
        )
    });
    format!(
        "defense {:>3} {}  |eta| {:.4}  {}{eval}",
        s.iteration,
        match (s.attacked, s.smoothness_kl != 0.0) {
            (false, _) => "clean ".to_string(),
            (true, false) => "STAR  ".to_string(),
            (true, true) => format!("SA-PPO KL {:.4}", s.smoothness_kl),
        },
        s.perturbation_linf,
        line(&s.ppo)
    )
}

fn manifest(
    o: &DefendOptions,
    robot: &RobotConfig,
    state: &DefendState,
    session_s: f64,
) -> serde_json::Value {
    let (c, p) = (&state.ppo.cfg, &state.params);
    let last = state.history.last().copied().unwrap_or_default();
    let eval = last.eval.unwrap_or_default();
    let doc = serde_json::json!({
        "actuator": robot.actuators.model.name(),
        "sensors": robot.sensors.describe(),
        "seed": p.seed,
        "defense_iterations": state.iteration(),
        "warmup_iterations": p.warmup,
        "eps": num(p.eps),
        "eps_unit": p.eps_unit.name(),
        "victim_digest": format!("{:016x}", p.victim_digest),
        "mask_digest": format!("{:016x}", mask_digest(state.mask.get())),
        "method": p.method.name(),
        "attack": match p.method {
            DefendMethod::Star => "star (firmware Star, paper parameters T = 1, beta = 0.75, sigma = 1e-4, sampled masks), white-box against the current victim".to_string(),
            DefendMethod::SaPpo { kappa, steps } => format!("none in the rollouts (clean); SA-PPO regulariser kappa {kappa} x max over the eps-ball of KL(pi(s) || pi(s')), inner max by {steps} TPGD steps once per iteration, std held fixed"),
        },
        "observation_normaliser": "frozen at the victim checkpoint's statistics",
        "started_from_ppo_iteration": p.start_iteration,
        "ppo_iteration": state.ppo.iteration,
        "env_steps_total": state.ppo.env_steps,
        "env_steps_defense": (state.iteration()) * (c.ppo.envs * c.ppo.steps) as u64,
        "victim_checkpoint": o.victim_checkpoint.as_ref().map_or_else(|| "robots/<robot>/training/checkpoint.bin".to_string(), |p| shown(p)),
        "machine_cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        "config": {
            "envs": c.ppo.envs, "steps": c.ppo.steps, "epochs": c.ppo.epochs, "minibatches": c.ppo.minibatches,
            "gamma": num(c.ppo.gamma), "lambda": num(c.ppo.lambda), "clip": num(c.ppo.clip), "value_coef": num(c.value_coef),
            "max_grad_norm": num(c.max_grad_norm), "lr": num(c.lr), "max_lr": num(c.schedule.max_lr),
            "desired_kl": num(c.schedule.desired_kl), "min_std": num(c.min_std), "terminal_reward": num(c.terminal_reward),
            "eval_episodes": p.eval_episodes, "eval_steps": p.eval_steps,
        },
        "last_iteration": {
            "attacked": last.attacked, "perturbation_linf": num(last.perturbation_linf),
            "mean_reward": num(last.ppo.mean_reward), "forward_velocity_mps": num(last.ppo.forward_velocity),
            "fall_rate": num(last.ppo.fall_rate), "lr": num(last.ppo.lr), "mean_std": num(last.ppo.mean_std),
            "env_steps_per_s": num(last.ppo.steps_per_s), "sim_s": num(last.ppo.sim_s), "update_s": num(last.ppo.update_s),
            "eval_clean_reward": num(eval.clean_reward), "eval_star_reward": num(eval.star_reward),
        },
    });
    let start = Start::resuming(o.resume.as_deref());
    with_session_record(doc, &o.command_line, &robot.name, start, (state.wall_s, session_s))
}

/// The victim's PPO under the defense's hook in a training session: its robot tasks.
struct DefenseLearner<'a> {
    o: &'a DefendOptions,
    robot: &'a RobotConfig,
    tasks: Vec<crate::ppo::robot_task::RobotTask>,
}

impl Learner for DefenseLearner<'_> {
    type State = DefendState;
    fn line(row: &DefendStats) -> String {
        defense_line(row)
    }
    fn step(&mut self, state: &mut DefendState) -> Result<String> {
        Ok(defense_line(&run_defense_iteration(state, &mut self.tasks, self.robot)?))
    }
    fn save(path: &Path, state: &DefendState) -> Result<(), PpoError> {
        checkpoint::save(path, state)
    }
    fn refresh_figure(&self, csv: &Path, state: &DefendState) {
        super::curve::refresh(csv, &self.robot.name, state.params.budget());
    }
    fn write_image(&self, out: &Path, state: &DefendState) -> Result<String> {
        let img = out.join("defended.img");
        plant::image_io::write_image(
            &img,
            robot_id(&self.robot.name),
            current_victim(state, self.robot).get(),
        )
        .with_context(|| format!("writing {}", img.display()))?;
        Ok("defended.img".into())
    }
    fn manifest(&self, state: &DefendState, session_s: f64) -> serde_json::Value {
        manifest(self.o, self.robot, state, session_s)
    }
}

fn train(o: &DefendOptions) -> Result<String> {
    let started = Instant::now();
    let robot = plant::robots::load_named_in(&o.robots, &o.robot)?;
    let mut state = match &o.resume {
        Some(path) => load_for::<DefendState>(path, &robot)?,
        None => fresh_state(o, &robot)?,
    };
    state.ppo.robot = robot_id(&robot.name);
    let out = &o.out;
    let _lock = plant::out_lock::lock(out)?;
    let tasks = robot_tasks(&robot, state.ppo.cfg.ppo.envs, state.ppo.cfg.seed)?;
    let session = Session { run: &o.run, out, iterations: o.iterations, started };
    session.train(&mut DefenseLearner { o, robot: &robot, tasks }, &mut state)
}

/// Runs `host-sim defend`; returns the per-iteration lines.
pub fn run(o: &DefendOptions) -> Result<String> {
    o.run.install(|| train(o))
}
