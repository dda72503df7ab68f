//! `host-sim report`'s command line: the clap twin of [`ReportOptions`] (the lab takes the
//! typed options and knows no command line), written with [`twin!`](crate::cli_args).

use std::path::PathBuf;

use crate::report_page::ReportOptions;

twin! {
    /// The options of `host-sim report`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct ReportArgs => ReportOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The policy: a victim or imported image, or `nominal` (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// The folder the other commands wrote this policy's results into (default: results/<robot>/
        /// for the shipped victim, NAME-results/<robot>/ beside a --victim image NAME.img).
        #[arg(long)]
        pub results: Option<PathBuf>,
        /// Output folder of report.html (default: the results folder).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// MCU timing report, `host-sim wcet --json` (default: wcet.json in the results folder).
        #[arg(long)]
        pub wcet: Option<PathBuf>,
        /// Gate report, `host-sim check --json` (default: check.json in the results folder).
        #[arg(long)]
        pub check: Option<PathBuf>,
        /// Budget unit of the replay's attack and of the table it is picked from: raw or
        /// normalised (default: robot.toml's attack.eps_unit).
        #[arg(long, value_parser = crate::cli_args::parse_budget_unit)]
        pub eps_unit: Option<firmware::attack::BudgetUnit>,
        /// Which seeded episode start to replay (as in `host-sim eval`); any u64.
        #[arg(long, default_value_t = 0)]
        pub episode: u64,
        /// Run seed, as `host-sim eval`'s; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Control steps (10 ms) of the replayed episode, in 1..=360000.
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
    }
}
