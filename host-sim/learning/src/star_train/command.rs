//! `host-sim train-star`: Algorithm 1 against a frozen victim, with a progress bar, a log
//! line per iteration, atomic checkpoints, the learning curve (CSV), and at the end the mask
//! weights image (`firmware::image` kind StarMask) and a manifest (JSON).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};

use super::checkpoint;
use super::config::StarConfig;
use super::rollout::EnvSlot;
use super::trainer::{run_iteration, StarIterationStats, StarTrainState};
pub use crate::onpolicy::attacker::{default_victim, resolve_victim};
use crate::onpolicy::attacker::{env_slots, start_state, Frozen, Start};
use crate::onpolicy::session::{num, with_session_record, Learner, Session};
use crate::onpolicy::PpoHyper;
use crate::ppo::PpoError;
use crate::trainer_run::TrainerRun;
use plant::bounds::BudgetOptions;
use plant::image_io::robot_id;
use plant::robot_config::RobotConfig;

/// The options of `host-sim train-star`.
#[derive(Clone, Debug)]
pub struct TrainStarOptions {
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// The frozen victim: a weights image for this robot, or `nominal` (holds the standing
    /// pose); default robots/<robot>/victim.img.
    pub victim: Option<String>,
    /// The attack budget and its unit (refused with --resume).
    pub budget: BudgetOptions,
    /// Total iterations to reach, in 1..=100000 (a resumed run continues up to this count).
    pub iterations: u64,
    /// Parallel environments, in 1..=1024 (refused with --resume: the checkpoint has its
    /// own).
    pub envs: usize,
    /// Control steps (10 ms) per env per iteration, in 1..=10000 (refused with --resume).
    pub steps: usize,
    /// Seed of the networks, attack RNGs and episode starts, any u64 (refused with
    /// --resume).
    pub seed: u64,
    /// Continue from this checkpoint (all optimiser and RNG state; same victim required).
    pub resume: Option<PathBuf>,
    /// Start a fresh run against `victim` from this checkpoint's settings and networks,
    /// trained against any victim ([`Start::Adapt`]: the adaptive attack on a defended
    /// victim); refused with `resume`.
    pub adapt_from: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, mask.img, manifest.json).
    pub out: PathBuf,
    /// The optimiser's settings (default: the paper's; refused with --resume).
    pub hyper: StarHyperArgs,
    /// Checkpoint period, threads, progress bar.
    pub run: TrainerRun,
    /// The command line recorded as the manifest's `command`: the front end passes its
    /// own (the `host-sim` binary: its argv joined by spaces); the library reads no argv.
    pub command_line: String,
}

impl TrainStarOptions {
    /// Where the run starts ([`Start`]); `resume` and `adapt_from` together are refused.
    pub fn start(&self) -> Result<Start<'_>> {
        Start::of(self.resume.as_deref(), self.adapt_from.as_deref())
    }
}

/// The mask optimiser's settings a run may override (each default: [`StarConfig::default`]).
#[derive(Clone, Debug, Default)]
pub struct StarHyperArgs {
    /// Adam learning rate, in (0, 1] (default 3e-4).
    pub lr: Option<f32>,
    /// Entropy weight alpha, in [0, 1] (default 2e-4; the adversary minimises alpha * 2 H).
    pub alpha: Option<f32>,
    /// Discount per control step, in [0, 1] (default 0.998).
    pub gamma: Option<f32>,
    /// GAE lambda, in [0, 1] (default 0.95; 1 is the paper's Monte-Carlo returns).
    pub lambda: Option<f32>,
    /// Adversary reward for a victim fall, in [0, 1000] (default 10).
    pub fall_penalty: Option<f32>,
}

impl StarHyperArgs {
    /// `base` with the given overrides.
    pub fn apply(&self, base: StarConfig) -> StarConfig {
        StarConfig {
            lr: self.lr.unwrap_or(base.lr),
            alpha: self.alpha.unwrap_or(base.alpha),
            ppo: PpoHyper {
                gamma: self.gamma.unwrap_or(base.ppo.gamma),
                lambda: self.lambda.unwrap_or(base.ppo.lambda),
                ..base.ppo
            },
            fall_penalty: self.fall_penalty.unwrap_or(base.fall_penalty),
            ..base
        }
    }
}

/// The files `train-star` writes into `--out`.
pub const OUTPUTS: [&str; 5] = ["checkpoint.bin", "curve.csv", "curve.png", "mask.img", "manifest.json"];

fn initial_state(o: &TrainStarOptions, robot: &RobotConfig, digest: u64) -> Result<StarTrainState> {
    if let Some(state) = start_state(o.start()?, digest, checkpoint::load) {
        return state;
    }
    let b = o.budget.spec(robot).map_err(anyhow::Error::msg)?;
    let cfg = o.hyper.apply(StarConfig {
        ppo: PpoHyper { envs: o.envs, steps: o.steps, ..StarConfig::default().ppo },
        seed: o.seed,
        eps: b.eps,
        eps_unit: b.unit,
        ..StarConfig::default()
    });
    Ok(StarTrainState::new(cfg, digest)?)
}

