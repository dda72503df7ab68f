//! How a trainer runs, apart from what it learns: the checkpoint period, the worker threads
//! and the progress display, and the outer loop every trainer drives with them.

/// How a trainer runs: checkpoint period, threads and progress display. Results depend on
/// none of them (checkpoints resume exactly; any thread count gives the same bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrainerRun {
    /// Checkpoint (and curve) every this many iterations, in 0..=100000 (0: only at the
    /// end).
    pub checkpoint_every: u64,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    pub threads: Option<usize>,
    /// No progress bar (log lines only).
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
        plant::batch::worker_pool(self.threads)?.install(train)
    }
}
