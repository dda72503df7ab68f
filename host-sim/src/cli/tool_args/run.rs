//! `host-sim run`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, ShardArgs};

twin! {
    /// The options of `host-sim run`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct RunArgs => crate::run_cmd::RunOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// Victim: a weights image file, or `nominal` (a zero network: holds the standing pose).
        #[arg(long, default_value = "nominal")]
        pub policy: String,
        /// Attack name (none, random, fgsm, rfgsm-single, pgd, tpgd, eot-pgd, rfgsm, mi-fgsm,
        /// ni-fgsm, di2-fgsm, star).
        #[arg(long, default_value = "none", value_parser = crate::run_cmd::attack_name)]
        pub attack: String,
        /// The attack budget and its unit (refused with --attack none, which perturbs nothing).
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Steps of an iterative attack, in 1..=100 (default 10; refused with a single-step
        /// attack).
        #[arg(long, value_parser = crate::cli_args::attack_steps())]
        pub steps: Option<u32>,
        /// STAR mask network image (required by --attack star, refused with any other).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// Motor model instead of robot.toml's: ideal (the plant before issue 14, bit for bit)
        /// or dc-motor (needs the file's [actuator.dc_motor] table).
        #[arg(long, value_parser = crate::cli_args::parse_actuator)]
        pub actuator: Option<crate::sim::actuator::ActuatorModel>,
        /// Sensor model instead of robot.toml's ideal one: a TOML file with a [sensors] table
        /// (seeded noise per sensor group, latency in control ticks; see robot.toml).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Episodes to run, in 1..=100000.
        #[arg(long, default_value_t = 10, value_parser = crate::cli_args::episodes())]
        pub episodes: u32,
        /// Run seed (episode starts and attack randomness derive from it); any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Control steps (10 ms) per episode, in 1..=360000 (one hour).
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Write the per-step trace (CSV) here (not an input, not the --json file).
        #[arg(long)]
        pub trace: Option<PathBuf>,
        /// Write the report (JSON) here (not an input, not the --trace file).
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
