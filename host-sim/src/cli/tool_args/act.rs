//! `host-sim act`.

use std::path::PathBuf;

twin! {
    /// `host-sim act` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ActArgs => crate::act::ActOptions {
        /// The policy image: a victim image or an imported one (`host-sim import`).
        pub image: PathBuf,
        /// The network inputs, one row per line, comma-separated, in layout order (see
        /// `host-sim/lab/src/act.rs`): an imported policy's layout values before its normaliser
        /// (legged_gym: 48), a victim image's 34-value observation.
        #[arg(long)]
        pub obs: PathBuf,
        /// Write the CSV here instead of printing it.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Also the joint targets, `offset + scale * action` (rad).
        #[arg(long)]
        pub targets: bool,
        /// Also the Jacobian of the actions with respect to the inputs (12 x width values per row).
        #[arg(long)]
        pub grad: bool,
    }
}
