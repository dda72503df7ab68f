//! The plant: one robot and the episode loop around the firmware controller, and the artifacts
//! an episode loads. `robot_config` (robot.toml), `robots`, `sim` (URDF reader, rigid-body
//! model, motor model, the rapier world), `env` (the control-step environment, sensors,
//! starts, reward, the controller backend), `episode` and `batch` (one episode; parallel
//! batches, equal for any thread count), `victim` (the one loader that checks kind, robot and
//! shape), `image_io` (aligned reads, atomic writes), `attack_nets` and `provenance` (the
//! attack networks and the manifests beside them), `bounds` (the numeric bounds of every
//! option), `named` (firmware enums stored by name) and `tasks` (which tasks a shard owns). It depends on the firmware only: no
//! command line, no trainer, no report. Physics contract: host-sim/PHYSICS.md.
pub mod attack_nets;
pub mod batch;
pub mod bounds;
pub mod budget;
pub mod env;
pub mod episode;
pub mod image_io;
pub mod json_f64;
pub mod machine;
pub mod named;
pub mod obs_labels;
pub mod out_lock;
pub mod params;
pub mod provenance;
pub mod robot_config;
pub mod robots;
pub mod sim;
pub mod tasks;
pub mod timing;
pub mod toml_file;
pub mod trace_csv;
pub mod victim;
pub mod workspace;
