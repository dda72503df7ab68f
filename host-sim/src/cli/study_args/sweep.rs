//! `host-sim sweep`.

use firmware::attack::BudgetUnit;

use crate::cli_args::{OutputArgs, PairedRunsArgs, ShardArgs};

twin! {
    /// The options of `host-sim sweep`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct SweepArgs => crate::analysis::sweep::SweepOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Budgets in --eps-unit, comma separated, each in (0, 100], at most 64 (default: the
        /// robot's attack.eps times 0.25, 0.5, 1, 2 and 4).
        #[arg(long, value_delimiter = ',', value_parser = crate::analysis::sweep::parse_sweep_eps)]
        pub eps: Vec<f32>,
        /// Unit of --eps: raw or normalised (default: robot.toml's attack.eps_unit).
        #[arg(long, value_parser = crate::cli_args::parse_budget_unit)]
        pub eps_unit: Option<BudgetUnit>,
        /// Episodes per point, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
