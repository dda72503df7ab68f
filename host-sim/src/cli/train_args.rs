//! The trainers' command lines: a clap twin of each learning-crate options struct (same
//! flags, defaults, bounds and help), converted into it with `From` / `options()`, so that the
//! learning crate knows no command line. [`super::Command`] holds these in its
//! variants; the library runs the typed options. The conversion leaves `command_line` (what
//! a manifest records as its `command`) empty: [`super::execute`] fills it in with the
//! command line it is given. The robots folder they pass is [`crate::robots::robots_dir`].

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, TrainerRunArgs};

twin! {
    /// The options of `host-sim train-victim`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct TrainVictimArgs => learning::ppo::command::TrainVictimOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// Total iterations to reach, in 1..=100000 (a resumed run continues up to this count).
        #[arg(long, default_value_t = 1, value_parser = crate::cli_args::iterations())]
        pub iterations: u64,
        /// Parallel environments, in 1..=1024 (refused with --resume: the checkpoint's count is
        /// used).
        #[arg(long, default_value_t = 100, value_parser = crate::cli_args::envs(), conflicts_with = "resume")]
        pub envs: usize,
        /// Control steps (10 ms) per env per iteration, in 1..=10000 (refused with --resume).
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::rollout_steps(), conflicts_with = "resume")]
        pub steps: usize,
        /// Seed of weights, action noise and episode starts, any u64 (refused with --resume).
        #[arg(long, default_value_t = 1, conflicts_with = "resume")]
        pub seed: u64,
        /// Discount per control step, in [0, 1] (refused with --resume); 0.996 as
        /// raisimGymTorch's runner, 0.998 is the paper's.
        #[arg(long, default_value_t = 0.996, value_parser = crate::cli_args::parse_discount, conflicts_with = "resume")]
        pub gamma: f32,
        /// Continue from this checkpoint (all optimiser, normaliser and RNG state); it must be
        /// this robot's.
        #[arg(long)]
        pub resume: Option<PathBuf>,
        /// Output folder (checkpoint.bin, curve.csv, curve.png, victim.bin, manifest.json).
        #[arg(long, default_value = "target/train-victim")]
        pub out: PathBuf,
        /// Checkpoint period, threads, progress bar.
        #[command(flatten)]
        pub run: TrainerRunArgs,
        ; robots: crate::robots::robots_dir(), command_line: String::new()
    }
}

twin! {
    /// The options of `host-sim export-critic`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct ExportCriticArgs => learning::ppo::export_critic::ExportCriticOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// The victim's PPO checkpoint, or a defense checkpoint (`defend`) for a defended
        /// victim's critic; default robots/<robot>/training/checkpoint.bin.
        #[arg(long)]
        pub checkpoint: Option<PathBuf>,
        /// The victim image the checkpoint must export to; default robots/<robot>/victim.img.
        #[arg(long)]
        pub victim: Option<PathBuf>,
        /// Where to write the image (and `<stem>.manifest.json` beside it); default
        /// robots/<robot>/critic.img.
        #[arg(long)]
        pub out: Option<PathBuf>,
        ; robots: crate::robots::robots_dir(), command_line: String::new()
    }
}

