//! `host-sim motion`.

use std::path::PathBuf;

use crate::cli_args::BudgetArgs;

twin! {
    /// The options of `host-sim motion`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct MotionArgs => crate::analysis::motion::MotionOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Seconds to show, in [0.1, 60] (a frame every 0.1 s).
        #[arg(long, default_value_t = 2.0, value_parser = crate::cli_args::parse_motion_seconds)]
        pub seconds: f32,
        /// Which seeded episode start (as in `host-sim eval`); any u64.
        #[arg(long, default_value_t = 0)]
        pub episode: u64,
        /// Run seed, as `host-sim eval`; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Instead of `--episode` (not both): the first of episodes 0..N, N in 1..=1000, in
        /// which STAR makes the robot fall within the window (episode 0 if none does; the
        /// caption says so).
        #[arg(long, conflicts_with = "episode", value_parser = crate::cli_args::ranged(crate::cli_args::FIND_FALL))]
        pub find_fall: Option<u64>,
        /// Output file name in the output folder (and the JSON's, with .json): a plain NAME.png,
        /// no folder part.
        #[arg(long, default_value = "motion.png", value_parser = crate::paths::png_file_name)]
        pub file: String,
        /// Output folder (default: results/<robot>/): motion.png, motion.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
    }
}
