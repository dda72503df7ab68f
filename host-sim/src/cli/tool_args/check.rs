//! `host-sim check`.

use std::path::PathBuf;

use crate::cli_args::ShardArgs;

twin! {
    /// The options of `host-sim check`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CheckArgs => crate::check::CheckOptions {
        /// The gate's spec (TOML; the format is in host-sim/lab/src/check/spec.rs, examples in checks/).
        pub spec: PathBuf,
        /// Write a JUnit XML report here (GitLab, Jenkins and GitHub test reporters read it).
        #[arg(long)]
        pub junit: Option<PathBuf>,
        /// Write the report as JSON here (also a `--compare` baseline).
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// Write a markdown summary here, fit for a pull-request comment.
        #[arg(long)]
        pub markdown: Option<PathBuf>,
        /// Record this run's digests and measured values as the spec's golden file.
        #[arg(long)]
        pub update_golden: bool,
        /// Report the change of every measured value against an earlier `--json` report or
        /// golden file (regressions in bold).
        #[arg(long)]
        pub compare: Option<PathBuf>,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// No per-row progress lines on stderr.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the gate's tasks (episodes,
        /// timing checks, the parity check).
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
