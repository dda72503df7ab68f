//! `host-sim compare-curves`.

twin! {
    /// The options of `host-sim compare-curves`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CompareCurvesArgs => crate::plot::compare::CompareCurvesOptions {
        /// The runs: `LABEL=PATH` of each train-star curve CSV.
        #[arg(required = true, value_parser = crate::plot::compare::parse_run)]
        pub runs: Vec<(String, std::path::PathBuf)>,
        /// The figure to write (PNG).
        #[arg(long)]
        pub out: std::path::PathBuf,
        /// The figure's title.
        #[arg(long, default_value = "STAR mask training")]
        pub title: String,
        /// Moving-average window, in iterations (1..=1000).
        #[arg(long, default_value_t = 10, value_parser = crate::cli_args::ranged_usize(1..=1000))]
        pub smooth: usize,
    }
}
