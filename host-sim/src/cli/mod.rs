//! The command line, the top of the host: [`Cli`] (every subcommand and its options, parsed
//! by clap) and [`execute`], which refuses flags that would do nothing and paths that would
//! overwrite an input ([`paths`], checked by [`crate::paths::Io`]) before it runs anything;
//! [`merge`] reads the partials' stored configs back with the checks of a command typed in; `plan`
//! parses the command it shards through the same parser.
//! `main.rs` only sets up logging, parses and prints.
//!
//! Nothing else in the crate imports this module (`tests/layers.rs` checks it): the lab
//! commands take their options and the paths they need, and know no `Cli`.
//!
//! Every numeric option has a range, enforced while parsing (see [`crate::cli_args`]); the
//! property test `tests/cli_props.rs` drives this parser with random arguments.

use clap::{Parser, Subcommand};

pub mod merge;
pub mod paths;
pub mod report_args;
pub mod study_args;
pub mod tool_args;
pub mod train_args;

use crate::cli_args::{ranged, DEMO_TICKS};
use crate::paths::{Io, PathClash};
use paths::CommandPaths;

/// `host-sim`'s command line.
#[derive(Debug, Parser)]
#[command(
    name = "host-sim",
    version,
    about = "STAR firmware simulator: quadrupeds under adversarial sensor perturbations"
)]
pub struct Cli {
    /// The subcommand (default: the demo).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Show what the firmware does on a demo input (the default).
    Demo {
        /// Seed of the random victim and input; any u64.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Control ticks (10 ms each) to run, in 1..=1000.
        #[arg(long, default_value_t = 2, value_parser = ranged(DEMO_TICKS))]
        ticks: u32,
    },
    /// Run evaluation episodes of a victim on a robot, optionally under attack.
    Run(Box<tool_args::RunArgs>),
    /// Train a victim policy with PPO (raisimGymTorch rsg_anymal settings).
    TrainVictim(Box<train_args::TrainVictimArgs>),
    /// Write a victim's critic (its PPO value network) as a weights image for the critic attack.
    ExportCritic(Box<train_args::ExportCriticArgs>),
    /// Train STAR's mask network against a frozen victim (the paper's Algorithm 1).
    TrainStar(Box<train_args::TrainStarArgs>),
    /// What the STAR mask trainer's policy gradient sees, per mask dimension, under several
    /// advantage estimators on the same rollouts (markdown).
    StarDiagnose(Box<train_args::StarDiagnoseArgs>),
    /// Several train-star learning curves on shared axes (a sensitivity study's runs), PNG.
    CompareCurves(Box<study_args::CompareCurvesArgs>),
    /// Whether a trainer's learning curve has flattened: each column's least-squares change
    /// over the last part of the run against a limit.
    Plateau(Box<study_args::PlateauArgs>),
    /// Train a learned attack beyond the paper against a frozen victim: ATLA's optimal
    /// attack or PA-AD's director.
    TrainAdversary(Box<train_args::TrainAdversaryArgs>),
    /// Adversarial training of the shipped victim under STAR (the paper's defense).
    Defend(Box<train_args::DefendArgs>),
    /// Original vs defended victim under every attack of the table (box plots, JSON, markdown).
    DefendEval(Box<study_args::DefendEvalArgs>),
    /// The attack comparison tables (the STAR paper's Tables II and III).
    Eval(Box<study_args::EvalArgs>),
    /// STAR's learned mask against its own policy class: budget-matched FGSM, constant,
    /// thresholded and trained masks, paired.
    StarStudy(Box<study_args::StudyArgs>),
    /// Processor-in-the-loop: episodes with the firmware image running in QEMU.
    Pil(Box<tool_args::PilArgs>),
    /// The firmware's controller behind the PIL link (firmware/LINK.md) on stdin and
    /// stdout, for a plant in another simulator (benches/peer/firmware_link.py); ends when
    /// stdin closes.
    Serve,
    /// Perturbation size per observation dimension over time, STAR beside DI2-FGSM (PNG + JSON).
    Heatmap(Box<study_args::HeatmapArgs>),
    /// Side views of the robot every 0.1 s, no attack vs STAR (PNG + JSON).
    Motion(Box<study_args::MotionArgs>),
    /// Reward, velocity and falls against eps for STAR, DI2-FGSM and EOT-PGD (PNG + JSON).
    Sweep(Box<study_args::SweepArgs>),
    /// Joint speeds against the motor limits, power, torque cost, and the victim under +-20%
    /// ground friction and trunk mass (markdown + JSON).
    Plant(Box<study_args::PlantArgs>),
    /// Certified action bounds along clean episodes: IBP's and CROWN's bound on the largest
    /// action deviation at the robot's budget beside what PGD-20 reaches, and the certified
    /// radius for a deviation delta (markdown + JSON + PNG; exit 1 if a bound is unsound).
    Certify(Box<study_args::CertifyArgs>),
    /// The firmware's sensor-consistency monitor against the attacks: detection, false
    /// alarms (ideal and noisy sensors), reward with the monitor acting, and attacks that
    /// know it (results/<robot>/monitor.{md,json}).
    Monitor(Box<study_args::MonitorArgs>),
    /// One self-contained HTML page for a policy: a 3D replay of an episode, clean and under
    /// the strongest attack, beside the attack tables, STAR study, figures, MCU timing and
    /// check verdict found in its results folder.
    Report(Box<report_args::ReportArgs>),
    /// A robustness and timing gate for CI: the assertions of a spec file (exit 0 pass, 1
    /// fail, 2 bad spec or input), with JUnit, JSON and markdown reports.
    Check(Box<tool_args::CheckArgs>),
    /// Regenerate every table and figure of the paper reproduction into results/, with an index.
    Reproduce(Box<tool_args::ReproduceArgs>),
    /// Import a policy trained elsewhere: `.safetensors` + a TOML spec, or an ONNX actor
    /// (`--onnx`), to a checked weights image and its manifest.
    Import(Box<tool_args::ImportArgs>),
    /// Export a weights image to `.safetensors` + an import spec (`import` gives it back).
    ExportPolicy(Box<tool_args::ExportArgs>),
    /// A policy image's actions (and joint targets, Jacobian) on network inputs from a CSV,
    /// to compare with the training framework's forward pass.
    Act(Box<tool_args::ActArgs>),
    /// Scripts that run a command's shards on Slurm, Kubernetes or this machine, and merge
    /// them (`--resume DIR`: only the missing shards).
    Plan(Box<tool_args::PlanArgs>),
    /// Check a sharded run's partial results and write the unsharded command's reports.
    Merge(Box<merge::MergeOptions>),
    /// Build the firmware for a Cortex-M class (`--mcu`, default the M4F), run it in QEMU and
    /// report per-tick cost.
    Wcet {
        /// Also write the report as JSON here (not one of the board images it writes).
        #[arg(long)]
        json: Option<std::path::PathBuf>,
        /// A policy image to time: a victim image (format 1) replaces the stand-in victim
        /// in every row; an imported shaped image (format 2) adds the `imported` rows.
        #[arg(long)]
        policy: Option<std::path::PathBuf>,
        /// The MCU class: m4f (Cortex-M4F, QEMU mps2-an386), m7 (mps2-an500), m33
        /// (mps2-an505) or m55 (mps3-an547), each timed for a representative part.
        #[arg(long, value_enum, default_value = "m4f")]
        mcu: tool_args::McuArg,
    },
}

