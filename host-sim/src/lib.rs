//! Host side of the simulator: everything that needs `std`.
pub mod batch;
pub mod demo;
pub mod env;
pub mod episode;
pub mod eval;
pub mod image_io;
pub mod params;
pub mod ppo;
pub mod robot_config;
pub mod robots;
pub mod run_cmd;
pub mod sim;
pub mod star_train;
pub mod stats;
pub mod trace_csv;
pub mod victim;
pub mod wcet;
