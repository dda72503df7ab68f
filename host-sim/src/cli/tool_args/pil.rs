//! `host-sim pil`.

use std::path::PathBuf;

use super::McuArg;
use crate::cli_args::BudgetArgs;

twin! {
    /// The options of `host-sim pil`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PilArgs => crate::pil::PilOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// Policy: a victim weights image, an imported policy's shaped image (`host-sim
        /// import`), `nominal`, or (default) the robot's shipped robots/<robot>/victim.img.
        #[arg(long)]
        pub policy: Option<String>,
        /// The MCU class whose board runs the controller in QEMU; its part's SRAM sizes the
        /// policy buffer (a policy that does not fit is refused, naming a class that holds
        /// it).
        #[arg(long, value_enum, default_value_t = McuArg::M4f, conflicts_with = "native")]
        pub mcu: McuArg,
        /// Attack name (as `run`), `name-N` for N steps (pgd-20, N in 1..=100), a comma
        /// separated list of those, or `table` for the 18 rows of the attack tables, one after
        /// another.
        #[arg(long, default_value = "none")]
        pub attack: String,
        /// The attack budget and its unit (refused when every attack is `none`).
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Steps of an iterative attack named without `-N`, in 1..=100 (default 10; refused when
        /// no attack uses it).
        #[arg(long, value_parser = crate::cli_args::attack_steps())]
        pub steps: Option<u32>,
        /// STAR mask image (default: robots/<robot>/mask.img when it exists; refused when no
        /// attack is `star`).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// Episodes per attack, in 1..=100000.
        #[arg(long, default_value_t = 1, value_parser = crate::cli_args::episodes())]
        pub episodes: u32,
        /// Run seed (as `run`); any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Control steps (10 ms) per episode, in 1..=360000.
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
        /// Timing-aware mode: targets latch after each tick's modelled latency; overruns are
        /// deadline misses.
        #[arg(long)]
        pub timing: bool,
        /// The board's `pil` ELF to run (default: build it, or use the last build).
        #[arg(long)]
        pub elf: Option<PathBuf>,
        /// Run the controller on this machine (`host-sim serve` as a child process) instead of
        /// in QEMU: the same link, controller and episodes, without instruction counts
        /// (refused with --timing and --elf).
        #[arg(long)]
        pub native: bool,
        /// With --native: the host-sim program whose `serve` runs the controller (default:
        /// this one).
        #[arg(long, requires = "native")]
        pub server: Option<PathBuf>,
        /// Reply timeout of the link (ms), in 1..=600000: longer is a stall.
        #[arg(long, default_value_t = 5000, value_parser = crate::cli_args::ranged(crate::cli_args::TIMEOUT_MS))]
        pub timeout_ms: u64,
        /// Write the report (JSON) here (not an input).
        #[arg(long)]
        pub json: Option<PathBuf>,
    }
}