/// What runs when no subcommand is given.
pub const DEFAULT_COMMAND: Command = Command::Demo { seed: 1, ticks: 2 };

impl Command {
    /// Refuses flags that would do nothing in this context (a budget with attack `none`,
    /// `--steps` with a single-step attack, `--mask` with an attack other than STAR, a
    /// budget with `--resume`, whose checkpoint has its own), with the reason. Reads no
    /// file. (The trainers' other settings conflict with `--resume` in clap already.)
    pub fn check_flags(&self) -> anyhow::Result<()> {
        let resumed_budget = |resume: bool, budget: &crate::cli_args::BudgetArgs| {
            if resume && budget.given() {
                anyhow::bail!("--eps / --eps-unit with --resume or --adapt-from: the run keeps its checkpoint's budget, so they would be ignored");
            }
            Ok(())
        };
        match self {
            Command::Run(o) => o.options().check_flags(),
            Command::Pil(o) => o.options().check_flags(),
            Command::TrainStar(o) => resumed_budget(o.setup.from_checkpoint(), &o.setup.budget),
            Command::TrainAdversary(o) => resumed_budget(o.setup.from_checkpoint(), &o.setup.budget),
            Command::Defend(o) => resumed_budget(o.resume.is_some(), &o.budget),
            _ => Ok(()),
        }
    }

