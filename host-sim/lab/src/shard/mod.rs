//! Sharded runs (issue 20): `--shard I/N` runs only the tasks `t` with `t % N == I` of a
//! command (a task is one episode of one row) and writes a self-describing partial result;
//! `host-sim merge` checks that the partials belong together and writes the reports the
//! unsharded command writes. Episode `k` of a row depends only on the setup, the seed and
//! `k`, so merged reports are byte-identical to an unsharded run's, apart from the lines
//! that give wall time and threads.
//!
//! [`plan`] writes the Slurm job array or the Kubernetes Indexed Job that runs the shards.

pub mod plan;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

pub use crate::tasks::{Shard, TaskRecord, MAX_SHARDS};

/// The commands that take `--shard`, as the messages name them.
pub const SHARDED: &str = "eval, run, defend-eval, sweep, star-study and check";

/// Which shard of a command that can be sharded to run, and where its partial goes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShardOptions {
    /// Run only shard I of N (`I/N`, I from 0): the tasks `t % N == I` (episodes of the
    /// rows), into a partial result; `host-sim merge` then writes the reports.
    pub shard: Option<Shard>,
    /// Folder for the shard's partial result, `shard-I-of-N.json` (default
    /// target/shards/<command>).
    pub partials: Option<PathBuf>,
}

/// The format tag of partial files (format 2 added [`Partial::digest`]; format 3 records
/// the command's config in place of its command line).
pub const PARTIAL_FORMAT: &str = "host-sim partial result, format 3";

/// Most tasks a sharded run may have (a task is one episode or one check).
pub const MAX_TASKS: usize = 100_000_000;

/// A shard's result: what ran (command and arguments), with which code and artifacts, and
/// its tasks' records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Partial {
    /// [`PARTIAL_FORMAT`].
    pub format: String,
    /// The subcommand (`eval`, `run`).
    pub command: String,
    /// Its config: the command's options as JSON, without those that leave the results as
    /// they are (shard, partials folder, threads, progress bar).
    pub config: serde_json::Value,
    /// The code that ran ([`code_version`]).
    pub code: String,
    /// FNV-1a digests of the artifacts read (victims, masks), by name.
    pub artifacts: BTreeMap<String, String>,
    /// This shard.
    pub shard: u32,
    /// Shards in all.
    pub shards: u32,
    /// Tasks in the whole run.
    pub tasks: usize,
    /// Wall time of this shard (s).
    pub wall_s: f64,
    /// Worker threads of this shard.
    pub threads: usize,
    /// This shard's tasks, in task order.
    pub records: Vec<TaskRecord>,
    /// FNV-1a digest (hex) of the partial as JSON with this field empty ([`Partial::seal`]):
    /// `merge` recomputes it, so an edited or damaged file is refused. It detects edits,
    /// not forgery: a partial is trusted as far as the folder it lies in.
    #[serde(default)]
    pub digest: String,
}

/// The code that ran: the package version and the FNV-1a digest of the running executable,
/// so that partials from different builds are told apart (a cluster runs one binary from a
/// shared file system or one container image).
pub fn code_version() -> String {
    static VERSION: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    VERSION
        .get_or_init(|| {
            let exe = std::env::current_exe().ok().and_then(|p| std::fs::read(p).ok()).unwrap_or_default();
            let mut d = firmware::digest::Digest::new();
            d.bytes(&exe);
            format!("host-sim {} exe {:016x}", env!("CARGO_PKG_VERSION"), d.value())
        })
        .clone()
}

/// What a sharded command ran: what its partial records about it.
pub struct ShardCommand {
    /// The subcommand.
    pub command: &'static str,
    /// Its config ([`Partial::config`], from [`config_of`]).
    pub config: serde_json::Value,
    /// The artifact digests.
    pub artifacts: BTreeMap<String, String>,
}

