//! `host-sim certify`.

use std::path::PathBuf;

twin! {
    /// The options of `host-sim certify`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CertifyArgs => crate::certify::CertifyOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Policy image: a victim image or an imported one (`host-sim import`), or `nominal`
        /// (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub policy: Option<String>,
        /// Clean episodes, in 1..=100000.
        #[arg(long, default_value_t = 3, value_parser = crate::cli_args::episodes())]
        pub episodes: u32,
        /// Control steps (10 ms) per episode, in 1..=360000.
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
        /// Certify every k-th control step (steps 0, k, 2k, ...), in 1..=10000.
        #[arg(long, default_value_t = 4, value_parser = crate::cli_args::ranged(crate::certify::EVERY))]
        pub every: u32,
        /// The tighter method reported beside IBP: crown, crown-ibp, or ibp (IBP alone).
        #[arg(long, value_enum, default_value = "crown")]
        pub method: CertifyMethodArg,
        /// The action deviation of the certified radius (network output units), finite, > 0.
        #[arg(long, default_value_t = 0.1, value_parser = crate::certify::parse_delta)]
        pub delta: f32,
        /// PGD-20's random starts per state, in 1..=64.
        #[arg(long, default_value_t = 4, value_parser = crate::cli_args::ranged(crate::certify::RESTARTS))]
        pub restarts: u32,
        /// Seed of the episodes and of PGD's starts; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
    }
}

/// `certify --method`: the tighter method beside IBP ([`crate::certify::MethodArg`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CertifyMethodArg {
    /// IBP only.
    Ibp,
    /// CROWN-IBP: interval bounds for the hidden layers, the linear relaxation for the output.
    CrownIbp,
    /// CROWN: the backward linear relaxation for every layer after the first.
    Crown,
}

impl From<CertifyMethodArg> for crate::certify::MethodArg {
    fn from(a: CertifyMethodArg) -> Self {
        match a {
            CertifyMethodArg::Ibp => Self::Ibp,
            CertifyMethodArg::CrownIbp => Self::CrownIbp,
            CertifyMethodArg::Crown => Self::Crown,
        }
    }
}
