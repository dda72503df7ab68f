//! Option groups several commands share, flattened into each: [`PairedRuns`] for the
//! commands that compare rows on paired episodes (`eval`, `star-study`, `sweep`,
//! `defend-eval`: the same defaults everywhere, so their tables line up) and [`TrainerRun`]
//! for the trainers (`train-victim`, `train-star`, `defend`).

/// How many paired episodes, how long, which seed, how many threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
pub struct PairedRuns {
    /// Episodes per row.
    #[arg(long, default_value_t = 20)]
    pub episodes: u32,
    /// Control steps (10 ms) per episode.
    #[arg(long, default_value_t = 400)]
    pub control_steps: u32,
    /// Run seed (episode starts and attack randomness), the same for every row.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: one per core); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl Default for PairedRuns {
    /// The command-line defaults: 20 episodes of 400 steps, seed 1, one thread per core.
    fn default() -> Self {
        Self { episodes: 20, control_steps: 400, seed: 1, threads: None }
    }
}

impl PairedRuns {
    /// An error message when there is nothing to run.
    pub fn check(&self) -> Result<(), String> {
        if self.episodes == 0 || self.control_steps == 0 {
            return Err("--episodes and --control-steps need at least 1".into());
        }
        Ok(())
    }

    /// The options as they would be typed (" --episodes 20 --control-steps 400 --seed 1"),
    /// for the reproducing commands reports carry; the thread count changes nothing.
    pub fn command_tail(&self) -> String {
        format!(" --episodes {} --control-steps {} --seed {}", self.episodes, self.control_steps, self.seed)
    }
}

/// How a trainer runs: checkpoint period, threads and progress display. Results depend on
/// none of them (checkpoints resume exactly; any thread count gives the same bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::Args)]
pub struct TrainerRun {
    /// Checkpoint (and curve) every this many iterations (0: only at the end).
    #[arg(long, default_value_t = 5)]
    pub checkpoint_every: u64,
    /// Worker threads (default: one per core); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar (log lines only).
    #[arg(long)]
    pub quiet: bool,
}

impl Default for TrainerRun {
    /// Checkpoints every 5 iterations, one thread per core, quiet (library use).
    fn default() -> Self {
        Self { checkpoint_every: 5, threads: None, quiet: true }
    }
}

impl TrainerRun {
    /// Whether to checkpoint after `iteration`.
    pub fn checkpoint_due(&self, iteration: u64) -> bool {
        self.checkpoint_every > 0 && iteration.is_multiple_of(self.checkpoint_every)
    }

    /// The progress bar over `todo` iterations (hidden when quiet).
    pub fn progress_bar(&self, todo: u64) -> indicatif::ProgressBar {
        let bar =
            if self.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(todo) };
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}") {
            bar.set_style(style);
        }
        bar
    }

    /// The trainers' outer loop: `step` runs one iteration of `state` and returns its log
    /// line, until `iteration(state)` reaches `target`; `save` checkpoints when due. The
    /// final checkpoint and outputs are the caller's.
    pub fn drive<S>(
        &self,
        state: &mut S,
        target: u64,
        iteration: impl Fn(&S) -> u64,
        mut step: impl FnMut(&mut S) -> anyhow::Result<String>,
        mut save: impl FnMut(&S) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let bar = self.progress_bar(target.saturating_sub(iteration(state)));
        while iteration(state) < target {
            let line = step(state)?;
            log::info!("{line}");
            bar.set_message(line);
            bar.inc(1);
            if self.checkpoint_due(iteration(state)) {
                save(state)?;
            }
        }
        bar.finish();
        Ok(())
    }

    /// Runs `train` on a pool of the chosen size.
    pub fn install<T: Send>(&self, train: impl FnOnce() -> anyhow::Result<T> + Send) -> anyhow::Result<T> {
        crate::run_cmd::worker_pool(self.threads)?.install(train)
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
        run: TrainerRun,
    }

    #[test]
    fn trainer_checkpoints_on_the_period_only() {
        let t = Trainer::parse_from(["x", "--checkpoint-every", "3"]).run;
        assert!(!t.quiet && t.threads.is_none());
        assert_eq!((1..=7).filter(|&i| t.checkpoint_due(i)).collect::<Vec<_>>(), vec![3, 6]);
        assert!(!TrainerRun { checkpoint_every: 0, ..t }.checkpoint_due(3));
        assert_eq!(Trainer::parse_from(["x"]).run, TrainerRun { quiet: false, ..TrainerRun::default() });
    }
}