/// A command's options as a partial records them ([`Partial::config`]).
pub fn config_of(options: &impl Serialize) -> Result<serde_json::Value> {
    serde_json::to_value(options).context("recording the command's options")
}

/// The options of a command that can be sharded: recorded in its partials as JSON, and
/// checked when read back (a partial's digest finds edits, not forgeries), with the bounds
/// the command line puts on them.
pub trait ShardedConfig: Serialize + serde::de::DeserializeOwned {
    /// An error naming the option and its bounds when one is out of them.
    fn check(&self) -> Result<()>;
}

impl Merged {
    /// The command's options, read back from the partials' config and checked; the fields a
    /// partial leaves out take their defaults (one thread per core, no shard).
    pub fn options<T: ShardedConfig>(&self) -> Result<T> {
        let what = || format!("the partials' `{}` config", self.command);
        let options: T = serde_json::from_value(self.config.clone()).with_context(what)?;
        options.check().with_context(what)?;
        Ok(options)
    }
}

/// What every sharded command does: runs shard `shard`'s `tasks` on `pool` (they return the
/// shard's records and the run's task count), then writes the partial into `partials`
/// (default `target/shards/<command>`). Returns the line to print.
pub fn run_shard(
    cmd: ShardCommand,
    shard: Shard,
    partials: Option<&Path>,
    pool: &rayon::ThreadPool,
    tasks: impl FnOnce() -> Result<(Vec<TaskRecord>, usize)> + Send,
) -> Result<String> {
    let started = std::time::Instant::now();
    let (records, tasks) = pool.install(tasks)?;
    let partial = Partial {
        format: PARTIAL_FORMAT.into(),
        command: cmd.command.into(),
        config: cmd.config,
        code: code_version(),
        artifacts: cmd.artifacts,
        shard: shard.index,
        shards: shard.count,
        tasks,
        wall_s: started.elapsed().as_secs_f64(),
        threads: pool.current_num_threads(),
        records,
        digest: String::new(),
    };
    partial.seal()?.write_into(partials)
}

/// A partial's figure out of range: a count, time or index an honest shard cannot write.
fn out_of_range(what: &str, value: impl std::fmt::Display, range: &str) -> anyhow::Error {
    anyhow::anyhow!("{what} {value} is out of range ({range}): the partial is damaged or edited")
}

/// A wall time (s) a shard can have written: finite and not negative.
fn check_seconds(what: &str, s: f64) -> Result<()> {
    if s.is_finite() && s >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(what, s, "a finite number of seconds >= 0"))
    }
}

/// Largest mean reward per control step a record may claim, either sign (the robots' rewards
/// are a few units per step; this only refuses figures no episode can have).
pub const MAX_REWARD_PER_STEP: f64 = 1e4;
/// Largest mean forward speed a record may claim, either sign (m/s).
pub const MAX_SPEED: f64 = 1e3;
/// Largest mean perturbation norm a record may claim (normalised units; eps is at most
/// [`crate::options::MAX_EPS`] per dimension).
pub const MAX_PERTURBATION: f64 = 1e6;

/// A record's field out of range: named with its task and path in the record.
fn bad_field(task: usize, field: &str, value: &serde_json::Value, range: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "task {task}'s {field} {value} is out of range ({range}): the partial is damaged or edited"
    )
}

/// Checks the figures of one task's record that an episode can have: rewards, speeds and
/// perturbation norms finite and bounded, fall rates in [0, 100] %, and falls and safe-mode
/// entries no more than the control steps (which are within [`crate::options::CONTROL_STEPS`]).
/// Fields are found by name at any depth (`run` records an episode summary, `eval` and
/// `check` the metrics inside their records); other fields are the command's to check.
pub fn check_record(task: usize, record: &serde_json::Value) -> Result<()> {
    check_record_at(task, "", record)
}

