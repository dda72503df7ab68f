//! Host side of the simulator: everything that needs `std`. The plant layer is its own crate
//! ([`plant`], host-sim/plant); its modules are re-exported here under their old paths.

pub use plant::{
    attack_nets, batch, bounds, budget, env, episode, image_io, json_f64, machine, obs_labels, out_lock,
    params, provenance, robot_config, robots, sim, tasks, timing, trace_csv, victim, workspace,
};

pub mod act;
pub mod adv_train;
pub mod analysis;
pub mod check;
pub mod cli;
pub mod cli_args;
pub mod defend;
pub mod demo;
pub mod eval;
pub mod import;
pub mod mcu;
pub mod paths;
pub mod pil;
pub mod plot;
pub mod ppo;
pub mod reproduce;
pub mod run_cmd;
pub mod shard;
pub mod star_study;
pub mod star_train;
pub mod stats;
pub mod wcet;
