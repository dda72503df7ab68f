//! `host-sim plan`.

use std::path::PathBuf;

twin! {
    /// `host-sim plan` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct PlanArgs => crate::shard::plan::PlanOptions {
        /// Shards to split the command into.
        #[arg(long, required_unless_present = "resume")]
        pub shards: Option<u32>,
        /// Folder for the scripts, `partials/` and `logs/`.
        #[arg(long, required_unless_present = "resume")]
        pub dir: Option<PathBuf>,
        /// Write a Slurm job array and its merge job.
        #[arg(long)]
        pub slurm: bool,
        /// Write a Kubernetes Indexed Job and a Dockerfile.
        #[arg(long)]
        pub k8s: bool,
        /// Write a script that runs the shards on this machine (the fallback without a cluster).
        #[arg(long)]
        pub local: bool,
        /// Worker threads per shard (Slurm `--cpus-per-task`, the pods' CPU request), in
        /// 1..=256 as `--threads` of the sharded command.
        #[arg(long, default_value_t = 1, value_parser = crate::cli_args::threads())]
        pub threads: usize,
        /// Shards running at once (`--local` processes, the Job's `parallelism`), in 1..=100000.
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=i64::from(crate::shard::MAX_SHARDS)))]
        pub jobs: u32,
        /// The host-sim binary the scripts run (default: this one).
        #[arg(long)]
        pub host_sim: Option<PathBuf>,
        /// List the missing shards of the plan in DIR and write scripts that rerun only them.
        #[arg(long, conflicts_with_all = ["shards", "dir"])]
        pub resume: Option<PathBuf>,
        /// Submit to Slurm at once (`submit.sh`; with --resume, `submit.sh resume.sbatch`).
        #[arg(long)]
        pub submit: bool,
        /// The command to shard and its arguments: `eval ...` or `run ...`.
        #[arg(last = true)]
        pub command: Vec<String>,
    }
}