/// What a learner against a frozen victim trains on, and how long (`train-star`,
/// `train-adversary`).
#[derive(Clone, Debug, clap::Args)]
pub struct AttackerSetup {
    /// Robot: a directory under robots/ (anymal, aliengo).
    #[arg(long)]
    pub robot: String,
    /// The frozen victim: a weights image for this robot, or `nominal` (holds the standing
    /// pose); default robots/<robot>/victim.img.
    #[arg(long)]
    pub victim: Option<String>,
    /// The attack budget and its unit (refused with --resume).
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// Total iterations to reach, in 1..=100000 (a resumed run continues up to this count).
    #[arg(long, default_value_t = 1, value_parser = crate::cli_args::iterations())]
    pub iterations: u64,
    /// Parallel environments, in 1..=1024 (refused with --resume: the checkpoint has its
    /// own).
    #[arg(long, default_value_t = 16, value_parser = crate::cli_args::envs(), conflicts_with = "resume")]
    pub envs: usize,
    /// Control steps (10 ms) per env per iteration, in 1..=10000 (refused with --resume).
    #[arg(long, default_value_t = 400, value_parser = crate::cli_args::rollout_steps(), conflicts_with = "resume")]
    pub steps: usize,
    /// Seed of the networks, attack RNGs and episode starts, any u64 (refused with
    /// --resume).
    #[arg(long, default_value_t = 1, conflicts_with = "resume")]
    pub seed: u64,
    /// Continue from this checkpoint (all optimiser and RNG state; same victim required).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Start a fresh run against --victim from this checkpoint's settings and networks,
    /// trained against any victim (the adaptive attack on a defended victim): the
    /// iteration count, optimiser moments and RNGs start anew; refused with --resume.
    #[arg(long, conflicts_with_all = ["resume", "envs", "steps", "seed"])]
    pub adapt_from: Option<PathBuf>,
}

impl AttackerSetup {
    /// Whether the run starts from a checkpoint (`--resume` or `--adapt-from`), whose
    /// settings it keeps.
    pub fn from_checkpoint(&self) -> bool {
        self.resume.is_some() || self.adapt_from.is_some()
    }
}

/// The options of `host-sim train-star`.
#[derive(Clone, Debug, clap::Args)]
pub struct TrainStarArgs {
    /// The robot, the frozen victim, the budget, iterations, rollout size, seed and the
    /// checkpoint to resume.
    #[command(flatten)]
    pub setup: AttackerSetup,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, mask.img, manifest.json).
    #[arg(long, default_value = "target/train-star")]
    pub out: PathBuf,
    /// The optimiser's settings (default: the paper's; refused with --resume).
    #[command(flatten)]
    pub hyper: StarHyperFlags,
    /// Checkpoint period, threads, progress bar.
    #[command(flatten)]
    pub run: TrainerRunArgs,
}

impl From<TrainStarArgs> for learning::star_train::command::TrainStarOptions {
    fn from(a: TrainStarArgs) -> Self {
        Self {
            robots: crate::robots::robots_dir(),
            robot: a.setup.robot,
            victim: a.setup.victim,
            budget: a.setup.budget.into(),
            iterations: a.setup.iterations,
            envs: a.setup.envs,
            steps: a.setup.steps,
            seed: a.setup.seed,
            resume: a.setup.resume,
            adapt_from: a.setup.adapt_from,
            out: a.out,
            hyper: a.hyper.into(),
            run: a.run.into(),
            command_line: String::new(),
        }
    }
}

/// The mask optimiser's settings a run may override (each default: [`learning::star_train::config::StarConfig::default`]).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct StarHyperFlags {
    /// Adam learning rate, in (0, 1] (default 3e-4).
    #[arg(long, value_parser = parse_lr, conflicts_with_all = ["resume", "adapt_from"])]
    pub lr: Option<f32>,
    /// Entropy weight alpha, in [0, 1] (default 2e-4; the adversary minimises alpha * 2 H).
    #[arg(long, value_parser = parse_alpha, conflicts_with_all = ["resume", "adapt_from"])]
    pub alpha: Option<f32>,
    /// Discount per control step, in [0, 1] (default 0.998).
    #[arg(long, value_parser = crate::cli_args::parse_discount, conflicts_with_all = ["resume", "adapt_from"])]
    pub gamma: Option<f32>,
    /// GAE lambda, in [0, 1] (default 0.95; 1 is the paper's Monte-Carlo returns).
    #[arg(long, value_parser = crate::cli_args::parse_discount, conflicts_with_all = ["resume", "adapt_from"])]
    pub lambda: Option<f32>,
    /// Adversary reward for a victim fall, in [0, 1000] (default 10).
    #[arg(long, value_parser = parse_fall_penalty, conflicts_with_all = ["resume", "adapt_from"])]
    pub fall_penalty: Option<f32>,
}

