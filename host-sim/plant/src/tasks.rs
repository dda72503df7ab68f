//! Which of a run's tasks are this shard's (a task is one episode of one row, or one check),
//! and what each task recorded: the part of sharding the episode engine ([`crate::batch`])
//! needs. Partials, merging and job plans are the lab's `shard` module.

use anyhow::Result;
use serde::{Deserialize, Serialize};

/// Which shard of how many: `I/N`, `I` in `0..N` (Slurm's `SLURM_ARRAY_TASK_ID` and
/// Kubernetes' `JOB_COMPLETION_INDEX` count from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u32,
    /// Shards in all, at least 1.
    pub count: u32,
}

/// Most shards a run may have.
pub const MAX_SHARDS: u32 = 100_000;

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("{s:?}: a shard is I/N, e.g. 0/4"))?;
        let parse = |v: &str, what: &str| {
            v.trim().parse::<u32>().map_err(|_| format!("{s:?}: {what} {v:?} is not a number"))
        };
        let (index, count) = (parse(i, "shard index")?, parse(n, "shard count")?);
        if count == 0 || count > MAX_SHARDS {
            return Err(format!("{s:?}: the shard count must be in 1..={MAX_SHARDS}"));
        }
        if index >= count {
            return Err(format!("{s:?}: the shard index counts from 0, so it must be below {count}"));
        }
        Ok(Self { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether task `t` is this shard's.
    pub fn owns(&self, t: usize) -> bool {
        t % self.count as usize == self.index as usize
    }

    /// The partial's file name: `shard-I-of-N.json`.
    pub fn file_name(&self) -> String {
        format!("shard-{}-of-{}.json", self.index, self.count)
    }
}

/// One task's record: its index and what the command needs back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// The task index (`0..tasks`).
    pub task: usize,
    /// Its wall time (s).
    #[serde(default)]
    pub seconds: f64,
    /// What it measured (the command's own record).
    pub record: serde_json::Value,
}

impl TaskRecord {
    /// Task `task`'s `record`, run since `started`.
    pub fn new(task: usize, started: std::time::Instant, record: impl Serialize) -> Result<Self> {
        Ok(Self { task, seconds: started.elapsed().as_secs_f64(), record: serde_json::to_value(record)? })
    }
}
