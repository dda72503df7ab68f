//! `host-sim reproduce`.

use std::path::PathBuf;

twin! {
    /// The options of `host-sim reproduce`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct ReproduceArgs => crate::reproduce::ReproduceOptions {
        /// Output folder (default: results/ of the workspace).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Robot: anymal, aliengo, or all.
        #[arg(long, default_value = "all")]
        pub robot: String,
        /// Retrain victims, masks and defended victims from scratch first (the manifests'
        /// seeds and iteration counts; hours).
        #[arg(long)]
        pub retrain: bool,
        /// A plumbing check, not a reproduction: 1 training iteration on 4 environments x 50
        /// steps, 1 evaluation episode of 20 control steps.
        #[arg(long, hide = true)]
        pub smoke: bool,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Budget unit of the figures and the STAR study: raw or normalised (default: each
        /// robot's attack.eps_unit). The attack tables come in both units, the defense in the
        /// unit it was trained in.
        #[arg(long, value_parser = crate::cli_args::parse_budget_unit)]
        pub eps_unit: Option<firmware::attack::BudgetUnit>,
        ; command_line: String::new()
    }
}
