//! The other lab commands' command lines: a clap twin of each lab options struct (same
//! flags, defaults, bounds and help), written with [`twin!`](crate::cli_args) and converted
//! into it with `From` / `options()`, so that the lab knows no command line: `run`, `pil`,
//! `check`, `reproduce`, `import`, `export-policy`, `act`, `plan`, and `wcet`'s `--mcu`.

use std::path::PathBuf;

use crate::cli_args::{BudgetArgs, ShardArgs};

twin! {
    /// The options of `host-sim run`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct RunArgs => crate::run_cmd::RunOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// Victim: a weights image file, or `nominal` (a zero network: holds the standing pose).
        #[arg(long, default_value = "nominal")]
        pub policy: String,
        /// Attack name (none, random, fgsm, rfgsm-single, pgd, tpgd, eot-pgd, rfgsm, mi-fgsm,
        /// ni-fgsm, di2-fgsm, star).
        #[arg(long, default_value = "none", value_parser = crate::run_cmd::attack_name)]
        pub attack: String,
        /// The attack budget and its unit (refused with --attack none, which perturbs nothing).
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Steps of an iterative attack, in 1..=100 (default 10; refused with a single-step
        /// attack).
        #[arg(long, value_parser = crate::cli_args::attack_steps())]
        pub steps: Option<u32>,
        /// STAR mask network image (required by --attack star, refused with any other).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// Motor model instead of robot.toml's: ideal (the plant before issue 14, bit for bit)
        /// or dc-motor (needs the file's [actuator.dc_motor] table).
        #[arg(long, value_parser = crate::cli_args::parse_actuator)]
        pub actuator: Option<crate::sim::actuator::ActuatorModel>,
        /// Sensor model instead of robot.toml's ideal one: a TOML file with a [sensors] table
        /// (seeded noise per sensor group, latency in control ticks; see robot.toml).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Episodes to run, in 1..=100000.
        #[arg(long, default_value_t = 10, value_parser = crate::cli_args::episodes())]
        pub episodes: u32,
        /// Run seed (episode starts and attack randomness derive from it); any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Control steps (10 ms) per episode, in 1..=360000 (one hour).
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Write the per-step trace (CSV) here (not an input, not the --json file).
        #[arg(long)]
        pub trace: Option<PathBuf>,
        /// Write the report (JSON) here (not an input, not the --trace file).
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim pil`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PilArgs => crate::pil::PilOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long)]
        pub robot: String,
        /// Victim: a weights image, `nominal`, or (default) the robot's shipped
        /// robots/<robot>/victim.img.
        #[arg(long)]
        pub policy: Option<String>,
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

twin! {
    /// The options of `host-sim check`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CheckArgs => crate::check::CheckOptions {
        /// The gate's spec (TOML; the format is in host-sim/lab/src/check/spec.rs, examples in checks/).
        pub spec: PathBuf,
        /// Write a JUnit XML report here (GitLab, Jenkins and GitHub test reporters read it).
        #[arg(long)]
        pub junit: Option<PathBuf>,
        /// Write the report as JSON here (also a `--compare` baseline).
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// Write a markdown summary here, fit for a pull-request comment.
        #[arg(long)]
        pub markdown: Option<PathBuf>,
        /// Record this run's digests and measured values as the spec's golden file.
        #[arg(long)]
        pub update_golden: bool,
        /// Report the change of every measured value against an earlier `--json` report or
        /// golden file (regressions in bold).
        #[arg(long)]
        pub compare: Option<PathBuf>,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// No per-row progress lines on stderr.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the gate's tasks (episodes,
        /// timing checks, the parity check).
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim reproduce`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct ReproduceArgs => crate::reproduce::ReproduceOptions {
        /// Output folder (default: results/ of the workspace).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Robot: anymal, aliengo, or all.
        #[arg(long, default_value = "all")]
        pub robot: String,
        /// Retrain victims, masks and defended victims from scratch first (the manifests'
        /// seeds and iteration counts; hours).
        #[arg(long)]
        pub retrain: bool,
        /// A plumbing check, not a reproduction: 1 training iteration on 4 environments x 50
        /// steps, 1 evaluation episode of 20 control steps.
        #[arg(long, hide = true)]
        pub smoke: bool,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Budget unit of the figures and the STAR study: raw or normalised (default: each
        /// robot's attack.eps_unit). The attack tables come in both units, the defense in the
        /// unit it was trained in.
        #[arg(long, value_parser = crate::cli_args::parse_budget_unit)]
        pub eps_unit: Option<firmware::attack::BudgetUnit>,
        ; command_line: String::new()
    }
}

twin! {
    /// `host-sim import` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ImportArgs => crate::import::ImportOptions {
        /// The import spec (TOML; see `host-sim/lab/src/import/spec.rs` and README "Bring your own
        /// policy"); with --onnx, optional, overriding the defaults.
        #[arg(required_unless_present = "onnx")]
        pub spec: Option<PathBuf>,
        /// Where to write the weights image; its manifest goes beside it (`NAME.manifest.json`).
        #[arg(long)]
        pub out: PathBuf,
        /// An ONNX actor instead of `.safetensors` (`--onnx FILE --robot R --layout legged-gym`).
        #[command(flatten)]
        pub onnx: OnnxArgs,
    }
}

twin! {
    /// `host-sim import`'s ONNX flags.
    #[derive(Clone, Debug, Default, PartialEq, clap::Args)]
    pub struct OnnxArgs => crate::import::onnx::OnnxOptions {
        /// An ONNX actor (Isaac Lab's `policy.onnx`) instead of a spec's `.safetensors`; the spec,
        /// if given, then overrides the defaults (see `host-sim/lab/src/import/onnx/mod.rs`).
        #[arg(long, value_name = "FILE")]
        pub onnx: Option<PathBuf>,
        /// With --onnx: the robot (a folder of `robots/`).
        #[arg(long, requires = "onnx")]
        pub robot: Option<String>,
        /// With --onnx: the observation layout preset, `legged-gym` or `victim`.
        #[arg(long, requires = "onnx")]
        pub layout: Option<String>,
        /// With --onnx: the policy's joint order, as the robot's joint names, comma-separated
        /// (Isaac Lab's ANYmal: LF_HAA,LH_HAA,RF_HAA,RH_HAA,LF_HFE,...); default the robot's order.
        #[arg(long, requires = "onnx", value_delimiter = ',', value_name = "NAMES")]
        pub joint_order: Option<Vec<String>>,
    }
}

twin! {
    /// `host-sim export-policy` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ExportArgs => crate::import::export::ExportOptions {
        /// A victim or shaped policy weights image.
        pub image: PathBuf,
        /// The folder to write `policy.safetensors` and `policy.import.toml` into.
        #[arg(long)]
        pub out: PathBuf,
    }
}

