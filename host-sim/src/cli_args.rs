//! The command line's option groups, flattened into several commands' clap structs, and the
//! clap twin macro ([`twin!`]) that the command-specific clap structs are written with. Each
//! group is the clap twin of a lab group it converts into (`From`): [`PairedRunsArgs`] for
//! the commands that compare rows on paired episodes (`eval`, `star-study`, `sweep`,
//! `defend-eval`: the same defaults everywhere, so their tables line up), [`TrainerRunArgs`]
//! for the trainers (`train-victim`, `train-star`, `defend`), [`BudgetArgs`] for every
//! command that takes an attack budget, [`OutputArgs`] and [`ShardArgs`].
//!
//! Also the clap value parsers of the numeric options' bounds ([`crate::bounds`], re-exported
//! here): a value outside its range is refused while the command line is parsed, with a
//! message naming the flag and the range, so that no command starts a run of hours
//! (`--steps 4294967295`) or a pool of 100 000 threads, or prints all-zero results
//! (`--episodes 0`).

use std::ops::RangeInclusive;

use clap::builder::RangedU64ValueParser;
use firmware::attack::BudgetUnit;

pub use lab::options::{
    check_eps, check_in, check_threads, parse_f32_in, ATTACK_STEPS, CONTROL_STEPS, DEMO_TICKS, DISCOUNT,
    ENVS, EPISODES, EVAL_EPISODES, FIND_FALL, HEATMAP_STEPS, ITERATIONS, ITERATION_COUNT, MAX_EPS,
    MOTION_SECONDS, ROLLOUT_STEPS, THREADS, TIMEOUT_MS,
};
pub use lab::options::{
    parse_actuator, parse_budget_unit, parse_discount, parse_eps, parse_monitor_action, parse_motion_seconds,
    TrainerRun,
};

use lab::options::{BudgetOptions, OutputOptions, PairedRuns};
use lab::shard::{Shard, ShardOptions};

/// A clap twin of a lab options struct: the struct as written (its derive, flags, defaults,
/// bounds and help text), `From` it into the lab's struct field by field (each with `into`),
/// and `options()`. Fields the lab struct has and the command line does not follow a `;`
/// with their values.
macro_rules! twin {
    (
        $(#[$m:meta])*
        pub struct $args:ident => $opts:path {
            $($(#[$fm:meta])* pub $f:ident : $t:ty),* $(,)?
            $(; $($x:ident : $xv:expr),+ $(,)?)?
        }
    ) => {
        $(#[$m])*
        pub struct $args {
            $($(#[$fm])* pub $f: $t),*
        }

        impl From<$args> for $opts {
            fn from(a: $args) -> Self {
                Self { $($f: a.$f.into(),)* $($($x: $xv,)+)? }
            }
        }

        impl $args {
            /// The lab's options these flags give.
            pub fn options(&self) -> $opts {
                self.clone().into()
            }
        }
    };
}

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

twin! {
    /// The attack budget: `--eps` in `--eps-unit`, each defaulting to the robot's `attack.eps`
    /// and `attack.eps_unit` in robot.toml.
    #[derive(Clone, Copy, Debug, Default, PartialEq, clap::Args)]
    pub struct BudgetArgs => BudgetOptions {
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
}

impl BudgetArgs {
    /// Whether `--eps` or `--eps-unit` was given.
    pub fn given(&self) -> bool {
        BudgetOptions::from(*self).given()
    }
}

twin! {
    /// Where a command's report goes, and whether it shows a progress bar.
    #[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
    pub struct OutputArgs => OutputOptions {
        /// Output folder (default: results/<robot>/ for the shipped victim,
        /// NAME-results/<robot>/ beside a policy image NAME.img).
        #[arg(long)]
        pub out: Option<std::path::PathBuf>,
        /// No progress bar.
        #[arg(long)]
        pub quiet: bool,
    }
}

twin! {
    /// How many paired episodes, how long, which seed, how many threads.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
    pub struct PairedRunsArgs => PairedRuns {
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
}

twin! {
    /// `--checkpoint-every`, `--threads` and `--quiet`: how a trainer runs ([`TrainerRun`]).
    /// Results depend on none of them (checkpoints resume exactly; any thread count gives the
    /// same bits).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
    pub struct TrainerRunArgs => TrainerRun {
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
}

twin! {
    /// The sharding flags of a command that can be sharded.
    #[derive(Clone, Debug, Default, PartialEq, clap::Args)]
    pub struct ShardArgs => ShardOptions {
        /// Run only shard I of N (`I/N`, I from 0): the tasks `t % N == I` (episodes of the
        /// rows), into a partial result; `host-sim merge` then writes the reports.
        #[arg(long)]
        pub shard: Option<Shard>,
        /// Folder for the shard's partial result, `shard-I-of-N.json` (default
        /// target/shards/<command>).
        #[arg(long, requires = "shard")]
        pub partials: Option<std::path::PathBuf>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        runs: PairedRunsArgs,
    }

    #[test]
    fn command_line_defaults_match_default() {
        assert_eq!(Cli::parse_from(["x"]).runs.options(), PairedRuns::default());
        let r = Cli::parse_from(["x", "--episodes", "3", "--seed", "9"]).runs.options();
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
