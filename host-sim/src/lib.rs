//! Host side of the simulator: the lab (evaluation, studies, analysis, check, import, PIL,
//! MCU, reproduce, shards) and the command line. The layers below are crates of their own
//! under host-sim/: [`plant`], [`report`] (figures, statistics) and [`learning`] (the
//! trainers); their modules are re-exported here under their old paths.

pub use learning::{adv_train, ppo, star_train};
pub use plant::{
    attack_nets, batch, bounds, budget, env, episode, image_io, json_f64, machine, obs_labels, out_lock,
    params, provenance, robot_config, robots, sim, tasks, timing, toml_file, trace_csv, victim, workspace,
};

pub mod act;
pub mod analysis;
pub mod certify;
pub mod check;
pub mod cli;
pub mod cli_args;
pub mod defend;
pub mod demo;
pub mod eval;
pub mod import;
pub mod mcu;
pub mod monitor_study;
pub mod paths;
pub mod pil;
pub mod plot;
pub mod report_page;
pub mod reproduce;
pub mod run_cmd;
pub mod shard;
pub mod star_study;
pub mod stats;
pub mod wcet;