twin! {
    /// `host-sim act` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ActArgs => crate::act::ActOptions {
        /// The policy image: a victim image or an imported one (`host-sim import`).
        pub image: PathBuf,
        /// The network inputs, one row per line, comma-separated, in layout order (see
        /// `host-sim/lab/src/act.rs`): an imported policy's layout values before its normaliser
        /// (legged_gym: 48), a victim image's 34-value observation.
        #[arg(long)]
        pub obs: PathBuf,
        /// Write the CSV here instead of printing it.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Also the joint targets, `offset + scale * action` (rad).
        #[arg(long)]
        pub targets: bool,
        /// Also the Jacobian of the actions with respect to the inputs (12 x width values per row).
        #[arg(long)]
        pub grad: bool,
    }
}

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

/// `wcet --mcu`: the MCU class ([`crate::mcu::Mcu`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum McuArg {
    /// Cortex-M4F on `mps2-an386`, costed as an STM32F429 at 168 MHz (the default).
    M4f,
    /// Cortex-M7 on `mps2-an500`, costed as an STM32F767 at 216 MHz.
    M7,
    /// Cortex-M33 on `mps2-an505`, costed as an STM32U585 at 160 MHz.
    M33,
    /// Cortex-M55 on `mps3-an547` (scalar and auto-vectorised Helium code as LLVM emits it
    /// for the core), costed as an Alif Ensemble E7 high-performance core at 400 MHz.
    M55,
}

impl From<McuArg> for crate::mcu::Mcu {
    fn from(a: McuArg) -> Self {
        match a {
            McuArg::M4f => Self::M4f,
            McuArg::M7 => Self::M7,
            McuArg::M33 => Self::M33,
            McuArg::M55 => Self::M55,
        }
    }
}
