//! `host-sim plateau`.

twin! {
    /// The options of `host-sim plateau`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PlateauArgs => crate::stats::plateau::PlateauOptions {
        /// A trainer's learning-curve CSV (`curve.csv`, `robots/<robot>/training/*_curve.csv`).
        pub curve: std::path::PathBuf,
        /// `COLUMN=PCT` or `COLUMN=PCT@SCALE`: the largest change allowed in that column, % of the
        /// window's mean magnitude or of SCALE (repeatable; default `victim_reward=1` or
        /// `mean_reward=1`, and `mask_entropy_nats=3@23.57` (its range) or `mean_std=3`).
        #[arg(long = "limit", value_parser = crate::stats::plateau::parse_limit)]
        pub limits: Vec<crate::stats::plateau::Limit>,
        /// The part of the run judged, from its end, in (0, 1].
        #[arg(long, default_value_t = 0.2, value_parser = crate::stats::plateau::parse_fraction)]
        pub last: f64,
    }
}
