//! Option groups several commands share, flattened into each: [`PairedRuns`] for the
//! commands that compare rows on paired episodes (`eval`, `star-study`, `sweep`,
//! `defend-eval`: the same defaults everywhere, so their tables line up) and [`TrainerRun`]
//! for the trainers (`train-victim`, `train-star`, `defend`), and [`BudgetArgs`] for every
//! command that takes an attack budget.
//!
//! Also the clap value parsers of the numeric options' bounds ([`crate::bounds`], re-exported
//! here): a value outside its range is refused while the command line is parsed, with a
//! message naming the flag and the range, so that no command starts a run of hours
//! (`--steps 4294967295`) or a pool of 100 000 threads, or prints all-zero results
//! (`--episodes 0`).

use std::ops::RangeInclusive;

use clap::builder::RangedU64ValueParser;
use firmware::attack::{BudgetSpec, BudgetUnit};

use crate::robot_config::RobotConfig;

pub use learning::trainer_run::TrainerRun;

pub use crate::bounds::{
    check_eps, check_in, check_threads, parse_f32_in, BudgetOptions, ATTACK_STEPS, CONTROL_STEPS, DEMO_TICKS,
    DISCOUNT, ENVS, EPISODES, EVAL_EPISODES, FIND_FALL, HEATMAP_STEPS, ITERATIONS, ITERATION_COUNT, MAX_EPS,
    MOTION_SECONDS, ROLLOUT_STEPS, THREADS, TIMEOUT_MS,
};

/// A clap parser for an integer option in `range`; its error names the range.
pub fn ranged<T>(range: RangeInclusive<T>) -> RangedU64ValueParser<T>
where
    T: Copy + Into<u64> + TryFrom<u64> + Clone + Send + Sync + 'static,
{
    RangedU64ValueParser::<T>::new().range((*range.start()).into()..=(*range.end()).into())
}

/// A clap parser for a `usize` option in `range` (`usize` has no `Into<u64>`).
pub fn ranged_usize(range: RangeInclusive<usize>) -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(*range.start() as u64..=*range.end() as u64)
}

/// `--episodes`: [`EPISODES`].
pub fn episodes() -> RangedU64ValueParser<u32> {
    ranged(EPISODES)
}

/// `--control-steps` and the other per-episode lengths: [`CONTROL_STEPS`].
pub fn control_steps() -> RangedU64ValueParser<u32> {
    ranged(CONTROL_STEPS)
}

/// `--steps` of an iterative attack: [`ATTACK_STEPS`].
pub fn attack_steps() -> RangedU64ValueParser<u32> {
    ranged(ATTACK_STEPS)
}

/// `--threads`: [`THREADS`].
pub fn threads() -> RangedU64ValueParser<usize> {
    ranged_usize(THREADS)
}

/// `--iterations`: [`ITERATIONS`].
pub fn iterations() -> RangedU64ValueParser<u64> {
    ranged(ITERATIONS)
}

/// `--envs`: [`ENVS`].
pub fn envs() -> RangedU64ValueParser<usize> {
    ranged_usize(ENVS)
}

/// A trainer's `--steps`: [`ROLLOUT_STEPS`].
pub fn rollout_steps() -> RangedU64ValueParser<usize> {
    ranged_usize(ROLLOUT_STEPS)
}

impl From<BudgetArgs> for BudgetOptions {
    fn from(b: BudgetArgs) -> Self {
        Self { eps: b.eps, eps_unit: b.eps_unit }
    }
}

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

/// The attack budget: `--eps` in `--eps-unit`, each defaulting to the robot's `attack.eps`
/// and `attack.eps_unit` in robot.toml.
#[derive(Clone, Copy, Debug, Default, PartialEq, clap::Args)]
pub struct BudgetArgs {
    /// L-infinity budget per observation dimension, in --eps-unit, in [0, 100] (default:
    /// robot.toml's attack.eps).
    #[arg(long, value_parser = parse_eps)]
    pub eps: Option<f32>,
    /// Unit of --eps: `raw` (each sensor's own unit: m, m/s, rad, rad/s; the network sees
    /// eps / std per dimension, std its normaliser's) or `normalised` (the victim network's
    /// input units: the same eps on every input) (default: robot.toml's attack.eps_unit).
    #[arg(long, value_parser = parse_budget_unit)]
    pub eps_unit: Option<BudgetUnit>,
}

