//! Option groups several commands share, each a field of their options structs:
//! [`PairedRuns`] for the commands that compare rows on paired episodes (`eval`,
//! `star-study`, `sweep`, `defend-eval`: the same defaults everywhere, so their tables line
//! up), [`OutputOptions`] (output folder, progress bar), [`BudgetOptions`] for every command
//! that takes an attack budget and [`TrainerRun`] for the trainers. The command line's flags
//! for them are its own (`host-sim`'s `cli_args`), converted into these.
//!
//! Also the numeric options' bounds ([`crate::bounds`], re-exported here) and the parsers
//! of the options' text forms, which the command line's value parsers are.

pub use learning::trainer_run::TrainerRun;

pub use crate::bounds::{
    check_eps, check_in, check_threads, parse_f32_in, BudgetOptions, ATTACK_STEPS, CONTROL_STEPS, DEMO_TICKS,
    DISCOUNT, ENVS, EPISODES, EVAL_EPISODES, FIND_FALL, HEATMAP_STEPS, ITERATIONS, ITERATION_COUNT, MAX_EPS,
    MOTION_SECONDS, ROLLOUT_STEPS, THREADS, TIMEOUT_MS,
};
use firmware::attack::{BudgetSpec, BudgetUnit};

/// `--eps`: a finite number in `[0, MAX_EPS]` (see [`check_eps`]).
pub fn parse_eps(s: &str) -> Result<f32, String> {
    parse_f32_in(s, &(0.0..=MAX_EPS))
}

/// `--gamma`: [`DISCOUNT`].
pub fn parse_discount(s: &str) -> Result<f32, String> {
    parse_f32_in(s, &DISCOUNT)
}

/// `motion --seconds`: [`MOTION_SECONDS`].
pub fn parse_motion_seconds(s: &str) -> Result<f32, String> {
    parse_f32_in(s, &MOTION_SECONDS)
}

/// The budget flags as they would be typed (" --eps 0.1 --eps-unit raw"), given the
/// resolved budget, for the reproducing commands reports carry.
pub fn budget_tail(spec: &BudgetSpec) -> String {
    format!(" --eps {} --eps-unit {}", spec.eps, spec.unit.name())
}

/// `--actuator`: `ideal` or `dc-motor`.
pub fn parse_actuator(s: &str) -> Result<crate::sim::actuator::ActuatorModel, String> {
    crate::sim::actuator::ActuatorModel::parse(s)
        .ok_or_else(|| format!("'{s}' is not a motor model (ideal, dc-motor)"))
}

/// `robot` with the plant overrides of the command line: `--actuator MODEL` and
/// `--sensors FILE` (a `[sensors]` table, as in robot.toml).
pub fn plant_overrides(
    mut robot: crate::robot_config::RobotConfig,
    actuator: Option<crate::sim::actuator::ActuatorModel>,
    sensors: Option<&std::path::Path>,
) -> anyhow::Result<crate::robot_config::RobotConfig> {
    if let Some(model) = actuator {
        robot = robot.with_actuator_model(model).map_err(anyhow::Error::msg)?;
    }
    if let Some(path) = sensors {
        robot = robot.with_sensors(crate::robot_config::load_sensors(path)?);
    }
    Ok(robot)
}

/// Parses a monitor action that does something: `flag`, `substitute` or `safe-mode`.
pub fn parse_monitor_action(s: &str) -> Result<firmware::monitor::MonitorAction, String> {
    use firmware::monitor::MonitorAction;
    match MonitorAction::parse(s) {
        Some(MonitorAction::Off) | None => {
            Err(format!("'{s}' is not a monitor action (flag, substitute, safe-mode)"))
        }
        Some(a) => Ok(a),
    }
}

/// Parses `raw` or `normalised`.
pub fn parse_budget_unit(s: &str) -> Result<BudgetUnit, String> {
    BudgetUnit::parse(s).ok_or_else(|| format!("'{s}' is not a budget unit (raw, normalised)"))
}

/// Where a command's report goes, and whether it shows a progress bar.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OutputOptions {
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img).
    pub out: Option<std::path::PathBuf>,
    /// No progress bar.
    #[serde(skip)]
    pub quiet: bool,
}

impl OutputOptions {
    /// Into `dir`, without a progress bar (what `reproduce` runs a command with).
    pub fn quietly_into(dir: &std::path::Path) -> Self {
        Self { out: Some(dir.into()), quiet: true }
    }

    /// A progress bar over `len` steps, hidden with `quiet`.
    pub fn progress_bar(&self, len: u64) -> indicatif::ProgressBar {
        if self.quiet {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(len)
        }
    }
}

/// How many paired episodes, how long, which seed, how many threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PairedRuns {
    /// Episodes per row, in [`EPISODES`].
    pub episodes: u32,
    /// Control steps (10 ms) per episode, in [`CONTROL_STEPS`].
    pub control_steps: u32,
    /// Run seed (episode starts and attack randomness), the same for every row.
    pub seed: u64,
    /// Worker threads, in [`THREADS`] (None: one per core); results do not depend on it
    /// (not recorded in a shard's partial).
    #[serde(skip)]
    pub threads: Option<usize>,
}

impl Default for PairedRuns {
    /// The command-line defaults: 20 episodes of 400 steps, seed 1, one thread per core.
    fn default() -> Self {
        Self { episodes: 20, control_steps: 400, seed: 1, threads: None }
    }
}

impl PairedRuns {
    /// An error message when a count is out of its range (the command line refuses those
    /// already; this is for library callers).
    pub fn check(&self) -> Result<(), String> {
        check_in("--episodes", self.episodes, &EPISODES)?;
        check_in("--control-steps", self.control_steps, &CONTROL_STEPS)?;
        check_threads(self.threads)
    }

    /// The options as they would be typed (" --episodes 20 --control-steps 400 --seed 1"),
    /// for the reproducing commands reports carry; the thread count changes nothing.
    pub fn command_tail(&self) -> String {
        format!(" --episodes {} --control-steps {} --seed {}", self.episodes, self.control_steps, self.seed)
    }
}
