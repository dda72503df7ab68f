//! `host-sim monitor`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, OutputArgs, PairedRunsArgs};

twin! {
    /// The options of `host-sim monitor`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct MonitorArgs => crate::monitor_study::MonitorOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// The attack budget and its unit (default: both units, the robot's eps in each).
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// The sensor-noise model of the noisy clean row: a TOML file with a [sensors] table
        /// (default: legged_gym's observation noise as Gaussian noise of the same spread).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Episodes, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
    }
}