impl From<StarHyperFlags> for learning::star_train::command::StarHyperArgs {
    fn from(a: StarHyperFlags) -> Self {
        Self { lr: a.lr, alpha: a.alpha, gamma: a.gamma, lambda: a.lambda, fall_penalty: a.fall_penalty }
    }
}

twin! {
    /// The options of `host-sim star-diagnose`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct StarDiagnoseArgs => learning::star_train::command::StarDiagnoseOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// The frozen victim (as `train-star --victim`; default robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// The train-star checkpoint whose network is diagnosed, or `fresh` for the untrained
        /// network of a new run with the paper's settings (default
        /// robots/<robot>/training/star_checkpoint.bin).
        #[arg(long)]
        pub checkpoint: Option<String>,
        /// Iterations' worth of rollouts to collect, in 1..=1000.
        #[arg(long, default_value_t = 20, value_parser = crate::cli_args::ranged_usize(1..=1000))]
        pub rollouts: usize,
        /// The markdown report to write.
        #[arg(long, default_value = "target/star-diagnose.md")]
        pub out: PathBuf,
        /// Worker threads (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        ; robots: crate::robots::robots_dir()
    }
}

/// The options of `host-sim train-adversary`.
#[derive(Clone, Debug, clap::Args)]
pub struct TrainAdversaryArgs {
    /// Which learned attack: `optimal` (ATLA's, the perturbation itself) or `pa-ad` (a
    /// direction in action space and a gradient realiser). Refused with --resume (the
    /// checkpoint names its own).
    #[arg(long, value_enum, conflicts_with_all = ["resume", "adapt_from"])]
    pub kind: Option<AdversaryKindArg>,
    /// The robot, the frozen victim, the budget, iterations, rollout size, seed and the
    /// checkpoint to resume.
    #[command(flatten)]
    pub setup: AttackerSetup,
    /// PA-AD's realiser steps per tick, in 1..=100 (refused with --resume).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100), conflicts_with_all = ["resume", "adapt_from"])]
    pub realiser_steps: u32,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, <kind>.img, manifest.json);
    /// default target/train-adversary/<kind>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Checkpoint period, threads, progress bar.
    #[command(flatten)]
    pub run: TrainerRunArgs,
}

impl From<TrainAdversaryArgs> for learning::adv_train::command::TrainAdversaryOptions {
    fn from(a: TrainAdversaryArgs) -> Self {
        Self {
            kind: a.kind.map(Into::into),
            robots: crate::robots::robots_dir(),
            robot: a.setup.robot,
            victim: a.setup.victim,
            budget: a.setup.budget.into(),
            realiser_steps: a.realiser_steps,
            iterations: a.setup.iterations,
            envs: a.setup.envs,
            steps: a.setup.steps,
            seed: a.setup.seed,
            resume: a.setup.resume,
            adapt_from: a.setup.adapt_from,
            out: a.out,
            default_out: PathBuf::from(ADVERSARY_OUT),
            run: a.run.into(),
            command_line: String::new(),
        }
    }
}

/// Where `train-adversary` writes without `--out`: this folder's `<kind>` subfolder.
pub const ADVERSARY_OUT: &str = "target/train-adversary";

/// Where `defend` writes without `--out`, for `robot`.
pub fn defend_out(robot: &str) -> PathBuf {
    PathBuf::from(format!("target/defend-{robot}"))
}

/// The learned attacks this trainer makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AdversaryKindArg {
    /// ATLA's optimal attack: `eta = eps tanh(u)`, `u` the head's 34 outputs.
    Optimal,
    /// PA-AD: a 12-value direction, realised by sign steps on `d . mu(s')`.
    #[value(name = "pa-ad")]
    PaAd,
}