/// The progress line of one iteration.
pub fn line(s: &StarIterationStats) -> String {
    format!(
        "it {:>4}  victim reward {:>8.4}  v_x {:>6.3} m/s  falls {:>7.4}/step  mask H {:>6.3} nats  sel {:.3}  V loss {:>9.3}  {:>6.0} steps/s",
        s.iteration, s.victim_reward, s.victim_velocity, s.fall_rate, s.own.mask_entropy, s.own.mask_selected,
        s.update.value_loss, s.steps_per_s
    )
}

fn manifest(o: &TrainStarOptions, f: &Frozen, state: &StarTrainState, session_s: f64) -> serde_json::Value {
    let c = &state.cfg;
    let last = state.history.last().copied().unwrap_or_default();
    let doc = serde_json::json!({
        "victim": f.label,
        "victim_digest": format!("{:016x}", state.victim_digest),
        "eps": num(c.eps),
        "eps_unit": c.eps_unit.name(),
        "seed": c.seed,
        "iterations": state.iteration,
        "env_steps": state.env_steps,
        "config": {
            "envs": c.ppo.envs, "steps": c.ppo.steps, "epochs": c.ppo.epochs, "minibatches": c.ppo.minibatches,
            "gamma": num(c.ppo.gamma), "lambda": num(c.ppo.lambda), "clip": num(c.ppo.clip), "alpha": num(c.alpha),
            "value_coef": num(c.value_coef), "value_scale": num(c.value_scale), "lr": num(c.lr), "max_grad_norm": num(c.max_grad_norm),
            "eps": num(c.eps), "eps_unit": c.eps_unit.name(), "temperature": num(c.temperature), "beta": num(c.beta),
            "noise_scale": num(c.noise_scale), "fall_penalty": num(c.fall_penalty),
        },
        "last_iteration": {
            "victim_reward_per_step": num(last.victim_reward), "victim_velocity_mps": num(last.victim_velocity),
            "fall_rate_per_step": num(last.fall_rate), "mask_entropy_nats": num(last.own.mask_entropy),
            "mask_selected_fraction": num(last.own.mask_selected), "value_loss": num(last.update.value_loss),
            "env_steps_per_s": num(last.steps_per_s),
        },
    });
    // The start was checked when the state was made (`initial_state`).
    let start = o.start().unwrap_or_default();
    with_session_record(doc, &o.command_line, &f.robot.name, start, (state.wall_s, session_s))
}

/// The mask trainer in a training session: its envs against the frozen victim.
struct StarLearner<'a> {
    o: &'a TrainStarOptions,
    frozen: &'a Frozen,
    slots: Vec<EnvSlot>,
}

impl Learner for StarLearner<'_> {
    type State = StarTrainState;
    fn line(row: &StarIterationStats) -> String {
        line(row)
    }
    fn step(&mut self, state: &mut StarTrainState) -> Result<String> {
        Ok(line(&run_iteration(state, &self.frozen.setup(), &mut self.slots)?))
    }
    fn save(path: &Path, state: &StarTrainState) -> Result<(), PpoError> {
        checkpoint::FORMAT.save(path, state)
    }
    fn refresh_figure(&self, csv: &Path, _: &StarTrainState) {
        let title = format!("{} STAR mask: learning curve (Algorithm 1)", self.frozen.robot.name);
        report::plot::curves::refresh(csv, &title, &report::plot::curves::STAR);
    }
    fn write_image(&self, out: &Path, state: &StarTrainState) -> Result<String> {
        let mask = out.join("mask.img");
        plant::image_io::write_image(&mask, robot_id(&self.frozen.robot.name), state.model.mask_body().get())
            .with_context(|| format!("writing {}", mask.display()))?;
        Ok("mask.img".into())
    }
    fn manifest(&self, state: &StarTrainState, session_s: f64) -> serde_json::Value {
        manifest(self.o, self.frozen, state, session_s)
    }
}

fn train(o: &TrainStarOptions) -> Result<String> {
    let started = Instant::now();
    let frozen = Frozen::load(&o.robots, &o.robot, o.victim.as_deref())?;
    let mut state = initial_state(o, &frozen.robot, frozen.digest())?;
    let _lock = plant::out_lock::lock(&o.out)?;
    let slots = env_slots(&frozen.robot, &state.rngs)?;
    let session = Session { run: &o.run, out: &o.out, iterations: o.iterations, started };
    session.train(&mut StarLearner { o, frozen: &frozen, slots }, &mut state)
}

/// Runs `host-sim train-star`; returns the per-iteration lines.
pub fn run(o: &TrainStarOptions) -> Result<String> {
    o.run.install(|| train(o))
}

/// The options of `host-sim star-diagnose`.
#[derive(Clone, Debug)]
pub struct StarDiagnoseOptions {
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// The frozen victim (as `train-star --victim`; default robots/<robot>/victim.img).
    pub victim: Option<String>,
    /// The train-star checkpoint whose network is diagnosed, or `fresh` for the untrained
    /// network of a new run with the paper's settings (default
    /// robots/<robot>/training/star_checkpoint.bin).
    pub checkpoint: Option<String>,
    /// Iterations' worth of rollouts to collect, in 1..=1000.
    pub rollouts: usize,
    /// The markdown report to write.
    pub out: PathBuf,
    /// Worker threads (default: one per core); results do not depend on it.
    pub threads: Option<usize>,
}