    /// Every file and folder this command would read and write.
    pub fn paths(&self) -> Io {
        match self {
            Command::Demo { .. } => Io::new(),
            Command::Run(o) => o.options().paths(),
            Command::TrainVictim(o) => o.options().paths(),
            Command::TrainStar(o) => o.options().paths(),
            Command::StarDiagnose(o) => o.options().paths(),
            Command::CompareCurves(o) => o.options().paths(),
            Command::Plateau(o) => o.options().paths(),
            Command::TrainAdversary(o) => o.options().paths(),
            Command::ExportCritic(o) => o.options().paths(),
            Command::Defend(o) => o.options().paths(),
            Command::DefendEval(o) => o.options().paths(),
            Command::Eval(o) => o.options().paths(),
            Command::StarStudy(o) => o.options().paths(),
            Command::Pil(o) => o.options().paths(),
            Command::Heatmap(o) => o.options().paths(),
            Command::Motion(o) => o.options().paths(),
            Command::Sweep(o) => o.options().paths(),
            Command::Plant(o) => o.options().paths(),
            Command::Certify(o) => o.options().paths(),
            Command::Monitor(o) => o.options().paths(),
            Command::Reproduce(o) => o.options().paths(),
            Command::Report(o) => o.options().paths(),
            Command::Check(o) => o.options().paths(),
            Command::Import(o) => o.options().paths(),
            Command::Plan(_) | Command::Merge(_) | Command::Serve => Io::new(),
            Command::ExportPolicy(o) => o.options().paths(),
            Command::Act(o) => o.options().paths(),
            Command::Wcet { json, policy, .. } => paths::wcet_paths(json.as_deref(), policy.as_deref()),
        }
    }

    /// [`Command::check_flags`], then [`Io::check`] of [`Command::paths`]: what
    /// [`execute`] does before running anything.
    pub fn check(&self) -> anyhow::Result<()> {
        self.check_flags()?;
        self.paths().check().map_err(|PathClash(m)| anyhow::anyhow!(m))
    }
}