impl From<AdversaryKindArg> for learning::adv_train::AdversaryKind {
    fn from(a: AdversaryKindArg) -> Self {
        match a {
            AdversaryKindArg::Optimal => Self::Optimal,
            AdversaryKindArg::PaAd => Self::PaAd,
        }
    }
}

/// The options of `host-sim defend`.
#[derive(Clone, Debug, clap::Args)]
pub struct DefendArgs {
    /// Robot: a directory under robots/ (anymal, aliengo).
    #[arg(long)]
    pub robot: String,
    /// Defense iterations to reach, in 1..=100000 (a resumed run continues up to this
    /// count).
    #[arg(long, default_value_t = 40, value_parser = crate::cli_args::iterations())]
    pub iterations: u64,
    /// Clean PPO iterations before STAR is switched on, in 0..=100000 (refused with
    /// --resume: the checkpoint has its own settings).
    #[arg(
        long,
        default_value_t = 5,
        value_parser = crate::cli_args::ranged(crate::cli_args::ITERATION_COUNT),
        conflicts_with = "resume"
    )]
    pub warmup: u64,
    /// Seed of the action noise and the attack RNGs, any u64 (refused with --resume).
    #[arg(long, default_value_t = 1, conflicts_with = "resume")]
    pub seed: u64,
    /// STAR's budget and its unit (refused with --resume).
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// The victim's PPO checkpoint to continue, this robot's (default:
    /// robots/<robot>/training/checkpoint.bin, checked against robots/<robot>/victim.img;
    /// refused with --resume).
    #[arg(long, conflicts_with = "resume")]
    pub victim_checkpoint: Option<PathBuf>,
    /// STAR mask image (default: robots/<robot>/mask.img; refused with --resume).
    #[arg(long, conflicts_with = "resume")]
    pub mask: Option<PathBuf>,
    /// Continue from this defense checkpoint (everything, mask and settings included).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Output folder (checkpoint.bin, curve.csv, curve.png, defended.img, manifest.json);
    /// default target/defend-<robot>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Episodes of the per-iteration curve evaluation, clean and under STAR, in 0..=100000
    /// (0: none; refused with --resume).
    #[arg(
        long,
        default_value_t = 4,
        value_parser = crate::cli_args::ranged(crate::cli_args::EVAL_EPISODES),
        conflicts_with = "resume"
    )]
    pub eval_episodes: u32,
    /// Control steps per curve-evaluation episode, in 1..=360000 (refused with --resume).
    #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps(), conflicts_with = "resume")]
    pub eval_steps: u32,
    /// Parallel environments, in 1..=1024 (smoke runs; default: the checkpoint's, 100;
    /// refused with --resume).
    #[arg(long, value_parser = crate::cli_args::envs(), conflicts_with = "resume")]
    pub envs: Option<usize>,
    /// Control steps per env per iteration, in 1..=10000 (smoke runs; default: the
    /// checkpoint's, 400; refused with --resume).
    #[arg(long, value_parser = crate::cli_args::rollout_steps(), conflicts_with = "resume")]
    pub steps: Option<usize>,
    /// The robust training: `star` (the paper's STAR adversarial training) or `sa-ppo`
    /// (SA-PPO's state-smoothness regulariser on clean rollouts); refused with --resume.
    #[arg(long, value_enum, default_value = "star", conflicts_with = "resume")]
    pub method: DefendMethodArg,
    /// SA-PPO: weight kappa of the regulariser, in (0, 100] (refused with --resume).
    #[arg(long, default_value_t = 0.1, value_parser = parse_kappa, conflicts_with = "resume")]
    pub kappa: f32,
    /// SA-PPO: TPGD steps of the regulariser's inner max, in 1..=100 (refused with --resume).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100), conflicts_with = "resume")]
    pub smooth_steps: u32,
    /// Checkpoint period, threads, progress bar.
    #[command(flatten)]
    pub run: TrainerRunArgs,
}

