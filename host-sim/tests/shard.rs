//! Sharded runs (issue 20): `--shard I/N` then `merge` writes the unsharded command's reports
//! byte for byte, apart from the wall-time and thread lines: eval for N = 1, 2, 3 and 7, run
//! for 2, 3 and 7, defend-eval, sweep and star-study for 3, and check (its report and its
//! verdict) for 2 and 3. Missing, duplicated and foreign partials are refused by name;
//! `plan` writes a Slurm array, a local runner that gives the same reports, and an Indexed
//! Job manifest of the right structure.

use std::path::Path;
use std::process::Command;

mod support;
use support::temp_dir;

const HOST_SIM: &str = env!("CARGO_BIN_EXE_host-sim");

fn host_sim(args: &[&str]) -> String {
    let out = Command::new(HOST_SIM).args(args).output().unwrap_or_else(|e| panic!("{e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "host-sim {}: {text}", args.join(" "));
    text
}

fn host_sim_fails(args: &[&str]) -> String {
    let out = Command::new(HOST_SIM).args(args).output().unwrap_or_else(|e| panic!("{e}"));
    assert!(!out.status.success(), "host-sim {} succeeded", args.join(" "));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A file's lines without those that give wall time, threads or a rate per wall second (the
/// only ones allowed to differ between a sharded and an unsharded run).
fn stable_lines(path: &Path) -> Vec<String> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let Ok(text) = String::from_utf8(bytes.clone()) else {
        return vec![format!("{bytes:?}")]; // a figure: every byte
    };
    let timing = |l: &str| l.contains("wall") || l.contains("threads") || l.contains("per_s");
    text.lines().filter(|l| !timing(l)).map(String::from).collect()
}

fn assert_same_reports(reference: &Path, merged: &Path) {
    let mut names: Vec<_> = std::fs::read_dir(reference).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert!(!names.is_empty());
    for name in names {
        let (a, b) = (reference.join(&name), merged.join(&name));
        assert_eq!(stable_lines(&a), stable_lines(&b), "{} differs from the unsharded run", b.display());
    }
}

const EVAL: &str = "--robot anymal --eps-unit raw --episodes 2 --control-steps 10 --quiet --out";

#[test]
fn merged_eval_shards_equal_the_unsharded_eval_for_1_2_3_and_7_shards() {
    let dir = temp_dir("eval");
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    host_sim(&[&["eval"][..], &words(EVAL)[..], &[out_s]].concat());
    let reference = dir.join("reference");
    std::fs::rename(&out, &reference).unwrap();
    for n in [1u32, 2, 3, 7] {
        let parts = dir.join(format!("parts-{n}"));
        for i in 0..n {
            let shard = format!("{i}/{n}");
            host_sim(
                &[
                    &["eval"][..],
                    &words(EVAL)[..],
                    &[out_s, "--shard", &shard, "--partials", parts.to_str().unwrap()],
                ]
                .concat(),
            );
        }
        host_sim(&["merge", parts.to_str().unwrap()]);
        assert_same_reports(&reference, &out);
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn merged_run_shards_equal_the_unsharded_run() {
    let dir = temp_dir("run");
    let json = dir.join("run.json");
    let args =
        ["run", "--robot", "anymal", "--policy", "nominal", "--episodes", "5", "--control-steps", "20"];
    let json_s = json.to_str().unwrap();
    let text = host_sim(&[&args[..], &["--json", json_s]].concat());
    let reference = dir.join("reference.json");
    std::fs::rename(&json, &reference).unwrap();
    for n in [2u32, 3, 7] {
        let parts = dir.join(format!("parts-{n}"));
        for i in 0..n {
            let shard = format!("{i}/{n}");
            host_sim(
                &[&args[..], &["--json", json_s, "--shard", &shard, "--partials", parts.to_str().unwrap()]]
                    .concat(),
            );
        }
        let merged = host_sim(&["merge", parts.to_str().unwrap()]);
        assert_eq!(stable_lines(&reference), stable_lines(&json), "{n} shards");
        let digest = |t: &str| {
            t.lines().find(|l| l.contains("trace digest")).map(|l| l.rsplit(' ').next().unwrap().to_string())
        };
        assert_eq!(digest(&text), digest(&merged), "{n} shards: the trace digest");
    }
}

fn words(s: &str) -> Vec<&str> {
    s.split(' ').collect()
}

/// `args` (ending in `--out`) unsharded, then in 3 shards and merged: the same files.
fn assert_merge_equals_unsharded(name: &str, args: &[&str]) {
    let dir = temp_dir(name);
    let out = dir.join("out");
    host_sim(&[args, &[out.to_str().unwrap()]].concat());
    let reference = dir.join("reference");
    std::fs::rename(&out, &reference).unwrap();
    let parts = dir.join("parts");
    for i in 0..3 {
        let shard = format!("{i}/3");
        host_sim(
            &[args, &[out.to_str().unwrap(), "--shard", &shard, "--partials", parts.to_str().unwrap()]]
                .concat(),
        );
    }
    host_sim(&["merge", parts.to_str().unwrap()]);
    assert_same_reports(&reference, &out);
}

#[test]
fn merged_defend_eval_shards_equal_the_unsharded_defend_eval() {
    let args = words("defend-eval --robot anymal --episodes 2 --control-steps 10 --quiet --out");
    assert_merge_equals_unsharded("defend", &args);
}

#[test]
fn merged_sweep_shards_equal_the_unsharded_sweep() {
    let args = words("sweep --robot anymal --eps 0.05,0.1 --episodes 2 --control-steps 10 --quiet --out");
    assert_merge_equals_unsharded("sweep", &args);
}

#[test]
fn merged_star_study_shards_equal_the_unsharded_study() {
    // 11 rows x 2 episodes: 22 tasks, so 3 shards split rows across shards.
    let args = words("star-study --robot anymal --episodes 2 --control-steps 10 --out");
    assert_merge_equals_unsharded("star-study", &args);
}

/// A small gate: clean, one attack, one fault, determinism against the golden file.
const GATE: &str = r#"
robot = "anymal"
seed = 3
episodes = 3
control_steps = 40

[clean]
min_reward = {min_reward}

[[attack]]
attack = "fgsm"
max_reward_drop_pct = 95

[[fault]]
kind = "nan-burst"
from_tick = 10
ticks = 2
expect = "safe-mode"

[determinism]
"#;

/// A check report's JSON without its wall times (per assertion and in all).
fn stable_report(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    doc["wall_s"] = serde_json::Value::Null;
    for a in doc["assertions"].as_array_mut().unwrap_or_else(|| panic!("no assertions")) {
        a["seconds"] = serde_json::Value::Null;
    }
    doc
}

#[test]
fn merged_check_shards_give_the_unsharded_gate_and_its_verdict() {
    let dir = temp_dir("check");
    let spec = dir.join("gate.toml");
    std::fs::write(&spec, GATE.replace("{min_reward}", "0.1")).unwrap();
    let (spec_s, report) = (spec.to_str().unwrap(), dir.join("report.json"));
    host_sim(&["check", spec_s, "--quiet", "--update-golden"]);
    host_sim(&["check", spec_s, "--quiet", "--json", report.to_str().unwrap()]);
    let reference = stable_report(&report);
    for n in [2u32, 3] {
        std::fs::remove_file(&report).unwrap();
        let parts = dir.join(format!("parts-{n}"));
        for i in 0..n {
            let shard = format!("{i}/{n}");
            let args = ["check", spec_s, "--json", report.to_str().unwrap(), "--shard", &shard, "--partials"];
            host_sim(&[&args[..], &[parts.to_str().unwrap()]].concat());
        }
        let text = host_sim(&["merge", parts.to_str().unwrap()]);
        assert!(text.contains("determinism.digests") && text.contains("passed, 0 failed"), "{text}");
        assert_eq!(stable_report(&report), reference, "{n} shards");
    }
    // A gate the policy fails fails when merged too (exit 1), naming the assertion.
    std::fs::write(&spec, GATE.replace("{min_reward}", "10")).unwrap();
    let parts = dir.join("parts-failing");
    host_sim(&["check", spec_s, "--shard", "0/1", "--partials", parts.to_str().unwrap()]);
    let out = Command::new(HOST_SIM).args(["merge", parts.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL  clean.reward"));
    // The spec changed since the shards ran: refused.
    std::fs::write(&spec, GATE.replace("{min_reward}", "0.2")).unwrap();
    assert!(host_sim_fails(&["merge", parts.to_str().unwrap()]).contains("digests differ"));
}

#[test]
fn merge_refuses_missing_duplicated_and_foreign_partials_by_name() {
    let dir = temp_dir("refuse");
    let parts = dir.join("parts");
    let args = [
        "run",
        "--robot",
        "anymal",
        "--episodes",
        "3",
        "--control-steps",
        "5",
        "--partials",
        parts.to_str().unwrap(),
    ];
    for i in 0..3 {
        host_sim(&[&args[..], &["--shard", &format!("{i}/3")]].concat());
    }
    let shard1 = parts.join("shard-1-of-3.json");
    let saved = std::fs::read_to_string(&shard1).unwrap();
    std::fs::remove_file(&shard1).unwrap();
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("1 of 3 shards missing: 1"), "{e}");
    // The same shard twice, from two folders.
    std::fs::write(&shard1, &saved).unwrap();
    let copy = dir.join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    std::fs::write(copy.join("shard-1-of-3.json"), &saved).unwrap();
    let e = host_sim_fails(&["merge", parts.to_str().unwrap(), copy.to_str().unwrap()]);
    assert!(e.contains("shard 1/3 appears twice"), "{e}");
    // A partial from other code (sealed by that code: its digest holds).
    let mut other: host_sim::shard::Partial = serde_json::from_str(&saved).unwrap();
    other.code = "host-sim 0.0.0 exe 0000000000000000".into();
    std::fs::write(&shard1, serde_json::to_string(&other.seal().unwrap()).unwrap()).unwrap();
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("shard-1-of-3.json is from another run") && e.contains("code"), "{e}");
    // Issue 32: a partial edited by hand (a record's figure, the thread count) is refused by
    // its digest, before any count sizes anything; merge exits 1 for it, not 101.
    let edited = saved.replacen("\"threads\":", "\"threads\":18446744073709551615,\"x\":", 1);
    for text in
        [edited, saved.replacen("\"mean_reward_per_step\":", "\"mean_reward_per_step\":49.55,\"y\":", 1)]
    {
        std::fs::write(&shard1, &text).unwrap();
        let out = Command::new(HOST_SIM).args(["merge", parts.to_str().unwrap()]).output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{e}");
        assert!(
            e.contains("shard-1-of-3.json") && (e.contains("edited") || e.contains("not a partial")),
            "{e}"
        );
    }
}

/// Rewrites every partial in `parts` through `edit`, resealed (what a forger would do).
fn forge(parts: &Path, edit: impl Fn(&mut host_sim::shard::Partial)) {
    for e in std::fs::read_dir(parts).unwrap().flatten() {
        let mut p: host_sim::shard::Partial =
            serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap();
        edit(&mut p);
        std::fs::write(e.path(), serde_json::to_string(&p.seal().unwrap()).unwrap()).unwrap();
    }
}

#[test]
fn merge_checks_the_partials_config_as_a_command_typed_in() {
    let dir = temp_dir("merge-paths");
    let parts = dir.join("parts");
    let policy = dir.join("v.img");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/anymal/victim.img"), &policy)
        .unwrap();
    let p = policy.to_str().unwrap();
    let args = ["run", "--robot", "anymal", "--policy", p, "--episodes", "2", "--control-steps", "5"];
    for i in 0..2 {
        host_sim(
            &[&args[..], &["--partials", parts.to_str().unwrap(), "--shard", &format!("{i}/2")]].concat(),
        );
    }
    // The stored config names the policy as the JSON report: refused, the policy intact.
    let before = std::fs::read(&policy).unwrap();
    forge(&parts, |partial| partial.config["json"] = p.into());
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("--json") && e.contains("--policy") && e.contains("overwrite an input"), "{e}");
    assert_eq!(std::fs::read(&policy).unwrap(), before);
    // Issue 32's campaign, defect D: the stored config names one of the partials as the
    // report. The partials are inputs of the merge: refused, the partial intact.
    let own = parts.join("shard-0-of-2.json");
    forge(&parts, |partial| partial.config["json"] = own.to_str().unwrap().into());
    let before = std::fs::read(&own).unwrap();
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("a partial being merged") && e.contains("overwrite an input"), "{e}");
    assert_eq!(std::fs::read(&own).unwrap(), before, "merge wrote over its own partial");
    // A config out of the command line's bounds, or not a `run` config at all, is refused
    // naming what is wrong.
    forge(&parts, |partial| partial.config["json"] = serde_json::Value::Null);
    forge(&parts, |partial| partial.config["episodes"] = 0.into());
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("`run` config") && e.contains("--episodes") && e.contains("0"), "{e}");
    forge(&parts, |partial| partial.config["episodes"] = "two".into());
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("`run` config") && e.contains("invalid type: string \"two\""), "{e}");
    forge(&parts, |partial| {
        partial.config["episodes"] = 2.into();
        partial.config["attack"] = "laser".into();
    });
    let e = host_sim_fails(&["merge", parts.to_str().unwrap()]);
    assert!(e.contains("unknown attack 'laser'"), "{e}");
}

