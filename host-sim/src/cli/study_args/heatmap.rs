//! `host-sim heatmap`.

use std::path::PathBuf;

use crate::cli_args::BudgetArgs;

twin! {
    /// The options of `host-sim heatmap`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct HeatmapArgs => crate::analysis::heatmap::HeatmapOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Control steps (10 ms) to show, in 1..=6000 (60 s).
        #[arg(long, default_value_t = 200, value_parser = crate::cli_args::ranged(crate::cli_args::HEATMAP_STEPS))]
        pub steps: u32,
        /// Which seeded episode start (as in `host-sim eval`); any u64.
        #[arg(long, default_value_t = 0)]
        pub episode: u64,
        /// Run seed, as `host-sim eval`; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img): heatmap.png, heatmap.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
    }
}
