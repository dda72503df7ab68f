//! `host-sim`: the command-line front end (the commands are [`host_sim::cli`]).

use clap::Parser;

/// Warnings, except the controller's one line per safe-mode entry: batch runs count those
/// (eval notes, `run`'s summary) instead of printing hundreds; `RUST_LOG=warn` shows them.
const DEFAULT_LOG: &str = "warn,firmware::controller=error";

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(DEFAULT_LOG)).init();
    let cli = host_sim::cli::Cli::parse();
    match host_sim::cli::execute(cli.command.unwrap_or(host_sim::cli::DEFAULT_COMMAND)) {
        Ok(text) => {
            print!("{text}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