fn check_record_at(task: usize, at: &str, value: &serde_json::Value) -> Result<()> {
    use serde_json::Value;
    match value {
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                check_record_at(task, &format!("{at}[{i}]"), v)?;
            }
            Ok(())
        }
        Value::Object(fields) => {
            for (name, v) in fields {
                let field = if at.is_empty() { name.clone() } else { format!("{at}.{name}") };
                let float = |lo: f64, hi: f64| -> Result<()> {
                    let range = format!("a finite number in [{lo}, {hi}]");
                    match v.as_f64() {
                        Some(x) if x.is_finite() && (lo..=hi).contains(&x) => Ok(()),
                        _ => Err(bad_field(task, &field, v, &range)),
                    }
                };
                match name.as_str() {
                    "mean_reward_per_step" | "reward" => float(-MAX_REWARD_PER_STEP, MAX_REWARD_PER_STEP)?,
                    "mean_forward_velocity" | "velocity" => float(-MAX_SPEED, MAX_SPEED)?,
                    "fall_rate_pct" => float(0.0, 100.0)?,
                    "linf" | "l2" => float(0.0, MAX_PERTURBATION)?,
                    "control_steps" => {
                        let steps = crate::options::CONTROL_STEPS;
                        if v.as_u64().is_none_or(|n| n > u64::from(*steps.end())) {
                            return Err(bad_field(task, &field, v, &format!("0..={}", steps.end())));
                        }
                    }
                    "falls" | "safe_mode_entries" => {
                        let cap = fields
                            .get("control_steps")
                            .and_then(Value::as_u64)
                            .unwrap_or(u64::from(*crate::options::CONTROL_STEPS.end()));
                        if v.as_u64().is_none_or(|n| n > cap) {
                            return Err(bad_field(
                                task,
                                &field,
                                v,
                                &format!("0..={cap}, at most the control steps"),
                            ));
                        }
                    }
                    _ => check_record_at(task, &field, v)?,
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

impl Partial {
    /// The digest of this partial ([`Partial::digest`]): FNV-1a of its JSON with `digest`
    /// empty.
    pub fn content_digest(&self) -> Result<String> {
        let unsealed = Partial { digest: String::new(), ..self.clone() };
        let mut d = firmware::digest::Digest::new();
        d.bytes(&serde_json::to_vec(&unsealed)?);
        Ok(format!("{:016x}", d.value()))
    }

    /// This partial with [`Partial::digest`] set.
    pub fn seal(self) -> Result<Self> {
        Ok(Partial { digest: self.content_digest()?, ..self })
    }

    /// Checks what a partial read from a file claims, before anything uses it: the digest
    /// matches, the shard is one of `1..=MAX_SHARDS` shards, the task count is at most
    /// [`MAX_TASKS`], every record's task is below it (at most `tasks` records), the thread
    /// count is one `--threads` takes, and every wall time is finite and not negative.
    pub fn validate(&self) -> Result<()> {
        let digest = self.content_digest()?;
        if self.digest != digest {
            bail!(
                "its digest is {:?}, its content's {digest}: the partial is damaged or was edited (rerun the shard)",
                self.digest
            );
        }
        if self.shards == 0 || self.shards > MAX_SHARDS || self.shard >= self.shards {
            bail!("shard {}/{} is not a shard (I/N with I < N <= {MAX_SHARDS})", self.shard, self.shards);
        }
        if self.tasks > MAX_TASKS {
            return Err(out_of_range("task count", self.tasks, &format!("at most {MAX_TASKS}")));
        }
        if self.records.len() > self.tasks {
            return Err(out_of_range(
                "record count",
                self.records.len(),
                &format!("at most the {} tasks", self.tasks),
            ));
        }
        let threads = crate::options::THREADS;
        if !threads.contains(&self.threads) {
            return Err(out_of_range("thread count", self.threads, &format!("{threads:?}")));
        }
        check_seconds("wall time", self.wall_s)?;
        for r in &self.records {
            if r.task >= self.tasks {
                return Err(out_of_range("task", r.task, &format!("below the {} tasks", self.tasks)));
            }
            check_seconds(&format!("task {}'s wall time", r.task), r.seconds)?;
            check_record(r.task, &r.record)?;
        }
        Ok(())
    }

    /// Writes it into `dir`, or `target/shards/<command>` by default; returns what to print.
    pub fn write_into(&self, dir: Option<&Path>) -> Result<String> {
        let default = crate::workspace::current().scratch("shards").join(&self.command);
        let path = write_partial(dir.unwrap_or(&default), self)?;
        Ok(format!(
            "shard {}/{}: {} of {} tasks -> {}\n",
            self.shard,
            self.shards,
            self.records.len(),
            self.tasks,
            path.display()
        ))
    }
}

/// The artifact digests a partial records: hex per name, `none` for an artifact not used.
pub fn digests<K: Into<String>>(
    named: impl IntoIterator<Item = (K, Option<u64>)>,
) -> BTreeMap<String, String> {
    named.into_iter().map(|(k, d)| (k.into(), d.map_or("none".into(), |d| format!("{d:016x}")))).collect()
}

/// Writes `partial` into `dir` as [`Shard::file_name`] (atomically); returns its path.
pub fn write_partial(dir: &Path, partial: &Partial) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let shard = Shard { index: partial.shard, count: partial.shards };
    let path = dir.join(shard.file_name());
    let text = serde_json::to_string(partial)?;
    crate::image_io::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// The partials in `dirs` (every `shard-*-of-*.json`), read, in path order.
pub fn read_partials(dirs: &[PathBuf]) -> Result<Vec<(PathBuf, Partial)>> {
    let mut files = Vec::new();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).with_context(|| {
            format!(
                "reading the partials folder {} (no shard has written into it: see the shards' logs)",
                dir.display()
            )
        })?;
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("shard-") && name.ends_with(".json") {
                files.push(e.path());
            }
        }
    }
    files.sort();
    if files.is_empty() {
        bail!(
            "no shard-*-of-*.json partials in {}",
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    files.into_iter().map(|f| read_partial(&f).map(|p| (f, p))).collect()
}

/// Reads and checks one partial ([`Partial::validate`]); errors name the file.
pub fn read_partial(f: &Path) -> Result<Partial> {
    let bytes = crate::image_io::read_input(f, crate::image_io::MAX_DATA_BYTES)
        .with_context(|| format!("reading {}", f.display()))?;
    Partial::parse(&bytes).map_err(|e| anyhow::anyhow!("{}: {e:#}", f.display()))
}

impl Partial {
    /// A partial's bytes, checked as [`read_partial`] checks a file: JSON of this format,
    /// then [`Partial::validate`] (counts bounded, figures finite and in range, the seal).
    pub fn parse(bytes: &[u8]) -> Result<Self> {
        let p: Partial = serde_json::from_slice(bytes).context("not a partial result")?;
        if p.format != PARTIAL_FORMAT {
            bail!("format {:?}, this host-sim reads {PARTIAL_FORMAT:?}", p.format);
        }
        p.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(p)
    }
}

/// What the partials of one run add up to.
#[derive(Clone, Debug, PartialEq)]
pub struct Merged {
    /// The command.
    pub command: String,
    /// Its config ([`Partial::config`]).
    pub config: serde_json::Value,
    /// The artifact digests every partial names.
    pub artifacts: BTreeMap<String, String>,
    /// Every task's record, in task order.
    pub records: Vec<serde_json::Value>,
    /// Every task's wall time (s), in task order.
    pub seconds: Vec<f64>,
    /// The longest shard's wall time (s).
    pub wall_s: f64,
    /// Threads over all shards.
    pub threads: usize,
}

/// Which shards of `count` are not among `present`.
pub fn missing(count: u32, present: &[u32]) -> Vec<u32> {
    let present: std::collections::BTreeSet<u32> = present.iter().copied().collect();
    (0..count).filter(|i| !present.contains(i)).collect()
}

/// Shard indices (ascending) as runs of consecutive ones, joined by `sep`: `0-3,5,7-9`, so
/// that 100000 shards are `0-99999`, not a 590 KB line (Slurm's `--array` syntax; the local
/// scripts expand each run with `seq`).
pub fn ranges(shards: &[u32], sep: &str) -> String {
    let mut runs: Vec<(u32, u32)> = Vec::new();
    for &i in shards {
        match runs.last_mut() {
            Some((_, end)) if end.checked_add(1) == Some(i) => *end = i,
            _ => runs.push((i, i)),
        }
    }
    let run = |&(a, b): &(u32, u32)| if a == b { a.to_string() } else { format!("{a}-{b}") };
    runs.iter().map(run).collect::<Vec<_>>().join(sep)
}

/// Checks that `partials` are one run's, all there once, and puts their records together.
/// Refused, naming the file: another command, arguments, code or artifacts than the first;
/// another shard count or task count; a shard twice; a missing shard (named by index); a
/// task recorded twice, by the wrong shard, or not at all.
pub fn merge(partials: &[(PathBuf, Partial)]) -> Result<Merged> {
    let Some((first_path, first)) = partials.first() else { bail!("no partials to merge") };
    let mut seen: BTreeMap<u32, &Path> = BTreeMap::new();
    for (path, p) in partials {
        // An edited or corrupt file: refused before its counts size anything.
        if p.shards == 0 || p.shards > MAX_SHARDS || p.shard >= p.shards {
            bail!(
                "{}: shard {}/{} is not a shard (I/N with I < N <= {MAX_SHARDS})",
                path.display(),
                p.shard,
                p.shards
            );
        }
        let foreign = |what: &str| {
            anyhow::anyhow!(
                "{} is from another run than {}: its {what} differs (a partial from other code, artifacts or \
                 arguments is refused)",
                path.display(),
                first_path.display()
            )
        };
        if p.command != first.command || p.config != first.config {
            return Err(foreign("command or config"));
        }
        if p.code != first.code {
            return Err(foreign(&format!("code ({} against {})", p.code, first.code)));
        }
        if p.artifacts != first.artifacts {
            return Err(foreign("artifact digests"));
        }
        if p.shards != first.shards || p.tasks != first.tasks {
            return Err(foreign("shard or task count"));
        }
        if let Some(other) = seen.insert(p.shard, path) {
            bail!("shard {}/{} appears twice: {} and {}", p.shard, p.shards, other.display(), path.display());
        }
    }
    let present: Vec<u32> = seen.keys().copied().collect();
    let absent = missing(first.shards, &present);
    if !absent.is_empty() {
        bail!(
            "{} of {} shards missing: {} (rerun them: host-sim plan --resume DIR)",
            absent.len(),
            first.shards,
            ranges(&absent, ",")
        );
    }
    let recorded: usize = partials.iter().map(|(_, p)| p.records.len()).sum();
    if recorded != first.tasks {
        bail!(
            "the partials record {recorded} tasks, the run has {}: a partial is incomplete or edited",
            first.tasks
        );
    }
    let mut records: Vec<Option<serde_json::Value>> = vec![None; first.tasks];
    let mut seconds = vec![0.0; first.tasks];
    for (path, p) in partials {
        let shard = Shard { index: p.shard, count: p.shards };
        for r in &p.records {
            let slot = records.get_mut(r.task).filter(|_| shard.owns(r.task));
            let Some(slot) = slot else {
                bail!("{}: task {} is not shard {shard}'s", path.display(), r.task);
            };
            if slot.replace(r.record.clone()).is_some() {
                bail!("{}: task {} recorded twice", path.display(), r.task);
            }
            seconds[r.task] = r.seconds;
        }
    }
    if let Some(t) = records.iter().position(Option::is_none) {
        let owner = Shard { index: (t % first.shards as usize) as u32, count: first.shards };
        bail!("task {t} has no record: shard {owner}'s partial is incomplete");
    }
    Ok(Merged {
        command: first.command.clone(),
        config: first.config.clone(),
        artifacts: first.artifacts.clone(),
        records: records.into_iter().flatten().collect(),
        seconds,
        wall_s: partials.iter().map(|(_, p)| p.wall_s).fold(0.0, f64::max),
        threads: partials.iter().map(|(_, p)| p.threads).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 32's campaign, defect I: consecutive shards are one range in Slurm's `--array`
    /// line, the local scripts' loop and the messages naming missing shards.
    #[test]
    fn runs_of_shards_are_written_as_ranges() {
        assert_eq!(ranges(&[2], ","), "2");
        assert_eq!(ranges(&[0, 1, 2, 3, 5, 7, 8, 9], ","), "0-3,5,7-9");
        assert_eq!(ranges(&[1, 3], " "), "1 3");
        let all: Vec<u32> = (0..MAX_SHARDS).collect();
        assert_eq!(ranges(&all, ","), format!("0-{}", MAX_SHARDS - 1));
        assert_eq!(missing(MAX_SHARDS, &all[1..]), vec![0]);
    }

    #[test]
    fn shard_specs_parse_and_bad_ones_say_why() {
        assert_eq!("2/7".parse::<Shard>(), Ok(Shard { index: 2, count: 7 }));
        assert!("7/7".parse::<Shard>().unwrap_err().contains("counts from 0"));
        assert!("0/0".parse::<Shard>().unwrap_err().contains("1..="));
        assert!("1-4".parse::<Shard>().unwrap_err().contains("I/N"));
        assert!("a/4".parse::<Shard>().unwrap_err().contains("not a number"));
        let s = Shard { index: 1, count: 3 };
        assert_eq!((0..9).filter(|t| s.owns(*t)).collect::<Vec<_>>(), vec![1, 4, 7]);
        assert_eq!(s.file_name(), "shard-1-of-3.json");
    }

    fn partial(shard: u32, shards: u32, tasks: usize) -> (PathBuf, Partial) {
        let s = Shard { index: shard, count: shards };
        let records = (0..tasks)
            .filter(|t| s.owns(*t))
            .map(|task| TaskRecord { task, seconds: 0.5, record: task.into() })
            .collect();
        let p = Partial {
            format: PARTIAL_FORMAT.into(),
            command: "eval".into(),
            config: serde_json::json!({ "robot": "anymal" }),
            code: "c".into(),
            artifacts: BTreeMap::from([("victim".into(), "00ff".into())]),
            shard,
            shards,
            tasks,
            wall_s: 1.0,
            threads: 2,
            records,
            digest: String::new(),
        };
        (PathBuf::from(s.file_name()), p.seal().unwrap())
    }

    /// A one-task partial whose record is `record`, sealed (so only the range checks can
    /// refuse it).
    fn with_record(record: serde_json::Value) -> Partial {
        let (_, mut p) = partial(0, 1, 1);
        p.records[0].record = record;
        p.seal().unwrap()
    }

    #[test]
    fn records_with_figures_no_episode_can_have_are_refused_naming_the_field() {
        let run = serde_json::json!({
            "mean_reward_per_step": 0.11, "mean_forward_velocity": 0.9, "falls": 2,
            "safe_mode_entries": 1, "control_steps": 1000, "trace_digest": 7u64,
        });
        let metrics = serde_json::json!({
            "metrics": {"reward": 0.11, "velocity": 0.9, "fall_rate_pct": 0.2, "linf": 0.05,
                        "l2": 0.2, "safe_mode_entries": 0},
            "trace_digest": 7u64,
        });
        with_record(run.clone()).validate().unwrap();
        with_record(metrics.clone()).validate().unwrap();
        let edit = |base: &serde_json::Value, path: &[&str], v: serde_json::Value| {
            let mut r = base.clone();
            let mut at = &mut r;
            for k in path {
                at = &mut at[*k];
            }
            *at = v;
            r
        };
        let cases: Vec<(serde_json::Value, &str)> = vec![
            (edit(&run, &["mean_reward_per_step"], 49.55e300.into()), "mean_reward_per_step"),
            (edit(&run, &["mean_reward_per_step"], "inf".into()), "mean_reward_per_step"),
            (edit(&run, &["mean_reward_per_step"], "NaN".into()), "mean_reward_per_step"),
            (edit(&run, &["mean_forward_velocity"], "-inf".into()), "mean_forward_velocity"),
            (edit(&run, &["mean_forward_velocity"], 1e308.into()), "mean_forward_velocity"),
            (edit(&run, &["falls"], 1001.into()), "falls"),
            (edit(&run, &["falls"], (-1).into()), "falls"),
            (edit(&run, &["safe_mode_entries"], 5000.into()), "safe_mode_entries"),
            (edit(&run, &["control_steps"], 4_000_000_000u64.into()), "control_steps"),
            (edit(&run, &["control_steps"], 1.5.into()), "control_steps"),
            (edit(&metrics, &["metrics", "reward"], "inf".into()), "metrics.reward"),
            (edit(&metrics, &["metrics", "velocity"], "NaN".into()), "metrics.velocity"),
            (edit(&metrics, &["metrics", "fall_rate_pct"], (-0.5).into()), "metrics.fall_rate_pct"),
            (edit(&metrics, &["metrics", "fall_rate_pct"], 100.5.into()), "metrics.fall_rate_pct"),
            (edit(&metrics, &["metrics", "linf"], (-1.0).into()), "metrics.linf"),
            (edit(&metrics, &["metrics", "l2"], "x".into()), "metrics.l2"),
            (edit(&metrics, &["metrics", "safe_mode_entries"], 400_000.into()), "metrics.safe_mode_entries"),
        ];
        for (record, field) in cases {
            let err = with_record(record.clone()).validate().unwrap_err().to_string();
            assert!(err.contains(&format!("task 0's {field} ")), "{record}: {err}");
            assert!(err.contains("out of range"), "{record}: {err}");
        }
        // Bounds themselves are accepted.
        with_record(edit(&metrics, &["metrics", "fall_rate_pct"], 100.0.into())).validate().unwrap();
        with_record(edit(&run, &["falls"], 1000.into())).validate().unwrap();
    }

    #[test]
    fn a_partial_read_back_is_checked_against_its_digest_and_its_ranges() {
        let (_, good) = partial(1, 3, 10);
        good.validate().unwrap();
        type Edit = fn(&mut Partial);
        let cases: [(&str, Edit, &str); 4] = [
            ("an edited record", |p| p.records[0].record = 49.55.into(), "edited"),
            ("an edited thread count", |p| p.threads = usize::MAX, "edited"),
            ("an edited shard count", |p| p.shards = u32::MAX, "edited"),
            ("an edited wall time", |p| p.wall_s = f64::INFINITY, "edited"),
        ];
        for (what, edit, expect) in cases {
            let mut p = good.clone();
            edit(&mut p);
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(expect), "{what}: {e}");
        }
        // Resealed after the edit (a forger's digest): the ranges still hold.
        let ranged: [(Edit, &str); 8] = [
            (|p| p.threads = usize::MAX, "thread count"),
            (|p| p.threads = 0, "thread count"),
            (|p| p.shards = 0, "not a shard"),
            (|p| p.shards = MAX_SHARDS + 1, "not a shard"),
            (|p| p.tasks = MAX_TASKS + 1, "task count"),
            (|p| p.wall_s = f64::NAN, "wall time"),
            (|p| p.records[0].seconds = -1.0, "task 1's wall time"),
            (|p| p.records[0].task = 10, "task 10 is out of range"),
        ];
        for (edit, expect) in ranged {
            let mut p = good.clone();
            edit(&mut p);
            let e = p.seal().unwrap().validate().unwrap_err().to_string();
            assert!(e.contains(expect), "{expect}: {e}");
        }
    }

    #[test]
    fn partials_on_disk_are_refused_when_edited_damaged_or_not_files() {
        let d = std::env::temp_dir().join(format!("host-sim-partials-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let (_, p) = partial(0, 1, 3);
        let path = write_partial(&d, &p).unwrap();
        assert_eq!(read_partial(&path).unwrap(), p);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replace("\"threads\":2", "\"threads\":18446744073709551615")).unwrap();
        let e = format!("{:#}", read_partials(std::slice::from_ref(&d)).unwrap_err());
        assert!(e.contains("shard-0-of-1.json") && e.contains("edited"), "{e}");
        std::fs::remove_file(&path).unwrap();
        std::fs::create_dir(&path).unwrap();
        let e = format!("{:#}", read_partials(std::slice::from_ref(&d)).unwrap_err());
        assert!(e.contains("not a regular file"), "{e}");
        let e = format!("{:#}", read_partials(&[d.join("absent")]).unwrap_err());
        assert!(e.contains("no shard has written into it"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_missing_duplicated_or_foreign_shard_is_refused_naming_it() {
        let all: Vec<_> = (0..3).map(|i| partial(i, 3, 10)).collect();
        let m = merge(&all).unwrap();
        assert_eq!(m.records, (0..10).map(serde_json::Value::from).collect::<Vec<_>>());
        assert_eq!(m.threads, 6);
        let e = merge(&all[..2]).unwrap_err().to_string();
        assert!(e.contains("1 of 3 shards missing: 2"), "{e}");
        let twice = [all[0].clone(), all[1].clone(), all[1].clone(), all[2].clone()];
        assert!(merge(&twice).unwrap_err().to_string().contains("shard 1/3 appears twice"));
        let mut foreign = all.clone();
        foreign[2].1.code = "other build".into();
        let e = merge(&foreign).unwrap_err().to_string();
        assert!(e.contains("shard-2-of-3.json is from another run") && e.contains("code"), "{e}");
        let mut art = all.clone();
        art[1].1.artifacts.insert("victim".into(), "1234".into());
        assert!(merge(&art).unwrap_err().to_string().contains("artifact digests"));
        let mut config = all.clone();
        config[0].1.config["seed"] = 2.into();
        assert!(merge(&config).unwrap_err().to_string().contains("command or config"));
        let mut short = all.clone();
        short[1].1.records.pop();
        assert!(merge(&short).unwrap_err().to_string().contains("record 9 tasks, the run has 10"));
        let mut stolen = all.clone();
        stolen[0].1.records.push(TaskRecord { task: 1, seconds: 0.0, record: 1.into() });
        stolen[1].1.records.retain(|r| r.task != 4);
        assert!(merge(&stolen).unwrap_err().to_string().contains("task 1 is not shard 0/3's"));
        let mut swapped = all.clone();
        swapped[1].1.records[0].task = 4; // tasks 4, 4, 7: 4 twice, 1 never
        swapped[1].1.records[1].task = 4;
        assert!(merge(&swapped).unwrap_err().to_string().contains("task 4 recorded twice"));
        // Edited counts are refused before they size anything (no panic, no huge allocation).
        for (shard, shards, tasks) in [(0, 0, 10), (3, 3, 10), (0, 3, usize::MAX)] {
            let mut bad = all.clone();
            bad.iter_mut().for_each(|(_, p)| (p.shards, p.tasks) = (shards, tasks));
            bad[0].1.shard = shard;
            assert!(merge(&bad).is_err(), "{shard}/{shards} of {tasks}");
        }
        let mut empty_slot = all;
        empty_slot[2].1.records[0].task = 1; // task 2 -> 1: not shard 2's
        assert!(merge(&empty_slot).is_err());
    }
}