#[test]
fn plan_writes_a_slurm_array_a_local_runner_that_merges_and_an_indexed_job() {
    let dir = temp_dir("plan");
    let plan = dir.join("plan");
    let out = dir.join("out");
    let cmd = [&["eval"][..], &words(EVAL)[..], &[out.to_str().unwrap()]].concat();
    host_sim(
        &[
            &["plan", "--shards", "3", "--dir", plan.to_str().unwrap(), "--slurm", "--k8s", "--local", "--"]
                [..],
            &cmd,
        ]
        .concat(),
    );
    let sbatch = std::fs::read_to_string(plan.join("shards.sbatch")).unwrap();
    assert!(
        sbatch.contains("#SBATCH --array=0-2\n") && sbatch.contains("--shard \"${SLURM_ARRAY_TASK_ID}/3\""),
        "{sbatch}"
    );
    let submit = std::fs::read_to_string(plan.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterany"), "{submit}");
    // The Indexed Job's structure.
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(plan.join("job.json")).unwrap()).unwrap();
    assert_eq!(job["apiVersion"], "batch/v1");
    assert_eq!(job["kind"], "Job");
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"], "Indexed");
    assert_eq!(spec["completions"], 3);
    assert!(spec["parallelism"].as_u64().is_some_and(|p| (1..=3).contains(&p)));
    let pod = &spec["template"]["spec"];
    assert_eq!(pod["restartPolicy"], "Never");
    let container = &pod["containers"][0];
    assert!(container["image"].is_string() && container["name"].is_string());
    let command = container["command"][2].as_str().unwrap();
    assert!(
        command.contains("--shard \"${JOB_COMPLETION_INDEX}/3\"")
            && command.contains("--partials /results/partials"),
        "{command}"
    );
    let mount = &container["volumeMounts"][0];
    assert!(
        pod["volumes"].as_array().unwrap().iter().any(|v| v["name"] == mount["name"]),
        "the mounted volume is declared"
    );
    assert!(std::fs::read_to_string(plan.join("Dockerfile"))
        .unwrap()
        .contains("cargo build --release --locked -p host-sim"));
    // The local runner: every shard, then the merge, gives the unsharded reports.
    let status = Command::new("bash").arg(plan.join("run-local.sh")).status().unwrap();
    assert!(status.success());
    let reference = dir.join("reference");
    host_sim(&[&["eval"][..], &words(EVAL)[..], &[reference.to_str().unwrap()]].concat());
    assert_same_reports(&reference, &out);
    // Resume: with one partial gone, only it is listed and rescheduled.
    std::fs::remove_file(plan.join("partials/shard-2-of-3.json")).unwrap();
    let text = host_sim(&["plan", "--resume", plan.to_str().unwrap()]);
    assert!(text.contains("1 of 3 shards missing: 2\n"), "{text}");
    let resume = std::fs::read_to_string(plan.join("resume.sbatch")).unwrap();
    assert!(resume.contains("#SBATCH --array=2\n"), "{resume}");
    let status = Command::new("bash").arg(plan.join("resume-local.sh")).status().unwrap();
    assert!(status.success());
    assert!(host_sim(&["plan", "--resume", plan.to_str().unwrap()]).contains("all 3 shards are there"));
}

