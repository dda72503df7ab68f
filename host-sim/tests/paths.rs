//! No command overwrites one of its inputs or writes two outputs to one file: the paths of
//! a command line are checked (after canonicalisation) before anything runs, and the
//! refusal names both paths. Only the refused commands are executed (they stop before
//! running); the accepted ones are only checked.

use std::path::{Path, PathBuf};

use clap::Parser;
use host_sim::cli::{execute, Cli, Command};

mod support;
use support::temp_dir;

fn parse(args: &[&str]) -> Command {
    let line: Vec<&str> = std::iter::once("host-sim").chain(args.iter().copied()).collect();
    Cli::try_parse_from(&line).unwrap_or_else(|e| panic!("{args:?}: {e}")).command.unwrap()
}

fn refusal(args: &[&str]) -> String {
    match parse(args).check() {
        Ok(()) => panic!("{args:?} accepted"),
        Err(e) => format!("{e:#}"),
    }
}

/// A shipped victim image copied to `dir`.
fn victim_copy(dir: &Path) -> (PathBuf, Vec<u8>) {
    let shipped = host_sim::workspace::root().join("robots/anymal/victim.img");
    let bytes = std::fs::read(shipped).unwrap();
    let path = dir.join("victim.img");
    std::fs::write(&path, &bytes).unwrap();
    (path, bytes)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn run_json_onto_the_policy_file_is_refused_and_the_weights_kept() {
    let dir = temp_dir("policy");
    let (policy, bytes) = victim_copy(&dir);
    let cmd = parse(&["run", "--robot", "anymal", "--policy", s(&policy), "--json", s(&policy), "--quiet"]);
    let e = format!("{:#}", execute(cmd, "").unwrap_err());
    assert!(e.contains("--json") && e.contains("--policy") && e.contains("overwrite"), "{e}");
    assert_eq!(std::fs::read(&policy).unwrap(), bytes, "the weights image was changed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_output_reaching_the_policy_through_dot_dot_or_links_is_refused() {
    let dir = temp_dir("aliases");
    let (policy, bytes) = victim_copy(&dir);
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let dotted = dir.join("sub/../victim.img");
    let e = refusal(&["run", "--robot", "anymal", "--policy", s(&policy), "--trace", s(&dotted)]);
    assert!(e.contains("--trace") && e.contains("--policy"), "{e}");
    #[cfg(unix)]
    {
        let link = dir.join("link.img");
        std::os::unix::fs::symlink(&policy, &link).unwrap();
        let e = refusal(&["run", "--robot", "anymal", "--policy", s(&link), "--json", s(&policy)]);
        assert!(e.contains("--json"), "{e}");
        let hard = dir.join("hard.img");
        std::fs::hard_link(&policy, &hard).unwrap();
        let e = refusal(&["run", "--robot", "anymal", "--policy", s(&hard), "--json", s(&policy)]);
        assert!(e.contains("--json"), "{e}");
    }
    let e = refusal(&[
        "run",
        "--robot",
        "anymal",
        "--attack",
        "star",
        "--mask",
        s(&policy),
        "--json",
        s(&policy),
    ]);
    assert!(e.contains("--mask"), "{e}");
    assert_eq!(std::fs::read(&policy).unwrap(), bytes);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_trace_and_json_naming_one_file_are_refused() {
    let dir = temp_dir("trace-json");
    let out = dir.join("out.txt");
    let e = refusal(&["run", "--robot", "anymal", "--trace", s(&out), "--json", s(&dir.join("./out.txt"))]);
    assert!(e.contains("--trace") && e.contains("--json") && e.contains("same file"), "{e}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trainers_may_resume_in_place_but_not_write_over_other_inputs() {
    let dir = temp_dir("trainers");
    let out = s(&dir);
    let ckpt = dir.join("checkpoint.bin");
    parse(&["train-victim", "--robot", "anymal", "--resume", s(&ckpt), "--out", out]).check().unwrap();
    parse(&["train-star", "--robot", "anymal", "--resume", s(&ckpt), "--out", out]).check().unwrap();
    parse(&["defend", "--robot", "anymal", "--resume", s(&ckpt), "--out", out]).check().unwrap();
    let e =
        refusal(&["train-victim", "--robot", "anymal", "--resume", s(&dir.join("curve.csv")), "--out", out]);
    assert!(e.contains("curve.csv") && e.contains("--resume"), "{e}");
    let e = refusal(&["train-star", "--robot", "anymal", "--victim", s(&dir.join("mask.img")), "--out", out]);
    assert!(e.contains("mask.img") && e.contains("--victim"), "{e}");
    let e = refusal(&["defend", "--robot", "anymal", "--mask", s(&dir.join("defended.img")), "--out", out]);
    assert!(e.contains("--mask"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn defend_into_the_shipped_training_folder_is_refused() {
    // Its checkpoint.bin would replace the shipped PPO checkpoint it starts from.
    let training = host_sim::workspace::root().join("robots/anymal/training");
    let e = refusal(&["defend", "--robot", "anymal", "--out", s(&training)]);
    assert!(e.contains("checkpoint.bin") && e.contains("shipped PPO checkpoint"), "{e}");
}

#[test]
fn eval_and_analysis_outputs_are_checked_too() {
    let dir = temp_dir("eval");
    let out = s(&dir);
    let e = refusal(&["eval", "--robot", "anymal", "--out", out, "--json", s(&dir.join("attacks_raw.json"))]);
    assert!(e.contains("--json") && e.contains("attacks_raw.json"), "{e}");
    let (victim, _) = victim_copy(&dir);
    let e = refusal(&["eval", "--robot", "anymal", "--victim", s(&victim), "--json", s(&victim)]);
    assert!(e.contains("--victim"), "{e}");
    let e = refusal(&[
        "defend-eval",
        "--robot",
        "anymal",
        "--defended",
        s(&dir.join("d.json")),
        "--stem",
        "d",
        "--out",
        out,
    ]);
    assert!(e.contains("--defended"), "{e}");
    parse(&["motion", "--file", "victim.png", "--out", out]).check().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reproduce_into_the_robots_folder_and_wcet_onto_a_board_image_are_refused() {
    let root = host_sim::workspace::root();
    let e = refusal(&["reproduce", "--out", s(&root.join("robots"))]);
    assert!(e.contains("robot folder"), "{e}");
    let e = refusal(&["reproduce", "--robot", "anymal", "--out", s(&root.join("robots/anymal"))]);
    assert!(e.contains("robot folder"), "{e}");
    let e = refusal(&["wcet", "--json", s(&root.join("target/board-qemu-images/victim.img"))]);
    assert!(e.contains("--json") && e.contains("victim.img"), "{e}");
}

#[test]
fn certify_into_the_folder_of_its_policy_is_refused_where_a_name_clashes() {
    let dir = temp_dir("certify");
    let (policy, bytes) = victim_copy(&dir);
    let clash = dir.join("certify.json");
    std::fs::rename(&policy, &clash).unwrap();
    let cmd = parse(&["certify", "--robot", "anymal", "--policy", s(&clash), "--out", s(&dir)]);
    let e = format!("{:#}", execute(cmd, "").unwrap_err());
    assert!(e.contains("--out") && e.contains("--policy"), "{e}");
    assert_eq!(std::fs::read(&clash).unwrap(), bytes, "the weights image was changed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_documented_command_lines_pass_the_checks() {
    for args in [
        &["run", "--robot", "anymal", "--policy", "nominal", "--episodes", "10", "--json", "run.json"][..],
        &[
            "run",
            "--robot",
            "aliengo",
            "--policy",
            "victim.img",
            "--attack",
            "pgd",
            "--steps",
            "10",
            "--trace",
            "trace.csv",
            "--json",
            "run.json",
        ],
        &["eval"],
        &["eval", "--robot", "anymal", "--json", "eval.json"],
        &["star-study"],
        &[
            "train-victim",
            "--robot",
            "anymal",
            "--iterations",
            "800",
            "--resume",
            "target/train-anymal/checkpoint.bin",
            "--out",
            "target/train-anymal",
        ],
        &["train-star", "--robot", "anymal"],
        &["defend", "--robot", "aliengo", "--out", "target/defend-aliengo"],
        &["defend-eval", "--robot", "anymal"],
        &["heatmap"],
        &["motion", "--robot", "aliengo", "--eps", "0.1", "--find-fall", "20", "--file", "motion_fall.png"],
        &["sweep"],
        &["plant", "--robot", "aliengo", "--actuator", "ideal"],
        &["certify", "--robot", "aliengo"],
        &["report", "--robot", "anymal"],
        &["pil", "--robot", "anymal", "--attack", "star", "--episodes", "5", "--json", "pil.json"],
        &["reproduce"],
        &["wcet", "--json", "wcet.json"],
        &["demo"],
    ] {
        parse(args).check().unwrap_or_else(|e| panic!("{args:?}: {e:#}"));
    }
}

/// What ships is never an output, even for a command that does not read it (issue 32's
/// campaign: `run --json robots/anymal/victim.img` with the nominal policy replaced it).
#[test]
fn no_output_replaces_a_shipped_artifact() {
    let root = host_sim::workspace::root();
    for shipped in
        ["robots/anymal/victim.img", "robots/aliengo/mask.img", "robots/anymal/training/star_curve.csv"]
    {
        let e = refusal(&["run", "--robot", "anymal", "--json", s(&root.join(shipped))]);
        assert!(e.contains("shipped artifact"), "{shipped}: {e}");
    }
}

/// Runs the built `host-sim ARGS` with at most 2 GB of address space, killed after 60 s:
/// an input read that waits (a FIFO) or never ends (`/dev/zero`) fails the test instead of
/// hanging it or eating the machine's memory.
fn host_sim_in_time(args: &[&str]) -> std::process::Output {
    let child = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_host-sim"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    support::output_within(child, std::time::Duration::from_secs(60), &format!("host-sim {}", args.join(" ")))
}

/// Issue 32's campaign, defects F and G: `run --sensors FILE` and `act --obs FILE` read
/// through the input guard every other input takes, so a FIFO is refused at once (it hung,
/// waiting for a writer) and `/dev/zero` is refused (it was read until memory ran out).
#[test]
fn sensors_and_obs_files_that_are_not_regular_files_are_refused_at_once() {
    let dir = temp_dir("special-inputs");
    let (policy, _) = victim_copy(&dir);
    let fifo = dir.join("fifo");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|st| st.success()));
    let run = |sensors: &str| -> Vec<String> {
        ["run", "--robot", "anymal", "--control-steps", "10", "--threads", "1", "--episodes", "1", "--quiet"]
            .iter()
            .map(|a| a.to_string())
            .chain(["--sensors".to_string(), sensors.to_string()])
            .collect()
    };
    let act = |obs: &str| -> Vec<String> {
        ["act", s(&policy), "--obs", obs].iter().map(|a| a.to_string()).collect()
    };
    for args in [run(s(&fifo)), run("/dev/zero"), act(s(&fifo)), act("/dev/zero")] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = host_sim_in_time(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 32's campaign, defect A: `--json /dev/stdout` (and `/proc/self/fd/1`) with stdout a
/// pipe, the CI idiom `host-sim run --json /dev/stdout | jq`, writes the report through
/// into the pipe (image_io::WriteTarget::Through) instead of failing with "No such file".
#[test]
fn json_to_dev_stdout_writes_through_into_a_pipe() {
    for out in ["/dev/stdout", "/proc/self/fd/1"] {
        let args = [
            "run",
            "--robot",
            "anymal",
            "--control-steps",
            "10",
            "--threads",
            "1",
            "--episodes",
            "1",
            "--quiet",
        ];
        let o = host_sim_in_time(&[&args[..], &["--json", out]].concat());
        let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert_eq!(o.status.code(), Some(0), "--json {out}: {stderr}");
        let start = stdout.find('{').unwrap_or_else(|| panic!("--json {out}: no report in {stdout}"));
        let end = stdout.rfind('}').unwrap_or_else(|| panic!("--json {out}: no report in {stdout}"));
        let report: serde_json::Value = serde_json::from_str(&stdout[start..=end])
            .unwrap_or_else(|e| panic!("--json {out}: {e}: {stdout}"));
        assert!(report.is_object(), "--json {out}: {stdout}");
    }
}

/// Issue 32's campaign, defect K: an error whose type shows its cause in its message and
/// also returns it as its source printed the cause twice; the binary prints it once.
#[test]
fn an_error_prints_its_cause_once() {
    let dir = temp_dir("cause-once");
    let fifo = dir.join("fifo");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|st| st.success()));
    let missing = dir.join("nospec.toml");
    let out = dir.join("tvr");
    for (args, cause) in [
        (vec!["check", s(&missing)], "No such file or directory"),
        (
            vec![
                "train-victim",
                "--robot",
                "anymal",
                "--iterations",
                "1",
                "--resume",
                s(&fifo),
                "--out",
                s(&out),
            ],
            "not a regular file",
        ),
    ] {
        let o = host_sim_in_time(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}: {err}");
        assert_eq!(err.matches(cause).count(), 1, "{args:?}: {err}");
    }
    // The chain is still printed where a cause adds something.
    let e = anyhow::anyhow!("inner cause").context("outer");
    assert_eq!(host_sim::cli::error_text(&e), "outer: inner cause");
    let _ = std::fs::remove_dir_all(&dir);
}
