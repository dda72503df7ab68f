//! `host-sim merge`: the partials of a sharded command, merged into the reports the
//! unsharded command writes. The partials store their command line; it is parsed here, by
//! the same parser and checks as a command typed in, and each command's own
//! `merge_shards` gets the typed options.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Parser;

use super::{Cli, Command};
use crate::paths::PathClash;
use crate::shard::{merge, read_partials, SHARDED};

/// `host-sim merge` options.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct MergeOptions {
    /// Folders holding the partials (`shard-I-of-N.json`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
}

/// Parses a stored command line (`command` and its `args`) as the binary would.
pub fn parse_stored(command: &str, args: &[String]) -> Result<Command> {
    let argv = ["host-sim", command].into_iter().map(String::from).chain(args.iter().cloned());
    let cli = Cli::try_parse_from(argv).with_context(|| format!("the partials' {command} arguments"))?;
    cli.command.context("the partials name no command")
}

/// Runs `host-sim merge`: checks the partials and writes the command's reports where the
/// unsharded command would.
pub fn run(opts: &MergeOptions) -> Result<String> {
    let partials = read_partials(&opts.dirs)?;
    let merged = merge(&partials)?;
    // The stored command line goes through the checks of a command typed in: flags, and no
    // report written over an input. The partials are inputs of the merge too, so a report
    // never replaces one of them (the merge could not be repeated).
    let command = parse_stored(&merged.command, &merged.args)?;
    let mut io = command.paths();
    for (path, _) in &partials {
        io.input("a partial being merged", path);
    }
    command.check_flags().and_then(|()| io.check().map_err(|PathClash(m)| anyhow::anyhow!(m))).with_context(
        || format!("the partials' command line (host-sim {} {})", merged.command, merged.args.join(" ")),
    )?;
    let out = match &command {
        Command::Eval(o) => crate::eval::merge_shards(&o.options(), &merged)?,
        Command::Run(o) => crate::run_cmd::merge_shards(&o.options(), &merged)?,
        Command::DefendEval(o) => crate::defend::eval::merge_shards(&o.options(), &merged)?,
        Command::Sweep(o) => crate::analysis::sweep::merge_shards(&o.options(), &merged)?,
        Command::StarStudy(o) => crate::star_study::merge_shards(&o.options(), &merged)?,
        Command::Check(o) => crate::check::merge_shards(&o.options(), &merged)?,
        _ => bail!("partials of `{}`: merge reads those of {SHARDED}", merged.command),
    };
    Ok(format!(
        "merged {} shards of `host-sim {} {}` ({} tasks)\n{out}",
        partials.len(),
        merged.command,
        merged.args.join(" "),
        merged.records.len()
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
