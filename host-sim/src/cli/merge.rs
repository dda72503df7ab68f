//! `host-sim merge`: the partials of a sharded command, merged into the reports the
//! unsharded command writes. The partials store the command and its options (the lab's
//! config, as JSON); they are read back here, checked as a command typed in is, and each
//! command's own `merge_shards` gets them.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Parser;

use super::paths::CommandPaths;
use super::Cli;
use crate::paths::PathClash;
use crate::shard::{merge, read_partials, Merged, ShardedConfig, SHARDED};

/// `host-sim merge` options.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct MergeOptions {
    /// Folders holding the partials (`shard-I-of-N.json`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
}

/// The partials' options as `T`, checked as a command typed in is: bounds, flags, and no
/// report written over an input. The partials are inputs of the merge too, so a report never
/// replaces one of them (the merge could not be repeated).
fn typed<T>(merged: &Merged, partials: &[(PathBuf, crate::shard::Partial)]) -> Result<T>
where
    T: ShardedConfig + CommandPaths,
{
    let options: T = merged.options()?;
    let mut io = options.paths();
    for (path, _) in partials {
        io.input("a partial being merged", path);
    }
    io.check()
        .map_err(|PathClash(m)| anyhow::anyhow!(m))
        .with_context(|| format!("the partials' `{}` config", merged.command))?;
    Ok(options)
}

/// Runs `host-sim merge`: checks the partials and writes the command's reports where the
/// unsharded command would.
pub fn run(opts: &MergeOptions) -> Result<String> {
    let partials = read_partials(&opts.dirs)?;
    let merged = merge(&partials)?;
    let out = match merged.command.as_str() {
        "eval" => crate::eval::merge_shards(&typed(&merged, &partials)?, &merged)?,
        "run" => crate::run_cmd::merge_shards(&typed(&merged, &partials)?, &merged)?,
        "defend-eval" => crate::defend::eval::merge_shards(&typed(&merged, &partials)?, &merged)?,
        "sweep" => crate::analysis::sweep::merge_shards(&typed(&merged, &partials)?, &merged)?,
        "star-study" => crate::star_study::merge_shards(&typed(&merged, &partials)?, &merged)?,
        "check" => crate::check::merge_shards(&typed(&merged, &partials)?, &merged)?,
        other => bail!("partials of `{other}`: merge reads those of {SHARDED}"),
    };
    Ok(format!(
        "merged {} shards of `host-sim {}` ({} tasks; config {})\n{out}",
        partials.len(),
        merged.command,
        merged.records.len(),
        merged.config
    ))
}

/// `plan`'s check of a command to shard, typed in or stored in `plan.json` (which may have
/// been edited): a command that can be sharded, which leaves `--shard`, `--partials` and
/// `--threads` to the plan, parses as host-sim parses it and passes [`Command::check`]
/// (flags, and no report written over an input), so that no plan is made whose every
/// shard would fail.
pub fn check_planned(command: &[String]) -> Result<()> {
    match command.first().map(String::as_str) {
        Some(c) if crate::shard::plan::SHARDABLE.contains(&c) => {}
        Some(other) => bail!("`{other}` cannot be sharded yet: {SHARDED} can"),
        None => bail!("name the command after `--`, e.g. host-sim plan --shards 8 --dir d --slurm -- eval --robot anymal"),
    }
    if command.iter().any(|a| a == "--shard" || a == "--partials" || a == "--threads") {
        bail!("the planned command takes no --shard, --partials or --threads: the plan adds them (plan --threads N)");
    }
    let cli = Cli::try_parse_from(std::iter::once("host-sim".to_string()).chain(command.iter().cloned()))
        .map_err(|e| anyhow::anyhow!("the planned command: {e}"))?;
    let Some(command) = cli.command else { bail!("the planned command names no subcommand") };
    command.check().context("the planned command")
}
