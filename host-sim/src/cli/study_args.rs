//! The measuring commands' command lines: a clap twin of each lab options struct (same
//! flags, defaults, bounds and help), written with [`twin!`](crate::cli_args) and converted
//! into it with `From` / `options()`, so that the lab knows no command line: `eval`,
//! `star-study`, `defend-eval`, `sweep`, `heatmap`, `motion`, `plant`, `certify`, `monitor`,
//! `compare-curves`, `plateau`.

use std::path::PathBuf;

use firmware::attack::BudgetUnit;

use crate::cli_args::{BudgetArgs, OutputArgs, PairedRunsArgs, ShardArgs};
use crate::sim::actuator::ActuatorModel;

twin! {
    /// The options of `host-sim eval`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct EvalArgs => crate::eval::EvalOptions {
        /// Robot: anymal, aliengo, or all.
        #[arg(long, default_value = "all")]
        pub robot: String,
        /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// STAR mask image (default: robots/<robot>/mask.img; STAR is skipped with a note if
        /// that does not exist).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Episodes, their length, seed and threads.
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table. Every row
        /// reads the same noise draw (rows stay paired).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Also write every robot's report here as one JSON document `{"robots": [...]}`.
        #[arg(long)]
        pub json: Option<PathBuf>,
        /// Output folder for attacks.md/.csv/.json (default: results/<robot>/ for the shipped
        /// victim, NAME-results/<robot>/ beside a --victim image NAME.img; with --robot all,
        /// DIR/<robot>/). Wall times go to the terminal and the ignored attacks_*.timing.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// Run every row with the firmware's sensor-consistency monitor acting, at robot.toml's
        /// `[monitor]` tolerances: `flag`, `substitute` or `safe-mode`. The tables go to
        /// attacks_<unit>_monitor-<action>.* beside the plain ones (alarm rates: `host-sim monitor`).
        #[arg(long, value_parser = crate::cli_args::parse_monitor_action)]
        pub monitor: Option<firmware::monitor::MonitorAction>,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim star-study`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct StudyArgs => crate::star_study::StudyOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// More STAR mask images to compare with the shipped one (repeatable).
        #[arg(long = "mask")]
        pub masks: Vec<PathBuf>,
        /// Episodes, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim defend-eval`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct DefendEvalArgs => crate::defend::eval::DefendEvalOptions {
        /// Robot: anymal or aliengo.
        #[arg(long)]
        pub robot: String,
        /// The original victim (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub original: Option<String>,
        /// The defended victim (default: robots/<robot>/defended.img).
        #[arg(long)]
        pub defended: Option<String>,
        /// STAR mask image (default: robots/<robot>/mask.img).
        #[arg(long)]
        pub mask: Option<PathBuf>,
        /// Folder of the learned attacks retrained against the defended victim (`mask.img`,
        /// `critic.img`, `optimal.img`, `pa-ad.img`, each with its manifest naming that victim):
        /// the table's adaptive rows (default: `<defended stem>-adaptive/` beside the defended
        /// image; without it the learned rows are transfer attacks only, and the table says so).
        #[arg(long)]
        pub adaptive: Option<PathBuf>,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Episodes, control steps, seed and threads (both victims run the same paired rows).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// The defense learning curve to draw (default: robots/<robot>/training/defended_curve.csv,
        /// skipped if absent).
        #[arg(long)]
        pub curve: Option<PathBuf>,
        /// File stem of the outputs: STEM.json, STEM.md, STEM_boxplot.png, STEM_curve.png; a
        /// plain file name (no folder part), so they stay in the output folder.
        #[arg(long, default_value = "defense", value_parser = crate::paths::plain_file_name)]
        pub stem: String,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim sweep`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct SweepArgs => crate::analysis::sweep::SweepOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Budgets in --eps-unit, comma separated, each in (0, 100], at most 64 (default: the
        /// robot's attack.eps times 0.25, 0.5, 1, 2 and 4).
        #[arg(long, value_delimiter = ',', value_parser = crate::analysis::sweep::parse_sweep_eps)]
        pub eps: Vec<f32>,
        /// Unit of --eps: raw or normalised (default: robot.toml's attack.eps_unit).
        #[arg(long, value_parser = crate::cli_args::parse_budget_unit)]
        pub eps_unit: Option<BudgetUnit>,
        /// Episodes per point, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
        /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
        #[command(flatten)]
        pub sharding: ShardArgs,
    }
}

twin! {
    /// The options of `host-sim heatmap`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct HeatmapArgs => crate::analysis::heatmap::HeatmapOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Control steps (10 ms) to show, in 1..=6000 (60 s).
        #[arg(long, default_value_t = 200, value_parser = crate::cli_args::ranged(crate::cli_args::HEATMAP_STEPS))]
        pub steps: u32,
        /// Which seeded episode start (as in `host-sim eval`); any u64.
        #[arg(long, default_value_t = 0)]
        pub episode: u64,
        /// Run seed, as `host-sim eval`; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img): heatmap.png, heatmap.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
    }
}

twin! {
    /// The options of `host-sim motion`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct MotionArgs => crate::analysis::motion::MotionOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// The attack budget and its unit.
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// Seconds to show, in [0.1, 60] (a frame every 0.1 s).
        #[arg(long, default_value_t = 2.0, value_parser = crate::cli_args::parse_motion_seconds)]
        pub seconds: f32,
        /// Which seeded episode start (as in `host-sim eval`); any u64.
        #[arg(long, default_value_t = 0)]
        pub episode: u64,
        /// Run seed, as `host-sim eval`; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Instead of `--episode` (not both): the first of episodes 0..N, N in 1..=1000, in
        /// which STAR makes the robot fall within the window (episode 0 if none does; the
        /// caption says so).
        #[arg(long, conflicts_with = "episode", value_parser = crate::cli_args::ranged(crate::cli_args::FIND_FALL))]
        pub find_fall: Option<u64>,
        /// Output file name in the output folder (and the JSON's, with .json): a plain NAME.png,
        /// no folder part.
        #[arg(long, default_value = "motion.png", value_parser = crate::paths::png_file_name)]
        pub file: String,
        /// Output folder (default: results/<robot>/): motion.png, motion.json.
        #[arg(long)]
        pub out: Option<PathBuf>,
    }
}

twin! {
    /// The options of `host-sim plant`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PlantArgs => crate::analysis::plant::PlantOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub policy: Option<String>,
        /// Motor model instead of robot.toml's: ideal or dc-motor (the latter needs the
        /// file's [actuator.dc_motor] table).
        #[arg(long, value_parser = crate::cli_args::parse_actuator)]
        pub actuator: Option<ActuatorModel>,
        /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table.
        #[arg(long)]
        pub sensors: Option<std::path::PathBuf>,
        /// Episodes per variation, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
    }
}

twin! {
    /// The options of `host-sim certify`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CertifyArgs => crate::certify::CertifyOptions {
        /// Robot: a directory under robots/ (anymal, aliengo).
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Policy image: a victim image or an imported one (`host-sim import`), or `nominal`
        /// (default: robots/<robot>/victim.img).
        #[arg(long)]
        pub policy: Option<String>,
        /// Clean episodes, in 1..=100000.
        #[arg(long, default_value_t = 3, value_parser = crate::cli_args::episodes())]
        pub episodes: u32,
        /// Control steps (10 ms) per episode, in 1..=360000.
        #[arg(long, default_value_t = 400, value_parser = crate::cli_args::control_steps())]
        pub control_steps: u32,
        /// Certify every k-th control step (steps 0, k, 2k, ...), in 1..=10000.
        #[arg(long, default_value_t = 4, value_parser = crate::cli_args::ranged(crate::certify::EVERY))]
        pub every: u32,
        /// The tighter method reported beside IBP: crown, crown-ibp, or ibp (IBP alone).
        #[arg(long, value_enum, default_value = "crown")]
        pub method: CertifyMethodArg,
        /// The action deviation of the certified radius (network output units), finite, > 0.
        #[arg(long, default_value_t = 0.1, value_parser = crate::certify::parse_delta)]
        pub delta: f32,
        /// PGD-20's random starts per state, in 1..=64.
        #[arg(long, default_value_t = 4, value_parser = crate::cli_args::ranged(crate::certify::RESTARTS))]
        pub restarts: u32,
        /// Seed of the episodes and of PGD's starts; any u64.
        #[arg(long, default_value_t = 1)]
        pub seed: u64,
        /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
        #[arg(long, value_parser = crate::cli_args::threads())]
        pub threads: Option<usize>,
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<PathBuf>,
    }
}

twin! {
    /// The options of `host-sim monitor`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct MonitorArgs => crate::monitor_study::MonitorOptions {
        /// Robot: anymal or aliengo.
        #[arg(long, default_value = "anymal")]
        pub robot: String,
        /// Victim weights image (a victim or an imported policy), or `nominal` (default:
        /// robots/<robot>/victim.img).
        #[arg(long)]
        pub victim: Option<String>,
        /// The attack budget and its unit (default: both units, the robot's eps in each).
        #[command(flatten)]
        pub budget: BudgetArgs,
        /// The sensor-noise model of the noisy clean row: a TOML file with a [sensors] table
        /// (default: legged_gym's observation noise as Gaussian noise of the same spread).
        #[arg(long)]
        pub sensors: Option<PathBuf>,
        /// Episodes, their length, seed and threads (as `host-sim eval`).
        #[command(flatten)]
        pub runs: PairedRunsArgs,
        /// Output folder and progress bar.
        #[command(flatten)]
        pub report: OutputArgs,
    }
}

twin! {
    /// The options of `host-sim compare-curves`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct CompareCurvesArgs => crate::plot::compare::CompareCurvesOptions {
        /// The runs: `LABEL=PATH` of each train-star curve CSV.
        #[arg(required = true, value_parser = crate::plot::compare::parse_run)]
        pub runs: Vec<(String, std::path::PathBuf)>,
        /// The figure to write (PNG).
        #[arg(long)]
        pub out: std::path::PathBuf,
        /// The figure's title.
        #[arg(long, default_value = "STAR mask training")]
        pub title: String,
        /// Moving-average window, in iterations (1..=1000).
        #[arg(long, default_value_t = 10, value_parser = crate::cli_args::ranged_usize(1..=1000))]
        pub smooth: usize,
    }
}

twin! {
    /// The options of `host-sim plateau`.
    #[derive(Clone, Debug, clap::Args)]
    pub struct PlateauArgs => crate::stats::plateau::PlateauOptions {
        /// A trainer's learning-curve CSV (`curve.csv`, `robots/<robot>/training/*_curve.csv`).
        pub curve: std::path::PathBuf,
        /// `COLUMN=PCT` or `COLUMN=PCT@SCALE`: the largest change allowed in that column, % of the
        /// window's mean magnitude or of SCALE (repeatable; default `victim_reward=1` or
        /// `mean_reward=1`, and `mask_entropy_nats=3@23.57` (its range) or `mean_std=3`).
        #[arg(long = "limit", value_parser = crate::stats::plateau::parse_limit)]
        pub limits: Vec<crate::stats::plateau::Limit>,
        /// The part of the run judged, from its end, in (0, 1].
        #[arg(long, default_value_t = 0.2, value_parser = crate::stats::plateau::parse_fraction)]
        pub last: f64,
    }
}

/// `certify --method`: the tighter method beside IBP ([`crate::certify::MethodArg`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CertifyMethodArg {
    /// IBP only.
    Ibp,
    /// CROWN-IBP: interval bounds for the hidden layers, the linear relaxation for the output.
    CrownIbp,
    /// CROWN: the backward linear relaxation for every layer after the first.
    Crown,
}

impl From<CertifyMethodArg> for crate::certify::MethodArg {
    fn from(a: CertifyMethodArg) -> Self {
        match a {
            CertifyMethodArg::Ibp => Self::Ibp,
            CertifyMethodArg::CrownIbp => Self::CrownIbp,
            CertifyMethodArg::Crown => Self::Crown,
        }
    }
}
