//! The lab: everything that runs episodes to measure and report (evaluation, studies,
//! analysis, check, import, PIL, MCU, reproduce, shards). Each command runs from a plain,
//! typed options struct; the command line that fills them in is `host-sim`'s, a crate above
//! this one (this crate has no clap). The layers below are crates of their own under
//! host-sim/: [`plant`], [`report`] (figures, statistics) and [`learning`] (the trainers);
//! their modules are re-exported here under their old paths.

pub use learning::{adv_train, ppo, star_train};
pub use plant::{
    attack_nets, batch, bounds, budget, env, episode, image_io, json_f64, machine, obs_labels, out_lock,
    params, provenance, robot_config, robots, sim, tasks, timing, toml_file, trace_csv, victim, workspace,
};

pub mod act;
pub mod analysis;
pub mod certify;
pub mod check;
pub mod defend;
pub mod demo;
pub mod eval;
pub mod import;
pub mod mcu;
pub mod monitor_study;
pub mod options;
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