impl From<DefendArgs> for learning::defend::command::DefendOptions {
    fn from(a: DefendArgs) -> Self {
        let out = a.out.unwrap_or_else(|| defend_out(&a.robot));
        Self {
            robots: crate::robots::robots_dir(),
            robot: a.robot,
            iterations: a.iterations,
            warmup: a.warmup,
            seed: a.seed,
            budget: a.budget.into(),
            victim_checkpoint: a.victim_checkpoint,
            mask: a.mask,
            resume: a.resume,
            out,
            eval_episodes: a.eval_episodes,
            eval_steps: a.eval_steps,
            envs: a.envs,
            steps: a.steps,
            method: a.method.into(),
            kappa: a.kappa,
            smooth_steps: a.smooth_steps,
            run: a.run.into(),
            command_line: String::new(),
        }
    }
}

/// `--method`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DefendMethodArg {
    /// STAR adversarial training (the paper's defense).
    Star,
    /// SA-PPO (Zhang et al. 2020).
    #[value(name = "sa-ppo")]
    SaPpo,
}

impl From<DefendMethodArg> for learning::defend::command::MethodArg {
    fn from(a: DefendMethodArg) -> Self {
        match a {
            DefendMethodArg::Star => Self::Star,
            DefendMethodArg::SaPpo => Self::SaPpo,
        }
    }
}

/// `options()`: each command's typed options, which the library runs, from its clap twin.
macro_rules! typed_options {
    ($($args:ty => $options:ty),* $(,)?) => {$(
        impl $args {
            /// The typed options the library runs.
            pub fn options(&self) -> $options {
                self.clone().into()
            }
        }
    )*};
}

typed_options!(
    TrainStarArgs => learning::star_train::command::TrainStarOptions,
    TrainAdversaryArgs => learning::adv_train::command::TrainAdversaryOptions,
    DefendArgs => learning::defend::command::DefendOptions,
);

fn parse_lr(s: &str) -> Result<f32, String> {
    crate::cli_args::parse_f32_in(s, &(f32::MIN_POSITIVE..=1.0))
}

fn parse_alpha(s: &str) -> Result<f32, String> {
    crate::cli_args::parse_f32_in(s, &(0.0..=1.0))
}

fn parse_fall_penalty(s: &str) -> Result<f32, String> {
    crate::cli_args::parse_f32_in(s, &(0.0..=1000.0))
}

fn parse_kappa(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(k) if k.is_finite() && k > 0.0 && k <= 100.0 => Ok(k),
        _ => Err(format!("'{s}': kappa must be a number in (0, 100]")),
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use clap::Parser;

    use crate::cli::{Cli, Command};
    use learning::adv_train::AdversaryKind;

    fn parse(args: &[&str]) -> Command {
        Cli::try_parse_from(std::iter::once("host-sim").chain(args.iter().copied()))
            .unwrap_or_else(|e| panic!("{e}"))
            .command
            .expect("a subcommand")
    }

    /// The binary, not the library, picks the default output folders, and they are the
    /// ones the flags' help names.
    #[test]
    fn the_default_output_folders_are_the_binarys() {
        let Command::Defend(d) = parse(&["defend", "--robot", "aliengo"]) else { panic!("not defend") };
        assert_eq!(d.options().out, PathBuf::from("target/defend-aliengo"));
        let Command::Defend(d) = parse(&["defend", "--robot", "aliengo", "--out", "x"]) else { panic!() };
        assert_eq!(d.options().out, PathBuf::from("x"));
        let Command::TrainAdversary(a) = parse(&["train-adversary", "--robot", "anymal", "--kind", "pa-ad"])
        else {
            panic!("not train-adversary")
        };
        assert_eq!(a.options().out_dir(AdversaryKind::PaAd), PathBuf::from("target/train-adversary/pa-ad"));
        let Command::TrainAdversary(a) = parse(&["train-adversary", "--robot", "anymal", "--out", "y"])
        else {
            panic!()
        };
        assert_eq!(a.options().out_dir(AdversaryKind::Optimal), PathBuf::from("y"));
    }
}