/// What the `host-sim` binary prints for an error (after `error: `): the message and its
/// causes, as anyhow's `{:#}` joins them, but a cause whose text the message so far already
/// ends with is not repeated. Error types that show their cause in their own message and
/// also return it as `source()` (`"{file}: cannot read: {source}"`) would otherwise print
/// it twice (issue 32's campaign, defect K).
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.ends_with(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

/// Checks `command` ([`Command::check`]) and runs it; returns what it prints.
/// `command_line` is what the trainers' manifests (and `reproduce --retrain`'s) record as
/// their `command`: the `host-sim` binary passes its argv joined by spaces. Nothing below
/// this reads argv.
pub fn execute(command: Command, command_line: &str) -> anyhow::Result<String> {
    command.check()?;
    let command_line = command_line.to_string();
    Ok(match command {
        Command::Demo { seed, ticks } => crate::demo::run(seed, ticks)?,
        Command::Run(opts) if opts.sharding.shard.is_some() => crate::run_cmd::run_shard(&opts.options())?,
        Command::Run(opts) => crate::run_cmd::run(&opts.options())?.text(),
        Command::Eval(opts) => crate::eval::run(&opts.options())?
            .iter()
            .map(|r| format!("{}\n", crate::eval::table::terminal(r)))
            .collect(),
        Command::TrainVictim(opts) => crate::ppo::command::run(&crate::ppo::command::TrainVictimOptions {
            command_line,
            ..opts.options()
        })?,
        Command::TrainStar(opts) => {
            crate::star_train::command::run(&crate::star_train::command::TrainStarOptions {
                command_line,
                ..opts.options()
            })?
        }
        Command::StarDiagnose(opts) => crate::star_train::command::run_diagnose(&opts.options())?,
        Command::CompareCurves(opts) => crate::plot::compare::run(&opts.options())?,
        Command::Plateau(opts) => crate::stats::plateau::run(&opts.options())?,
        Command::TrainAdversary(opts) => {
            crate::adv_train::command::run(&crate::adv_train::command::TrainAdversaryOptions {
                command_line,
                ..opts.options()
            })?
        }
        Command::ExportCritic(opts) => {
            crate::ppo::export_critic::run(&crate::ppo::export_critic::ExportCriticOptions {
                command_line,
                ..opts.options()
            })?
        }
        Command::Defend(opts) => crate::defend::command::run(&crate::defend::command::DefendOptions {
            command_line,
            ..opts.options()
        })?,
        Command::DefendEval(opts) if opts.sharding.shard.is_some() => {
            crate::defend::eval::run_shard(&opts.options())?
        }
        Command::DefendEval(opts) => crate::defend::eval::run(&opts.options())?.markdown(),
        Command::StarStudy(opts) => match crate::star_study::run(&opts.options())? {
            Some(study) => crate::star_study::markdown(&study),
            None => String::new(),
        },
        Command::Pil(opts) => crate::pil::run(&opts.options())?.text(),
        Command::Serve => {
            // Nothing but frames on stdout: there is nothing to print.
            crate::pil::serve::run()?;
            String::new()
        }
        Command::Heatmap(opts) => {
            crate::analysis::heatmap::run(&opts.options())?;
            "wrote heatmap.png, heatmap.json\n".into()
        }
        Command::Motion(opts) => {
            let opts = opts.options();
            crate::analysis::motion::run(&opts)?;
            let [png, json] = opts.outputs();
            format!("wrote {png}, {json}\n")
        }
        Command::Sweep(opts) => {
            crate::analysis::sweep::run(&opts.options())?;
            "wrote sweep.png, sweep.json, sweep.md\n".into()
        }
        Command::Plant(opts) => crate::analysis::plant::run(&opts.options())?.markdown(),
        Command::Certify(opts) => crate::certify::run(&opts.options())?.markdown(),
        Command::Monitor(opts) => {
            crate::monitor_study::markdown(&crate::monitor_study::execute(&opts.options())?)
        }
        Command::Reproduce(opts) => {
            crate::reproduce::run(&crate::reproduce::ReproduceOptions { command_line, ..opts.options() })?
        }
        Command::Report(opts) => crate::report_page::run(&opts.options())?.text(),
        Command::Check(opts) => crate::check::execute(&opts.options())?,
        Command::Import(opts) => crate::import::run(&opts.options())?,
        Command::Plan(opts) => crate::shard::plan::run(&opts.options(), merge::check_planned)?,
        Command::Merge(opts) => merge::run(&opts)?,
        Command::ExportPolicy(opts) => crate::import::export::run(&opts.options())?,
        Command::Act(opts) => crate::act::run(&opts.options())?,
        Command::Wcet { json, policy, mcu } => {
            crate::wcet::table(&crate::wcet::run(json.as_deref(), policy.as_deref(), mcu.into())?)
        }
    })
}
