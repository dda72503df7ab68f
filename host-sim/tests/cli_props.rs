//! The command line under random arguments: every subcommand's parser, driven with random
//! flags (its own, taken from clap's definition, and unknown ones) and random values
//! (numbers at and around every bound, huge, negative, non-finite, junk text), never
//! panics; whatever it accepts is in the option's stated range; whatever it refuses, and
//! whatever the flag and path checks then refuse, comes with a message naming a flag or a
//! value. Only parsing and checking: no command is run.

use clap::error::ErrorKind;
use clap::{CommandFactory, Parser};
use host_sim::cli::{Cli, Command};
use host_sim::cli_args::{
    ATTACK_STEPS, CONTROL_STEPS, DEMO_TICKS, DISCOUNT, ENVS, EPISODES, EVAL_EPISODES, FIND_FALL,
    HEATMAP_STEPS, ITERATIONS, ITERATION_COUNT, MAX_EPS, MOTION_SECONDS, ROLLOUT_STEPS, THREADS, TIMEOUT_MS,
};
use proptest::prelude::*;
use proptest::sample::Index;

/// Every subcommand's name and long flags (with whether each takes a value).
fn subcommands() -> Vec<(String, Vec<(String, bool)>)> {
    Cli::command()
        .get_subcommands()
        .map(|sc| {
            let flags = sc
                .get_arguments()
                .filter_map(|a| a.get_long().map(|l| (format!("--{l}"), a.get_action().takes_values())))
                .filter(|(l, _)| l != "--help" && l != "--version")
                .collect();
            (sc.get_name().to_string(), flags)
        })
        .collect()
}

/// Values at and around the bounds, and things that are no number at all.
const EDGES: &[&str] = &[
    "0",
    "1",
    "2",
    "9",
    "10",
    "20",
    "99",
    "100",
    "101",
    "255",
    "256",
    "257",
    "400",
    "999",
    "1000",
    "1001",
    "1023",
    "1024",
    "1025",
    "5999",
    "6000",
    "6001",
    "9999",
    "10000",
    "10001",
    "99999",
    "100000",
    "100001",
    "359999",
    "360000",
    "360001",
    "599999",
    "600000",
    "600001",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-1",
    "-0",
    "+3",
    "0x10",
    "1_000",
    "0.0",
    "0.05",
    "0.09",
    "0.1",
    "0.5",
    "0.996",
    "1.0",
    "1.5",
    "60",
    "60.0001",
    "99.9",
    "100.0",
    "100.5",
    "1e-45",
    "1e40",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "",
    " ",
    "  7",
    "abc",
    "none",
    "star",
    "pgd",
    "fgsm",
    "rfgsm-single",
    "pgd-20",
    "pgd-0",
    "pgd-101",
    "eot-pgd-20,none",
    "table",
    "raw",
    "normalised",
    "anymal",
    "aliengo",
    "all",
    "nominal",
    "spot",
    "motion.png",
    "x.png",
    ".png",
    "../x.png",
    "a/b.png",
    "/tmp/x.png",
    "x.json",
    "defense",
    "..",
    ".",
    "a/b",
    "target/cli-props/out",
    "target/cli-props/x.json",
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(EDGES).prop_map(String::from),
        2 => any::<u64>().prop_map(|v| v.to_string()),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        2 => any::<f32>().prop_map(|v| v.to_string()),
        1 => "[ -~]{0,12}",
        1 => "\\PC{0,6}",
    ]
}

/// One argument: a flag of the subcommand (`--flag value`, `--flag=value` or a bare
/// flag), an unknown flag, or a stray value.
#[derive(Clone, Debug)]
enum Arg {
    Known(Index, String, u8),
    Unknown(String),
    Stray(String),
}

fn arg() -> impl Strategy<Value = Arg> {
    prop_oneof![
        8 => (any::<Index>(), value(), 0u8..4).prop_map(|(i, v, form)| Arg::Known(i, v, form)),
        1 => "--[a-z-]{1,12}".prop_map(Arg::Unknown),
        1 => value().prop_map(Arg::Stray),
    ]
}

