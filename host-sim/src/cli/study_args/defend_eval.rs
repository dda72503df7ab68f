//! `host-sim defend-eval`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, PairedRunsArgs, ShardArgs};

twin! {
    /// The options of `host-sim defend-eval`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct DefendEvalArgs => crate::defend::eval::DefendEvalOptions {
        /// Robot: anymal or aliengo.
        #[arg(long)]
        pub robot: String,
        /// The original victim (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub original: Option<String>,
        /// The defended victim (default: robots/<robot>/defended.img).
        #[arg(long)]
        pub defended: Option<String>,
        /// STAR mask image (default: robots/<robot>/mask.img).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// Folder of the learned attacks retrained against the defended victim (`mask.img`,
        /// `critic.img`, `optimal.img`, `pa-ad.img`, each with its manifest naming that victim):
        /// the table's adaptive rows (default: `<defended stem>-adaptive/` beside the defended
        /// image; without it the learned rows are transfer attacks only, and the table says so).
        #[arg(long)]
        pub adaptive: Option<PathBuf>,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Episodes, control steps, seed and threads (both victims run the same paired rows).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// The defense learning curve to draw (default: robots/<robot>/training/defended_curve.csv,
        /// skipped if absent).
        #[arg(long)]
        pub curve: Option<PathBuf>,
        /// File stem of the outputs: STEM.json, STEM.md, STEM_boxplot.png, STEM_curve.png; a
        /// plain file name (no folder part), so they stay in the output folder.
        #[arg(long, default_value = "defense", value_parser = crate::paths::plain_file_name)]
        pub stem: String,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}
