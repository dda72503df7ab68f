//! `host-sim star-study`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, PairedRunsArgs, ShardArgs};

twin! {
    /// The options of `host-sim star-study`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct StudyArgs => crate::star_study::StudyOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// More STAR mask images to compare with the shipped one (repeatable).
        #[arg(long = "mask")]
        pub masks: Vec<PathBuf>,
        /// Episodes, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
