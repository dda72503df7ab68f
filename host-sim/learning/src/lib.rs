//! The learning layer: the four on-policy trainers, each with its own rollout, checkpoint,
//! update and curve, run from a typed options struct (the `host-sim` binary turns its flags
//! into one). [`ppo`] (the victim), [`star_train`] (STAR's mask), [`adv_train`] (the optimal
//! and PA-AD heads), [`defend`] (STAR adversarial training and SA-PPO), and [`trainer_run`]
//! (checkpoint period, threads, progress: the loop they share). Exact resume and thread-count
//! independence are tested for each. It depends on the plant, the report crate (curves) and
//! the firmware: no command line, no evaluation tables.
pub mod adv_train;
pub mod defend;
pub mod onpolicy;
pub mod ppo;
pub mod star_train;
pub mod trainer_run;
