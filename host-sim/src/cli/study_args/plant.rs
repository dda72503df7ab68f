//! `host-sim plant`.

use crate::cli_args::{OutputArgs, PairedRunsArgs};
use crate::sim::actuator::ActuatorModel;

twin! {
    /// The options of `host-sim plant`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PlantArgs => crate::analysis::plant::PlantOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub policy: Option<String>,
        /// Motor model instead of robot.toml's: ideal or dc-motor (the latter needs the
        /// file's [actuator.dc_motor] table).
        #[arg(long, value_parser = crate::cli_args::parse_actuator)]
        pub actuator: Option<ActuatorModel>,
        /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table.
        #[arg(long)]
        pub sensors: Option<std::path::PathBuf>,
        /// Episodes per variation, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
    }
}
