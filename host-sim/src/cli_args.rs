//! Options shared by the commands that compare rows on paired episodes (`eval`,
//! `star-study`, `sweep`): the same defaults everywhere, so their tables line up.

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
}
