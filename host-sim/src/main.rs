//! `host-sim`: the command-line front end.

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "host-sim",
    version,
    about = "STAR firmware simulator: quadrupeds under adversarial sensor perturbations"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Show what the firmware does on a demo input (the default).
    Demo {
        /// Seed of the random victim and input.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Control ticks (10 ms each) to run.
        #[arg(long, default_value_t = 2)]
        ticks: u32,
    },
    /// Run evaluation episodes of a victim on a robot, optionally under attack.
    Run(Box<host_sim::run_cmd::RunOptions>),
    /// Train a victim policy with PPO (raisimGymTorch rsg_anymal settings).
    TrainVictim(Box<host_sim::ppo::cli::TrainVictimOptions>),
    /// Train STAR's mask network against a frozen victim (the paper's Algorithm 1).
    TrainStar(Box<host_sim::star_train::cli::TrainStarOptions>),
    /// Adversarial training of the shipped victim under STAR (the paper's defense).
    Defend(Box<host_sim::defend::cli::DefendOptions>),
    /// Original vs defended victim under every attack of the table (box plots, JSON, markdown).
    DefendEval(Box<host_sim::defend::eval::DefendEvalOptions>),
    /// The attack comparison tables (the STAR paper's Tables II and III).
    Eval(Box<host_sim::eval::EvalOptions>),
    /// Why STAR is weaker here: budget-matched FGSM, constant masks and trained masks, paired.
    StarStudy(Box<host_sim::star_study::StudyOptions>),
    /// Processor-in-the-loop: episodes with the firmware image running in QEMU.
    Pil(Box<host_sim::pil::PilOptions>),
    /// Perturbation size per observation dimension over time, STAR beside DI2-FGSM (PNG + JSON).
    Heatmap(Box<host_sim::analysis::heatmap::HeatmapOptions>),
    /// Side views of the robot every 0.1 s, no attack vs STAR (PNG + JSON).
    Motion(Box<host_sim::analysis::motion::MotionOptions>),
    /// Reward, velocity and falls against eps for STAR, DI2-FGSM and EOT-PGD (PNG + JSON).
    Sweep(Box<host_sim::analysis::sweep::SweepOptions>),
    /// Regenerate every table and figure of the paper reproduction into results/, with an index.
    Reproduce(Box<host_sim::reproduce::ReproduceOptions>),
    /// Build the firmware for the Cortex-M4F, run it in QEMU and report per-tick cost.
    Wcet {
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<std::path::PathBuf>,
    },
}

/// Warnings, except the controller's one line per safe-mode entry: batch runs count those
/// (eval notes, `run`'s summary) instead of printing hundreds; `RUST_LOG=warn` shows them.
const DEFAULT_LOG: &str = "warn,firmware::controller=error";

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(DEFAULT_LOG)).init();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Demo { seed: 1, ticks: 2 }) {
        Command::Demo { seed, ticks } => host_sim::demo::run(seed, ticks).map(|r| print!("{r}")),
        Command::Run(opts) => host_sim::run_cmd::run(&opts).map(|r| print!("{}", r.text())),
        Command::Eval(opts) => host_sim::eval::run(&opts).map(|reports| {
            reports.iter().for_each(|r| println!("{}", host_sim::eval::table::terminal(r)));
        }),
        Command::TrainVictim(opts) => host_sim::ppo::cli::run(&opts).map(|r| print!("{r}")),
        Command::TrainStar(opts) => host_sim::star_train::cli::run(&opts).map(|r| print!("{r}")),
        Command::Defend(opts) => host_sim::defend::cli::run(&opts).map(|r| print!("{r}")),
        Command::DefendEval(opts) => host_sim::defend::eval::run(&opts).map(|r| print!("{}", r.markdown())),
        Command::StarStudy(opts) => {
            host_sim::star_study::run(&opts).map(|s| print!("{}", host_sim::star_study::markdown(&s)))
        }
        Command::Pil(opts) => host_sim::pil::run(&opts).map(|r| print!("{}", r.text())),
        Command::Heatmap(opts) => {
            host_sim::analysis::heatmap::run(&opts).map(|_| println!("wrote heatmap.png, heatmap.json"))
        }
        Command::Motion(opts) => {
            host_sim::analysis::motion::run(&opts).map(|_| println!("wrote motion.png, motion.json"))
        }
        Command::Sweep(opts) => {
            host_sim::analysis::sweep::run(&opts).map(|_| println!("wrote sweep.png, sweep.json, sweep.md"))
        }
        Command::Reproduce(opts) => host_sim::reproduce::run(&opts).map(|index| print!("{index}")),
        Command::Wcet { json } => {
            host_sim::wcet::run(json.as_deref()).map(|r| print!("{}", host_sim::wcet::table(&r)))
        }
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