impl StarDiagnoseOptions {
    /// The checkpoint path, `None` for `fresh`.
    pub fn checkpoint_path(&self, robot_dir: &Path) -> Option<PathBuf> {
        match self.checkpoint.as_deref() {
            Some("fresh") => None,
            Some(p) => Some(PathBuf::from(p)),
            None => Some(robot_dir.join("training").join("star_checkpoint.bin")),
        }
    }
}

fn diagnose(o: &StarDiagnoseOptions) -> Result<String> {
    let frozen = Frozen::load(&o.robots, &o.robot, o.victim.as_deref())?;
    let (robot, digest) = (&frozen.robot, frozen.digest());
    let (state, source) = match o.checkpoint_path(robot.robot_dir()) {
        Some(p) => (checkpoint::load(&p)?, plant::workspace::shown(&p)),
        None => (StarTrainState::new(StarConfig::default(), digest)?, "a fresh run (seed 1)".into()),
    };
    if state.victim_digest != digest {
        bail!("{source}: the checkpoint was trained against another victim");
    }
    let mut slots = env_slots(robot, &state.rngs)?;
    let d = super::diagnose::diagnose(&state, &frozen.setup(), &mut slots, o.rollouts)?;
    let labels =
        plant::obs_labels::leg_layout(robot).map(|l| plant::obs_labels::labels(&l)).unwrap_or_default();
    let title = format!(
        "{}: the STAR mask trainer's gradient signal, network of {source} (iteration {})",
        robot.name, state.iteration
    );
    let md = super::diagnose::markdown(&d, &labels, &title);
    plant::image_io::write_atomic(&o.out, md.as_bytes())
        .with_context(|| format!("writing {}", o.out.display()))?;
    Ok(format!("{md}\nwrote {}\n", o.out.display()))
}

/// Runs `host-sim star-diagnose`; returns the report.
pub fn run_diagnose(o: &StarDiagnoseOptions) -> Result<String> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = o.threads {
        pool = pool.num_threads(n);
    }
    pool.build()?.install(|| diagnose(o))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(out: &Path) -> TrainStarOptions {
        TrainStarOptions {
            robots: plant::robots::robots_dir(),
            robot: "anymal".into(),
            victim: Some("nominal".into()),
            budget: BudgetOptions::default(),
            iterations: 1,
            envs: 2,
            steps: 8,
            seed: 3,
            resume: None,
            adapt_from: None,
            out: out.into(),
            hyper: StarHyperArgs::default(),
            run: TrainerRun { checkpoint_every: 1, threads: Some(2), quiet: true },
            command_line: "host-sim train-star --robot anymal --victim nominal".into(),
        }
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let out = std::env::temp_dir().join(format!("star-train-bad-{}", std::process::id()));
        assert!(run(&TrainStarOptions { envs: 0, ..opts(&out) }).is_err());
        assert!(run(&TrainStarOptions {
            budget: BudgetOptions { eps: Some(f32::NAN), eps_unit: None },
            ..opts(&out)
        })
        .is_err());
        assert!(run(&TrainStarOptions { victim: Some("/no/such/victim.img".into()), ..opts(&out) }).is_err());
        assert!(run(&TrainStarOptions { robot: "no-such-robot".into(), ..opts(&out) }).is_err());
        let bad = out.join("bad.bin");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(&bad, b"not a checkpoint").unwrap();
        assert!(run(&TrainStarOptions { resume: Some(bad), ..opts(&out) }).is_err());
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn a_run_writes_its_outputs_and_resumes() {
        let out = std::env::temp_dir().join(format!("star-train-cli-{}", std::process::id()));
        let text = run(&opts(&out)).unwrap();
        assert_eq!(text.lines().filter(|l| l.starts_with("it ")).count(), 1);
        let mask = plant::victim::load_mask(&out.join("mask.img")).unwrap();
        assert_eq!(mask.robot, firmware::image::RobotId::Anymal);
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
        for key in ["command", "seed", "iterations", "train_wall_s", "last_iteration", "victim"] {
            assert!(m.get(key).is_some(), "manifest lacks {key}");
        }
        assert_eq!(m["last_iteration"]["fall_rate_per_step"], serde_json::json!(0.0));
        // The command is the one it was given, exactly: the library reads no argv.
        assert_eq!(m["command"], serde_json::json!(opts(&out).command_line));
        let again =
            TrainStarOptions { iterations: 2, resume: Some(out.join("checkpoint.bin")), ..opts(&out) };
        run(&again).unwrap();
        let s = checkpoint::load(&out.join("checkpoint.bin")).unwrap();
        assert_eq!((s.iteration, s.history.len(), s.cfg.seed), (2, 2, 3));
        let csv = std::fs::read_to_string(out.join("curve.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
        let _ = std::fs::remove_dir_all(&out);
    }
}
