//! `host-sim`: the command-line front end (the commands are [`host_sim::cli`]).

use clap::Parser;

/// Warnings, except the controller's one line per safe-mode entry: batch runs count those
/// (eval notes, `run`'s summary) instead of printing hundreds; `RUST_LOG=warn` shows them.
const DEFAULT_LOG: &str = "warn,firmware::controller=error";

/// The checkout the commands read and write: `HOST_SIM_ROOT` if set, else the one around
/// the current folder, else the one this program was built from (so it runs from any folder).
fn workspace() -> host_sim::workspace::Workspace {
    use host_sim::workspace::Workspace;
    if let Some(root) = std::env::var_os("HOST_SIM_ROOT") {
        return Workspace::at(root);
    }
    let built_in = || {
        Workspace::at(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap_or(std::path::Path::new(".")),
        )
    };
    std::env::current_dir().ok().and_then(|d| Workspace::find_from(&d)).unwrap_or_else(built_in)
}

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(DEFAULT_LOG)).init();
    host_sim::workspace::init(workspace());
    let cli = host_sim::cli::Cli::parse();
    let command = cli.command.unwrap_or(host_sim::cli::DEFAULT_COMMAND);
    // `check` is a CI gate: 1 means an assertion failed, 2 that the spec or an input is bad;
    // `merge`, which may conclude a gate, exits the same way (any error of its own is a bad
    // input: a partial, the spec or an artifact).
    let is_check = matches!(command, host_sim::cli::Command::Check(_) | host_sim::cli::Command::Merge(_));
    // What the trainers' manifests record as their `command`: argv, as given.
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    match host_sim::cli::execute(command, &command_line) {
        Ok(text) => {
            print!("{text}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => match e.downcast_ref::<host_sim::check::Failed>() {
            Some(failed) => {
                print!("{}", failed.summary);
                std::process::ExitCode::from(1)
            }
            None => {
                eprintln!("error: {}", host_sim::cli::error_text(&e));
                std::process::ExitCode::from(if is_check { 2 } else { 1 })
            }
        },
    }
}