fn command_line(sub: &(String, Vec<(String, bool)>), args: &[Arg]) -> Vec<String> {
    let mut line = vec!["host-sim".to_string(), sub.0.clone()];
    for a in args {
        match a {
            Arg::Known(i, v, form) if !sub.1.is_empty() => {
                let (flag, takes) = &sub.1[i.index(sub.1.len())];
                match (takes, form) {
                    (true, 0) => line.push(format!("{flag}={v}")),
                    (true, 1) => line.push(flag.clone()), // a value-taking flag without one
                    (true, _) | (false, 3) => line.extend([flag.clone(), v.clone()]),
                    (false, _) => line.push(flag.clone()),
                }
            }
            Arg::Known(..) => {}
            Arg::Unknown(f) => line.push(f.clone()),
            Arg::Stray(v) => line.push(v.clone()),
        }
    }
    line
}

fn within<T: PartialOrd + std::fmt::Debug>(what: &str, v: T, range: &std::ops::RangeInclusive<T>) {
    assert!(range.contains(&v), "{what} = {v:?} accepted outside {range:?}");
}

fn within_opt<T: PartialOrd + std::fmt::Debug + Copy>(
    what: &str,
    v: Option<T>,
    range: &std::ops::RangeInclusive<T>,
) {
    if let Some(v) = v {
        within(what, v, range);
    }
}

fn eps_ok(what: &str, eps: Option<f32>) {
    if let Some(e) = eps {
        assert!(e.is_finite() && (0.0..=MAX_EPS).contains(&e), "{what} = {e} accepted");
    }
}