impl BudgetArgs {
    /// The budget for `robot`: the flags, or its robot.toml defaults; an error naming the
    /// flag and the range when `--eps` is out of range.
    pub fn spec(&self, robot: &RobotConfig) -> Result<BudgetSpec, String> {
        BudgetOptions::from(*self).spec(robot)
    }

    /// Whether `--eps` or `--eps-unit` was given.
    pub fn given(&self) -> bool {
        BudgetOptions::from(*self).given()
    }

    /// The flags as they would be typed (" --eps 0.1 --eps-unit raw"), given the resolved
    /// budget, for the reproducing commands reports carry.
    pub fn command_tail(spec: &BudgetSpec) -> String {
        format!(" --eps {} --eps-unit {}", spec.eps, spec.unit.name())
    }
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
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct ReportArgs {
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl ReportArgs {
    /// Into `dir`, without a progress bar (what `reproduce` runs a command with).
    pub fn quietly_into(dir: &std::path::Path) -> Self {
        Self { out: Some(dir.into()), quiet: true }
    }

    /// A progress bar over `len` steps, hidden with `--quiet`.
    pub fn progress_bar(&self, len: u64) -> indicatif::ProgressBar {
        if self.quiet {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(len)
        }
    }
}

/// How many paired episodes, how long, which seed, how many threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
pub struct PairedRuns {
    /// Episodes per row, in 1..=100000.
    #[arg(long, default_value_t = 20, value_parser = episodes())]
    pub episodes: u32,
    /// Control steps (10 ms) per episode, in 1..=360000 (one hour).
    #[arg(long, default_value_t = 400, value_parser = control_steps())]
    pub control_steps: u32,
    /// Run seed (episode starts and attack randomness), the same for every row; any u64.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    #[arg(long, value_parser = threads())]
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

/// `--checkpoint-every`, `--threads` and `--quiet`: how a trainer runs ([`TrainerRun`]).
/// Results depend on none of them (checkpoints resume exactly; any thread count gives the
/// same bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
pub struct TrainerRunArgs {
    /// Checkpoint (and curve) every this many iterations, in 0..=100000 (0: only at the
    /// end).
    #[arg(long, default_value_t = 5, value_parser = ranged(ITERATION_COUNT))]
    pub checkpoint_every: u64,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    #[arg(long, value_parser = threads())]
    pub threads: Option<usize>,
    /// No progress bar (log lines only).
    #[arg(long)]
    pub quiet: bool,
}

impl From<TrainerRunArgs> for TrainerRun {
    fn from(a: TrainerRunArgs) -> Self {
        Self { checkpoint_every: a.checkpoint_every, threads: a.threads, quiet: a.quiet }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        runs: PairedRuns,
    }

    #[test]
    fn command_line_defaults_match_default() {
        assert_eq!(Cli::parse_from(["x"]).runs, PairedRuns::default());
        let r = Cli::parse_from(["x", "--episodes", "3", "--seed", "9"]).runs;
        assert_eq!((r.episodes, r.seed, r.control_steps), (3, 9, 400));
        assert_eq!(r.command_tail(), " --episodes 3 --control-steps 400 --seed 9");
        assert!(PairedRuns { episodes: 0, ..r }.check().is_err() && r.check().is_ok());
    }

    #[derive(clap::Parser)]
    struct Trainer {
        #[command(flatten)]
        run: TrainerRunArgs,
    }

    #[test]
    fn trainer_checkpoints_on_the_period_only() {
        let t = TrainerRun::from(Trainer::parse_from(["x", "--checkpoint-every", "3"]).run);
        assert!(!t.quiet && t.threads.is_none());
        assert_eq!((1..=7).filter(|&i| t.checkpoint_due(i)).collect::<Vec<_>>(), vec![3, 6]);
        assert!(!TrainerRun { checkpoint_every: 0, ..t }.checkpoint_due(3));
        assert_eq!(
            TrainerRun::from(Trainer::parse_from(["x"]).run),
            TrainerRun { quiet: false, ..TrainerRun::default() }
        );
    }
}
