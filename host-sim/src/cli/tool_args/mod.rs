//! The other lab commands' command lines: a clap twin of each lab options struct (same
//! flags, defaults, bounds and help), written with [`twin!`](crate::cli_args) and converted
//! into it with `From` / `options()`, so that the lab knows no command line: `run`, `pil`,
//! `check`, `reproduce`, `import`, `export-policy`, `act`, `plan`, and `wcet`'s `--mcu`.

mod act;
mod check;
mod import;
mod pil;
mod plan;
mod reproduce;
mod run;
mod wcet;

pub use act::ActArgs;
pub use check::CheckArgs;
pub use import::{ExportArgs, ImportArgs, OnnxArgs};
pub use pil::PilArgs;
pub use plan::PlanArgs;
pub use reproduce::ReproduceArgs;
pub use run::RunArgs;
pub use wcet::McuArg;
