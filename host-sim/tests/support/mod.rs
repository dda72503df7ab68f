//! What several integration tests share (each test uses a subset).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Output};
use std::time::{Duration, Instant};

/// Waits for `child` at most `limit` and returns its output; past that, kills it and fails
/// the test naming `what`, so a command that blocks fails its test instead of hanging CI.
pub fn output_within(mut child: Child, limit: Duration, what: &str) -> Output {
    let started = Instant::now();
    while child.try_wait().unwrap_or_else(|e| panic!("{e}")).is_none() {
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not end in {} s", limit.as_secs());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap_or_else(|e| panic!("{e}"))
}

/// A fresh, empty folder for this test binary's `name`d case, under the system's temp folder.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "host-sim-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// Runs `host-sim ARGS` in this process, through the checks `execute` makes; what it prints.
pub fn host_sim_in_process(args: &[&str]) -> anyhow::Result<String> {
    use clap::Parser;
    let line: Vec<&str> = std::iter::once("host-sim").chain(args.iter().copied()).collect();
    let cli = host_sim::cli::Cli::try_parse_from(&line)?;
    host_sim::cli::execute(cli.command.expect("a subcommand"), &line.join(" "))
}

/// The workspace root (robots/, results/, tests/fixtures/).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Imports the legged_gym fixture (`tests/fixtures/legged_gym/policy.import.toml`) as
/// `dir/legged_gym.img`, a user's policy, through `host-sim import`; returns its path.
pub fn import_legged_gym(dir: &Path) -> PathBuf {
    let image = dir.join("legged_gym.img");
    let spec = workspace_root().join("tests/fixtures/legged_gym/policy.import.toml");
    host_sim_in_process(&["import", &spec.display().to_string(), "--out", &image.display().to_string()])
        .unwrap_or_else(|e| panic!("{e:#}"));
    image
}