/// Everything the parser accepted is in its stated range.
fn assert_in_range(cmd: &Command) {
    match cmd {
        Command::Demo { ticks, .. } => within("demo --ticks", *ticks, &DEMO_TICKS),
        Command::Run(o) => {
            episodes_under_attack("run", o.episodes, o.control_steps, o.steps, o.budget.eps);
            within_opt("run --threads", o.threads, &THREADS);
            assert!(firmware::attack::AttackSpec::NAMES.contains(&o.attack.as_str()), "{}", o.attack);
        }
        Command::TrainVictim(o) => {
            trainer("train-victim", o.iterations, o.envs, o.steps, &o.run);
            within("train-victim --gamma", o.gamma, &DISCOUNT);
        }
        Command::TrainStar(o) => {
            trainer("train-star", o.setup.iterations, o.setup.envs, o.setup.steps, &o.run);
            eps_ok("train-star --eps", o.setup.budget.eps);
            within_opt("train-star --lr", o.hyper.lr, &(f32::MIN_POSITIVE..=1.0));
            within_opt("train-star --alpha", o.hyper.alpha, &(0.0..=1.0));
            within_opt("train-star --gamma", o.hyper.gamma, &DISCOUNT);
            within_opt("train-star --lambda", o.hyper.lambda, &DISCOUNT);
            within_opt("train-star --fall-penalty", o.hyper.fall_penalty, &(0.0..=1000.0));
        }
        Command::StarDiagnose(o) => {
            within("star-diagnose --rollouts", o.rollouts, &(1..=1000));
            within_opt("star-diagnose --threads", o.threads, &THREADS);
        }
        Command::CompareCurves(o) => within("compare-curves --smooth", o.smooth, &(1..=1000)),
        Command::Plateau(o) => {
            assert!(o.last > 0.0 && o.last <= 1.0, "plateau --last {} accepted", o.last);
            assert!(o.limits.iter().all(|l| l.pct.is_finite() && l.pct > 0.0), "{:?}", o.limits);
        }
        Command::TrainAdversary(o) => {
            trainer("train-adversary", o.setup.iterations, o.setup.envs, o.setup.steps, &o.run);
            within("train-adversary --realiser-steps", o.realiser_steps, &ATTACK_STEPS);
            eps_ok("train-adversary --eps", o.setup.budget.eps);
        }
        Command::ExportCritic(_) => {}
        Command::Defend(o) => {
            within("defend --iterations", o.iterations, &ITERATIONS);
            within("defend --warmup", o.warmup, &ITERATION_COUNT);
            within("defend --eval-episodes", o.eval_episodes, &EVAL_EPISODES);
            within("defend --eval-steps", o.eval_steps, &CONTROL_STEPS);
            within_opt("defend --envs", o.envs, &ENVS);
            within_opt("defend --steps", o.steps, &ROLLOUT_STEPS);
            within("defend --checkpoint-every", o.run.checkpoint_every, &ITERATION_COUNT);
            within_opt("defend --threads", o.run.threads, &THREADS);
            eps_ok("defend --eps", o.budget.eps);
        }
        Command::DefendEval(o) => {
            paired("defend-eval", &o.runs);
            eps_ok("defend-eval --eps", o.budget.eps);
            host_sim::paths::plain_file_name(&o.stem).unwrap();
        }
        Command::Eval(o) => {
            paired("eval", &o.runs);
            eps_ok("eval --eps", o.budget.eps);
        }
        Command::StarStudy(o) => {
            paired("star-study", &o.runs);
            eps_ok("star-study --eps", o.budget.eps);
        }
        Command::Pil(o) => {
            episodes_under_attack("pil", o.episodes, o.control_steps, o.steps, o.budget.eps);
            within("pil --timeout-ms", o.timeout_ms, &TIMEOUT_MS);
        }
        Command::Heatmap(o) => {
            within("heatmap --steps", o.steps, &HEATMAP_STEPS);
            eps_ok("heatmap --eps", o.budget.eps);
        }
        Command::Motion(o) => {
            within("motion --seconds", o.seconds, &MOTION_SECONDS);
            within_opt("motion --find-fall", o.find_fall, &FIND_FALL);
            eps_ok("motion --eps", o.budget.eps);
            host_sim::paths::png_file_name(&o.file).unwrap();
        }
        Command::Sweep(o) => {
            paired("sweep", &o.runs);
            for e in &o.eps {
                assert!(e.is_finite() && *e > 0.0 && *e <= MAX_EPS, "sweep --eps {e} accepted");
            }
        }
        Command::Plant(o) => paired("plant", &o.runs),
        Command::Monitor(o) => {
            paired("monitor", &o.runs);
            eps_ok("monitor --eps", o.budget.eps);
        }
        Command::Certify(o) => {
            within("certify --episodes", o.episodes, &EPISODES);
            within("certify --control-steps", o.control_steps, &CONTROL_STEPS);
            within_opt("certify --threads", o.threads, &THREADS);
            within("certify --every", o.every, &host_sim::certify::EVERY);
            within("certify --restarts", o.restarts, &host_sim::certify::RESTARTS);
            assert!(o.delta.is_finite() && o.delta > 0.0, "certify --delta {} accepted", o.delta);
        }
        Command::Report(o) => within("report --control-steps", o.control_steps, &CONTROL_STEPS),
        Command::Reproduce(o) => within_opt("reproduce --threads", o.threads, &THREADS),
        Command::Check(o) => within_opt("check --threads", o.threads, &THREADS),
        Command::Wcet { .. }
        | Command::Import(_)
        | Command::ExportPolicy(_)
        | Command::Act(_)
        | Command::Plan(_)
        | Command::Merge(_)
        | Command::Serve => {}
    }
}

/// An episode count and length, an iterative attack's steps and the budget (`run`, `pil`).
fn episodes_under_attack(
    what: &str,
    episodes: u32,
    control_steps: u32,
    steps: Option<u32>,
    eps: Option<f32>,
) {
    within(&format!("{what} --episodes"), episodes, &EPISODES);
    within(&format!("{what} --control-steps"), control_steps, &CONTROL_STEPS);
    within_opt(&format!("{what} --steps"), steps, &ATTACK_STEPS);
    eps_ok(&format!("{what} --eps"), eps);
}

/// A trainer's iteration count, rollout size, checkpoint period and threads.
fn trainer(what: &str, iterations: u64, envs: usize, steps: usize, run: &host_sim::cli_args::TrainerRunArgs) {
    within(&format!("{what} --iterations"), iterations, &ITERATIONS);
    within(&format!("{what} --envs"), envs, &ENVS);
    within(&format!("{what} --steps"), steps, &ROLLOUT_STEPS);
    within(&format!("{what} --checkpoint-every"), run.checkpoint_every, &ITERATION_COUNT);
    within_opt(&format!("{what} --threads"), run.threads, &THREADS);
}

