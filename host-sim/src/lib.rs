//! `host-sim`: the command line over the lab. [`cli`] holds every subcommand (clap) and
//! `execute`; [`cli_args`] the option groups the commands' flags share and their value
//! parsers. The lab (crate `lab`, host-sim/lab) takes typed options and knows no command
//! line; it and the layers below it are re-exported here under their old paths
//! (`host_sim::eval`, `host_sim::batch`, ...).

pub use lab::*;

#[macro_use]
pub mod cli_args;
pub mod cli;
