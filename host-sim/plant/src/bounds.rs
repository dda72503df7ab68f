//! The bounds of every numeric option a command takes, as plain ranges, and the checks
//! library callers run on typed configs (the command line refuses out-of-range values while
//! it parses, with the parsers in the binary's `cli_args`): no run of hours from a typo
//! (`--steps 4294967295`), no pool of 100 000 threads, no all-zero results (`--episodes 0`).

use std::ops::RangeInclusive;

use firmware::attack::{BudgetSpec, BudgetUnit};

use crate::robot_config::RobotConfig;

/// The largest `--eps` any command takes (in either unit): the firmware's bound, which the
/// PIL link's `Begin` enforces too.
pub const MAX_EPS: f32 = firmware::attack::MAX_EPS;

/// Episodes per row or run: `1..=100 000`. The tables use 20; 100 000 episodes of 4 s are
/// about 110 hours of robot time, a day of batch runs on a large machine, not a typo.
pub const EPISODES: RangeInclusive<u32> = 1..=100_000;
/// Control steps (10 ms) per episode: `1..=360 000`, one hour of robot time (the tables use
/// 400 = 4 s).
pub const CONTROL_STEPS: RangeInclusive<u32> = 1..=360_000;
/// Steps of an iterative attack: `1..=`[`firmware::attack::MAX_ATTACK_STEPS`] (100), the
/// firmware's own bound (the link refuses more, and each step is a victim forward and
/// gradient pass inside the 10 ms tick).
pub const ATTACK_STEPS: RangeInclusive<u32> = 1..=firmware::attack::MAX_ATTACK_STEPS;
/// Worker threads: `1..=256`, above the core count of any machine this runs on; more only
/// adds start-up cost, and 100 000 threads exhaust the process's memory.
pub const THREADS: RangeInclusive<usize> = 1..=256;
/// Training iterations to reach: `1..=100 000`. The shipped victims took 105 to 2000, the
/// masks 200 to 650 (an iteration is seconds to minutes).
pub const ITERATIONS: RangeInclusive<u64> = 1..=100_000;
/// Clean warm-up iterations of `defend`, and the checkpoint period of the trainers (0:
/// none / only at the end): `0..=100 000`, at most [`ITERATIONS`]' bound.
pub const ITERATION_COUNT: RangeInclusive<u64> = 0..=100_000;
/// Parallel training environments: `1..=1024` (the victims train on 100, the masks on 16);
/// each holds a physics world and its share of the rollout.
pub const ENVS: RangeInclusive<usize> = 1..=1024;
/// Rollout control steps per environment and iteration: `1..=10 000` (100 s; default
/// 400). The rollout of every environment is held in memory: 1024 x 10 000 samples of
/// observation, action and value are a few GB.
pub const ROLLOUT_STEPS: RangeInclusive<usize> = 1..=10_000;
/// Control steps `heatmap` shows: `1..=6000` (60 s). The figure is 1500 px wide, so more
/// steps than about four per pixel column cannot be told apart.
pub const HEATMAP_STEPS: RangeInclusive<u32> = 1..=6_000;
/// Seconds `motion` draws: `[0.1, 60]`, one frame every 0.1 s, so 1 to 600 frames in one
/// side view.
pub const MOTION_SECONDS: RangeInclusive<f32> = 0.1..=60.0;
/// Episodes `motion --find-fall` searches: `1..=1000` (each one simulated up to
/// `--seconds`).
pub const FIND_FALL: RangeInclusive<u64> = 1..=1_000;
/// Episodes of `defend`'s per-iteration curve evaluation: `0..=100 000` (0: none).
pub const EVAL_EPISODES: RangeInclusive<u32> = 0..=100_000;
/// Control ticks the demo prints: `1..=1000` (four lines each).
pub const DEMO_TICKS: RangeInclusive<u32> = 1..=1_000;
/// Reply timeout of the PIL link, ms: `1..=600 000` (10 min; a reply slower than that is a
/// stall, and QEMU answers a tick in well under a second).
pub const TIMEOUT_MS: RangeInclusive<u64> = 1..=600_000;
/// A discount factor: `[0, 1]`.
pub const DISCOUNT: RangeInclusive<f32> = 0.0..=1.0;

/// Parses a finite `f32` in `range`; the error names the range.
pub fn parse_f32_in(s: &str, range: &RangeInclusive<f32>) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && range.contains(&v) => Ok(v),
        _ => Err(format!("'{s}' is not a number in [{}, {}]", range.start(), range.end())),
    }
}

/// `--eps`: a finite number in `[0, MAX_EPS]`.
pub fn check_eps(eps: f32) -> Result<f32, String> {
    if eps.is_finite() && (0.0..=MAX_EPS).contains(&eps) {
        Ok(eps)
    } else {
        Err(format!("--eps {eps}: needs a number in [0, {MAX_EPS}]"))
    }
}

/// An error naming `flag` and the range when `value` is outside `range`.
pub fn check_in<T: PartialOrd + std::fmt::Display>(
    flag: &str,
    value: T,
    range: &RangeInclusive<T>,
) -> Result<(), String> {
    if range.contains(&value) {
        Ok(())
    } else {
        Err(format!("{flag} {value}: needs a value in {}..={}", range.start(), range.end()))
    }
}

/// `--threads`, when given, in [`THREADS`].
pub fn check_threads(threads: Option<usize>) -> Result<(), String> {
    threads.map_or(Ok(()), |n| check_in("--threads", n, &THREADS))
}

/// An attack budget as asked for: `eps` in `eps_unit`, each defaulting to the robot's
/// `attack.eps` and `attack.eps_unit` in robot.toml (the command line's `--eps` and
/// `--eps-unit`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BudgetOptions {
    /// L-infinity budget per observation dimension, in `eps_unit`, in `[0, MAX_EPS]`.
    pub eps: Option<f32>,
    /// Unit of `eps`.
    #[serde(with = "crate::named::optional")]
    pub eps_unit: Option<BudgetUnit>,
}

impl BudgetOptions {
    /// The budget for `robot`: the options, or its robot.toml defaults; an error naming the
    /// flag and the range when `eps` is out of range.
    pub fn spec(&self, robot: &RobotConfig) -> Result<BudgetSpec, String> {
        let default = robot.attack_budget;
        let eps = match self.eps {
            Some(eps) => check_eps(eps)?,
            None => default.eps,
        };
        Ok(BudgetSpec::new(eps, self.eps_unit.unwrap_or(default.unit)))
    }

    /// An error naming the flag and the range when `eps` is out of range.
    pub fn check(&self) -> Result<(), String> {
        self.eps.map_or(Ok(()), |eps| check_eps(eps).map(drop))
    }

    /// Whether `eps` or `eps_unit` was given.
    pub fn given(&self) -> bool {
        self.eps.is_some() || self.eps_unit.is_some()
    }
}