fn paired(what: &str, r: &host_sim::cli_args::PairedRunsArgs) {
    within(&format!("{what} --episodes"), r.episodes, &EPISODES);
    within(&format!("{what} --control-steps"), r.control_steps, &CONTROL_STEPS);
    within_opt(&format!("{what} --threads"), r.threads, &THREADS);
}

/// A refusal says why: a non-empty message that names a flag or quotes a value.
fn assert_says_why(line: &[String], message: &str) {
    assert!(!message.trim().is_empty(), "{line:?}: empty message");
    assert!(message.contains("--") || message.contains('\''), "{line:?}: names no flag or value: {message}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 768, ..ProptestConfig::default() })]

    #[test]
    fn random_command_lines_parse_in_range_or_say_why(sub in any::<Index>(), args in prop::collection::vec(arg(), 0..8)) {
        let subs = subcommands();
        let sub = &subs[sub.index(subs.len())];
        let line = command_line(sub, &args);
        match Cli::try_parse_from(&line) {
            Ok(cli) => {
                let cmd = cli.command.expect("a subcommand was given");
                assert_in_range(&cmd);
                // The flag and path checks that `execute` runs first: they read no more than
                // file metadata and must not panic either.
                if let Err(e) = cmd.check() {
                    assert_says_why(&line, &format!("{e:#}"));
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {}
            Err(e) => assert_says_why(&line, &e.to_string()),
        }
    }
}

/// Parses `args` after `host-sim`; the error text when refused.
fn refused(args: &[&str]) -> String {
    let line: Vec<&str> = std::iter::once("host-sim").chain(args.iter().copied()).collect();
    match Cli::try_parse_from(&line) {
        Ok(cli) => match cli.command.expect("subcommand").check_flags() {
            Ok(()) => panic!("{args:?} accepted"),
            Err(e) => format!("{e:#}"),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_subcommand_is_driven() {
    let names: Vec<String> = subcommands().into_iter().map(|s| s.0).collect();
    for name in [
        "demo",
        "run",
        "train-victim",
        "train-star",
        "defend",
        "defend-eval",
        "eval",
        "star-study",
        "pil",
        "serve",
        "heatmap",
        "motion",
        "sweep",
        "plant",
        "certify",
        "report",
        "reproduce",
        "check",
        "wcet",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} missing from {names:?}");
    }
}

#[test]
fn hour_long_runs_and_huge_thread_pools_are_refused_with_the_range() {
    let e = refused(&["run", "--robot", "anymal", "--attack", "pgd", "--steps", "4294967295"]);
    assert!(e.contains("--steps") && e.contains("1..=100"), "{e}");
    let e = refused(&["run", "--robot", "anymal", "--threads", "100000"]);
    assert!(e.contains("--threads") && e.contains("1..=256"), "{e}");
    let e = refused(&["eval", "--threads", "0"]);
    assert!(e.contains("--threads"), "{e}");
    let e = refused(&["train-victim", "--robot", "anymal", "--iterations", "18446744073709551615"]);
    assert!(e.contains("--iterations") && e.contains("1..=100000"), "{e}");
    let e = refused(&["train-star", "--robot", "anymal", "--envs", "100000"]);
    assert!(e.contains("--envs") && e.contains("1..=1024"), "{e}");
    let e = refused(&["pil", "--robot", "anymal", "--timeout-ms", "0"]);
    assert!(e.contains("--timeout-ms"), "{e}");
    let e = refused(&["motion", "--seconds", "1e9"]);
    assert!(e.contains("--seconds") && e.contains("[0.1, 60]"), "{e}");
}

#[test]
fn unknown_motor_model_is_refused_with_the_choices() {
    for cmd in ["run", "plant"] {
        let e = refused(&[cmd, "--robot", "anymal", "--actuator", "hydraulic"]);
        assert!(e.contains("--actuator") && e.contains("ideal, dc-motor"), "{cmd}: {e}");
    }
}

#[test]
fn zero_size_runs_are_refused() {
    for args in [
        &["run", "--robot", "anymal", "--episodes", "0"][..],
        &["run", "--robot", "anymal", "--control-steps", "0"],
        &["heatmap", "--steps", "0"],
        &["motion", "--seconds", "0"],
        &["motion", "--find-fall", "0"],
        &["sweep", "--episodes", "0"],
        &["sweep", "--control-steps", "0"],
        &["plant", "--episodes", "0"],
        &["pil", "--robot", "anymal", "--episodes", "0"],
        &["pil", "--robot", "anymal", "--control-steps", "0"],
        &["eval", "--episodes", "0"],
        &["defend", "--robot", "anymal", "--eval-steps", "0"],
        &["train-victim", "--robot", "anymal", "--envs", "0"],
    ] {
        let e = refused(args);
        assert!(e.contains(args[args.len() - 2]), "{args:?}: {e}");
    }
}

#[test]
fn flags_that_would_do_nothing_are_refused_with_the_reason() {
    let e = refused(&["run", "--robot", "anymal", "--eps", "0.1"]);
    assert!(e.contains("--eps") && e.contains("none"), "{e}");
    let e = refused(&["run", "--robot", "anymal", "--eps-unit", "raw"]);
    assert!(e.contains("--eps-unit"), "{e}");
    let e = refused(&["run", "--robot", "anymal", "--attack", "pgd", "--mask", "m.img"]);
    assert!(e.contains("--mask") && e.contains("star"), "{e}");
    let e = refused(&["run", "--robot", "anymal", "--attack", "fgsm", "--steps", "5"]);
    assert!(e.contains("--steps") && e.contains("single-step"), "{e}");
    let e = refused(&["pil", "--robot", "anymal", "--attack", "pgd-20", "--steps", "5"]);
    assert!(e.contains("--steps"), "{e}");
    let e = refused(&["pil", "--robot", "anymal", "--attack", "none", "--eps", "0.1"]);
    assert!(e.contains("--eps"), "{e}");
    let e = refused(&["pil", "--robot", "anymal", "--attack", "pgd,fgsm", "--mask", "m.img"]);
    assert!(e.contains("--mask"), "{e}");
    for args in [
        &["train-victim", "--robot", "anymal", "--resume", "c.bin", "--envs", "4"][..],
        &["train-star", "--robot", "anymal", "--resume", "c.bin", "--seed", "4"],
        &["train-star", "--robot", "anymal", "--resume", "c.bin", "--eps", "0.1"],
        &["defend", "--robot", "anymal", "--resume", "c.bin", "--mask", "m.img"],
        &["defend", "--robot", "anymal", "--resume", "c.bin", "--eps-unit", "raw"],
    ] {
        let e = refused(args);
        assert!(e.contains(args[args.len() - 2]) && e.contains("--resume"), "{args:?}: {e}");
    }
    let e = refused(&["motion", "--episode", "3", "--find-fall", "5"]);
    assert!(e.contains("--find-fall") && e.contains("--episode"), "{e}");
    // The defaults and the flags in their context are accepted.
    for ok in [
        &["run", "--robot", "anymal"][..],
        &["run", "--robot", "anymal", "--attack", "pgd", "--steps", "20", "--eps", "0.1"],
        &["run", "--robot", "anymal", "--attack", "star", "--mask", "m.img"],
        &["pil", "--robot", "anymal", "--attack", "pgd-20,fgsm,pgd", "--steps", "5"],
        &["pil", "--robot", "anymal", "--attack", "table"],
    ] {
        let line: Vec<&str> = std::iter::once("host-sim").chain(ok.iter().copied()).collect();
        let cmd = Cli::try_parse_from(&line).unwrap_or_else(|e| panic!("{ok:?}: {e}")).command.unwrap();
        cmd.check_flags().unwrap_or_else(|e| panic!("{ok:?}: {e:#}"));
    }
}

#[test]
fn output_file_names_stay_inside_the_output_folder() {
    for bad in ["../x.png", "a/b.png", "/tmp/x.png", "..", "x.json", ".png"] {
        let e = refused(&["motion", "--file", bad]);
        assert!(e.contains("--file") && e.contains(bad), "{bad}: {e}");
    }
    for bad in ["../defense", "a/b", "/tmp/d", "..", "."] {
        let e = refused(&["defend-eval", "--robot", "anymal", "--stem", bad]);
        assert!(e.contains("--stem"), "{bad}: {e}");
    }
}