#[test]
fn plan_refuses_out_of_range_counts_clashing_commands_and_edited_plans() {
    let dir = temp_dir("plan-bounds");
    let d = dir.join("plan");
    let ds = d.to_str().unwrap();
    let base = ["plan", "--shards", "2", "--dir", ds, "--local"];
    let run = ["--", "run", "--robot", "anymal", "--episodes", "2"];
    for (flags, expect) in [
        (&["--threads", "0"][..], "--threads"),
        (&["--threads", "100000"][..], "--threads"),
        (&["--k8s", "--jobs", "0"][..], "--jobs"),
    ] {
        let e = host_sim_fails(&[&base[..], flags, &run[..]].concat());
        assert!(e.contains(expect), "{flags:?}: {e}");
    }
    let policy = dir.join("v.img");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/anymal/victim.img"), &policy)
        .unwrap();
    let p = policy.to_str().unwrap();
    let e = host_sim_fails(
        &[&base[..], &["--", "run", "--robot", "anymal", "--policy", p, "--json", p]].concat(),
    );
    assert!(e.contains("planned command") && e.contains("overwrite an input"), "{e}");
    // An edited plan.json: no huge allocation or script, no "all 0 shards are there".
    host_sim(&[&base[..], &run[..]].concat());
    let plan_json = d.join("plan.json");
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan_json).unwrap()).unwrap();
    for (field, value) in [("shards", 4294967295u64), ("shards", 0), ("shards", 3_000_000), ("threads", 0)] {
        let mut doc = good.clone();
        doc[field] = value.into();
        std::fs::write(&plan_json, doc.to_string()).unwrap();
        let e = host_sim_fails(&["plan", "--resume", ds]);
        assert!(e.contains("plan.json") && e.contains(&format!("`{field}` {value}")), "{e}");
    }
    // Issue 32's campaign, defect E: an edited `command` is checked as `plan` checks the
    // command it is given (the path check, --shard, the flags' bounds); no script written.
    for (command, expect) in [
        (
            vec!["run", "--robot", "anymal", "--policy", p, "--episodes", "2", "--json", p],
            "overwrite an input",
        ),
        (vec!["run", "--robot", "anymal", "--episodes", "2", "--shard", "0/2"], "takes no --shard"),
        (vec!["run", "--robot", "anymal", "--episodes", "0"], "--episodes"),
        (vec!["reproduce"], "cannot be sharded"),
    ] {
        let _ = std::fs::remove_file(d.join("resume.sbatch"));
        let _ = std::fs::remove_file(d.join("resume-local.sh"));
        let mut doc = good.clone();
        doc["command"] = serde_json::json!(command);
        std::fs::write(&plan_json, doc.to_string()).unwrap();
        let e = host_sim_fails(&["plan", "--resume", ds]);
        assert!(e.contains("plan.json") && e.contains(expect), "{command:?}: {e}");
        assert!(!d.join("resume.sbatch").exists() && !d.join("resume-local.sh").exists(), "{command:?}");
    }
}
