//! `host-sim eval`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, PairedRunsArgs, ShardArgs};

twin! {
    /// The options of `host-sim eval`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct EvalArgs => crate::eval::EvalOptions {
        /// Robot: anymal, aliengo, or all.
        #[arg(long, default_value = "all")]
        pub robot: String,
        /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// STAR mask image (default: robots/<robot>/mask.img; STAR is skipped with a note if
        /// that does not exist).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Episodes, their length, seed and threads.
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table. Every row
        /// reads the same noise draw (rows stay paired).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Also write every robot's report here as one JSON document `{"robots": [...]}`.
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// Output folder for attacks.md/.csv/.json (default: results/<robot>/ for the shipped
        /// victim, NAME-results/<robot>/ beside a --victim image NAME.img; with --robot all,
        /// DIR/<robot>/). Wall times go to the terminal and the ignored attacks_*.timing.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// Run every row with the firmware's sensor-consistency monitor acting, at robot.toml's
        /// `[monitor]` tolerances: `flag`, `substitute` or `safe-mode`. The tables go to
        /// attacks_<unit>_monitor-<action>.* beside the plain ones (alarm rates: `host-sim monitor`).
        #[arg(long, value_parser = crate::cli_args::parse_monitor_action)]
        pub monitor: Option<firmware::monitor::MonitorAction>,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
