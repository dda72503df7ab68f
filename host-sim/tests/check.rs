//! `host-sim check`: a gate the shipped victim meets passes; one tightened threshold fails
//! exactly that assertion (exit 1, named in the JUnit file); bad specs and inputs exit 2
//! naming the field; the JUnit file has the XSD's structure; the golden digest follows the
//! policy. Small episodes and no QEMU rows here: `.ci/run` runs the full gates in checks/.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod support;
use support::temp_dir;

/// A small gate on the shipped ANYmal victim: 3 paired episodes x 80 control steps.
/// `{min_reward}` and `{policy}` are filled in.
const SPEC: &str = r#"
robot = "anymal"
policy = "{policy}"
seed = 3
episodes = 3
control_steps = 80

[clean]
min_reward = {min_reward}
max_fall_rate_pct = 5

[[attack]]
attack = "fgsm"
max_reward_drop_pct = 95

[[fault]]
kind = "nan-burst"
from_tick = 20
ticks = 2
expect = "safe-mode"

[determinism]
"#;

fn spec(dir: &Path, name: &str, policy: &str, min_reward: f64) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = SPEC.replace("{policy}", policy).replace("{min_reward}", &min_reward.to_string());
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
    path
}

fn check(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .arg("check")
        .args(args)
        .arg("--quiet")
        .output()
        .unwrap_or_else(|e| panic!("{e}"))
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap_or_else(|| panic!("non-UTF-8 path"))
}

/// The failing testcases of a JUnit file, after checking its structure: `testsuites` >
/// `testsuite` > `testcase` (> `failure`), with the attributes the JUnit XSD requires and
/// counts that agree with the cases.
fn junit_failures(path: &Path) -> Vec<String> {
    let xml = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{e}"));
    let doc = roxmltree::Document::parse(&xml).unwrap_or_else(|e| panic!("not XML: {e}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let suites: Vec<_> = root.children().filter(|n| n.is_element()).collect();
    assert_eq!(suites.len(), 1);
    let suite = suites[0];
    assert_eq!(suite.tag_name().name(), "testsuite");
    for attr in ["name", "tests", "failures", "errors", "time"] {
        assert!(suite.attribute(attr).is_some(), "testsuite lacks {attr}");
    }
    let cases: Vec<_> = suite.children().filter(|n| n.has_tag_name("testcase")).collect();
    let mut failed = Vec::new();
    for case in &cases {
        for attr in ["name", "classname", "time"] {
            assert!(case.attribute(attr).is_some(), "testcase lacks {attr}");
        }
        let time: f64 = case.attribute("time").and_then(|t| t.parse().ok()).unwrap_or(-1.0);
        assert!(time >= 0.0);
        if let Some(f) = case.children().find(|n| n.has_tag_name("failure")) {
            assert!(f.attribute("message").is_some_and(|m| m.contains("threshold")));
            failed.push(case.attribute("name").unwrap_or_default().to_string());
        }
    }
    let count = |attr: &str| suite.attribute(attr).and_then(|v| v.parse::<usize>().ok());
    assert_eq!(count("tests"), Some(cases.len()));
    assert_eq!(count("failures"), Some(failed.len()));
    assert_eq!(root.attribute("tests").and_then(|v| v.parse::<usize>().ok()), Some(cases.len()));
    failed
}

#[test]
fn met_gate_passes_and_one_tightened_threshold_fails_exactly_that_assertion() {
    let dir = temp_dir("gate");
    let ok = spec(&dir, "gate", "shipped", 0.0);
    let (junit, json, md) = (dir.join("junit.xml"), dir.join("report.json"), dir.join("summary.md"));
    let first = check(&[s(&ok), "--update-golden"]);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let passed = check(&[s(&ok), "--junit", s(&junit), "--json", s(&json), "--markdown", s(&md)]);
    assert_eq!(passed.status.code(), Some(0), "{}", text(&passed));
    let out = text(&passed);
    for name in
        ["clean.reward", "clean.fall_rate", "attack.fgsm@0.1raw.reward_drop", "fault.nan-burst.safe_mode"]
    {
        assert!(out.contains(&format!("PASS  {name}")), "{name}: {out}");
    }
    assert!(out.contains("5 assertions: 5 passed, 0 failed"), "{out}");
    assert!(junit_failures(&junit).is_empty());
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap_or_default())
        .unwrap_or_else(|e| panic!("{e}"));
    let reward = report["assertions"][0]["measured"].as_f64().unwrap_or(f64::NAN);
    assert!(reward.is_finite() && reward > 0.1, "{report}");
    assert!(std::fs::read_to_string(&md).unwrap_or_default().contains("| pass | `clean.reward` |"));

    // The same gate with min_reward just above what was measured (the golden file is the
    // same: the spec's stem names it).
    let tight = spec(&dir, "gate", "shipped", reward + 1e-3);
    let failed = check(&[s(&tight), "--junit", s(&junit), "--markdown", s(&md), "--compare", s(&json)]);
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed));
    assert!(text(&failed).contains("FAIL  clean.reward"), "{}", text(&failed));
    assert_eq!(junit_failures(&junit), ["clean.reward"]);
    let summary = std::fs::read_to_string(&md).unwrap_or_default();
    assert!(summary.contains("**FAIL** | `clean.reward`") && summary.contains("**FAILED**"), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn golden_digest_follows_the_policy() {
    let dir = temp_dir("golden");
    let shipped = spec(&dir, "gate", "shipped", -10.0);
    let recorded = check(&[s(&shipped), "--update-golden"]);
    assert_eq!(recorded.status.code(), Some(0), "{}", text(&recorded));
    let again = check(&[s(&shipped)]);
    assert_eq!(again.status.code(), Some(0), "same policy, same digests: {}", text(&again));
    let nominal = spec(&dir, "gate", "nominal", -10.0);
    let junit = dir.join("junit.xml");
    let other = check(&[s(&nominal), "--junit", s(&junit)]);
    assert_eq!(other.status.code(), Some(1), "{}", text(&other));
    assert!(text(&other).contains("FAIL  determinism.digests"), "{}", text(&other));
    assert!(text(&other).contains("differ from"), "{}", text(&other));
    assert!(junit_failures(&junit).contains(&"determinism.digests".to_string()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_specs_and_inputs_exit_2_naming_the_field() {
    let dir = temp_dir("bad");
    let base = SPEC.replace("{policy}", "shipped").replace("{min_reward}", "0");
    let cases = [
        ("malformed", "robot = \"anymal\"\n[clean\n", "clean"),
        ("unknown-attack", &base.replace("attack = \"fgsm\"", "attack = \"fgsx\""), "attack[0].attack"),
        ("missing-image", &base.replace("policy = \"shipped\"", "policy = \"no-such.img\""), "no-such.img"),
        ("bad-robot", &base.replace("robot = \"anymal\"", "robot = \"spot\""), "robot"),
        ("bad-fault", &base.replace("kind = \"nan-burst\"", "kind = \"gremlin\""), "fault[0].kind"),
        ("no-golden", &base, "--update-golden"),
    ];
    for (name, text_of_spec, field) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text_of_spec).unwrap_or_else(|e| panic!("{e}"));
        let o = check(&[s(&path)]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(field) && err.contains("error:"), "{name}: {err}");
    }
    let missing = check(&[s(&dir.join("absent.toml"))]);
    assert_eq!(missing.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `host-sim check ARGS`, killed after 120 s (an input that blocks must not hang CI).
fn check_in_time(args: &[&str]) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .arg("check")
        .args(args)
        .arg("--quiet")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    support::output_within(
        child,
        std::time::Duration::from_secs(120),
        &format!("host-sim check {}", args.join(" ")),
    )
}

/// Issue 32: the paths a spec names (policy, mask, golden file) go through the path check
/// with the flags' (a report never overwrites them); the golden file stays below the spec's
/// folder; a policy that is a FIFO or a device is refused, not read; `--compare` with a bad
/// file says so; a spec that asserts nothing is refused. Every case exits 2, inputs intact.
#[test]
fn spec_paths_are_checked_like_flags_and_special_files_refused() {
    let dir = temp_dir("spec-paths");
    let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/anymal");
    std::fs::copy(robots.join("victim.img"), dir.join("v.img")).unwrap_or_else(|e| panic!("{e}"));
    std::fs::copy(robots.join("mask.img"), dir.join("m.img")).unwrap_or_else(|e| panic!("{e}"));
    let star = "\n[[attack]]\nattack = \"star\"\nmax_reward_drop_pct = 95\n";
    let gate = |golden: &str| {
        let text = SPEC.replace("{policy}", "v.img").replace("{min_reward}", "0");
        format!("mask = \"m.img\"\n{golden}{text}{star}")
    };
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap_or_else(|e| panic!("{e}"));
        p
    };
    let a = write("a.toml", &gate(""));
    let g = write("g.toml", &gate("golden = \"g.toml\"\n"));
    let gv = write("gv.toml", &gate("golden = \"v.img\"\n"));
    let abs = write("abs.toml", &gate(&format!("golden = \"{}\"\n", s(&dir.join("x.json")))));
    let up = write("up.toml", &gate("golden = \"../x.json\"\n"));
    let empty = write("empty.toml", "robot = \"anymal\"\nepisodes = 2\n");
    let fifo = dir.join("fifo.img");
    assert!(Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()));
    let piped = write("piped.toml", &SPEC.replace("{policy}", "fifo.img").replace("{min_reward}", "0"));
    let zero = write("zero.toml", &SPEC.replace("{policy}", "/dev/zero").replace("{min_reward}", "0"));
    let bad = write("bad.json", "{not json");
    // Issue 32's campaign, defect B: the golden file (named, or the default
    // STEM.golden.json) is a symbolic link out of the spec's folder.
    let outside =
        dir.parent().unwrap().join(format!("{}-outside.json", dir.file_name().unwrap().to_str().unwrap()));
    std::fs::write(&outside, "outside-golden\n").unwrap();
    std::os::unix::fs::symlink(&outside, dir.join("out.json")).unwrap();
    std::os::unix::fs::symlink(&outside, dir.join("linked.golden.json")).unwrap();
    let named = write("named.toml", &gate("golden = \"out.json\"\n"));
    let linked = write("linked.toml", &gate(""));
    // Issue 32's campaign, defect H: a bound a safe-mode fault never evaluates.
    let ignored = write(
        "ignored.toml",
        "robot = \"anymal\"\n[[fault]]\nkind = \"nan-burst\"\nexpect = \"safe-mode\"\nmax_reward_drop_pct = 5\n",
    );
    let before: Vec<Vec<u8>> =
        ["v.img", "m.img", "g.toml"].iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect();
    let (v, m, absent) = (dir.join("v.img"), dir.join("m.img"), dir.join("absent.json"));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec![s(&a), "--json", s(&v)], "the spec's policy"),
        (vec![s(&a), "--markdown", s(&m)], "the spec's mask"),
        (vec![s(&a), "--junit", s(&a)], "SPEC"),
        (vec![s(&g), "--update-golden"], "golden file"),
        (vec![s(&gv), "--update-golden"], "golden file"),
        (vec![s(&abs), "--update-golden"], "field `golden`"),
        (vec![s(&up)], "field `golden`"),
        (vec![s(&empty)], "asserts nothing"),
        (vec![s(&piped)], "not a regular file"),
        (vec![s(&zero)], "not a regular file"),
        (vec![s(&ignored)], "fault[0].max_reward_drop_pct"),
        (vec![s(&named), "--update-golden"], "outside the spec's folder"),
        (vec![s(&linked), "--update-golden"], "outside the spec's folder"),
        (vec![s(&a), "--update-golden", "--compare", s(&bad)], "not a host-sim check report"),
        (vec![s(&a), "--update-golden", "--compare", s(&absent)], "--compare takes a report"),
    ];
    for (args, expect) in cases {
        let o = check_in_time(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    let after: Vec<Vec<u8>> =
        ["v.img", "m.img", "g.toml"].iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect();
    assert!(before == after, "an input was overwritten");
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "outside-golden\n", "wrote through the link");
    let _ = std::fs::remove_file(&outside);
    assert!(!dir.join("x.json").exists() && !dir.parent().unwrap().join("x.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fault whose window no run from a start reaches (a random policy falls within tens of
/// ticks, and the window counts from each restart) is a spec error naming the fault, the
/// window and the restarts, not "0 of N episodes entered safe mode" (issue 35); the same
/// fault early enough is judged.
#[test]
fn a_fault_that_never_fired_is_a_spec_error_naming_it() {
    use firmware::demo::random_victim;
    use firmware::image::RobotId;
    use firmware::policy::VictimBody;
    use firmware::rng::FirmwareRng;
    use host_sim::params::Params;

    let dir = temp_dir("never-fired");
    let mut v = Params::<VictimBody>::zeroed();
    random_victim(v.get_mut(), &mut FirmwareRng::seed_from_u64(5));
    // Wide joint targets: the robot flails and falls within a few dozen ticks.
    v.get_mut().out_scale = [2.0; 12];
    let image = dir.join("random.img");
    host_sim::image_io::write_image(&image, RobotId::Anymal, v.get()).unwrap_or_else(|e| panic!("{e}"));
    let gate = |from_tick: u32| {
        let path = dir.join(format!("late-{from_tick}.toml"));
        let text = format!(
            "robot = \"anymal\"\npolicy = \"random.img\"\nseed = 3\nepisodes = 2\ncontrol_steps = 300\n\n\
             [[fault]]\nkind = \"nan-burst\"\nfrom_tick = {from_tick}\nticks = 2\nexpect = \"safe-mode\"\n"
        );
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        check(&[s(&path)])
    };
    let late = gate(250);
    assert_eq!(late.status.code(), Some(2), "{}", text(&late));
    let err = String::from_utf8_lossy(&late.stderr);
    for needed in ["fault.nan-burst", "never fired in episode", "control ticks 250..252", "restarted"] {
        assert!(err.contains(needed), "missing {needed:?}: {err}");
    }
    let early = gate(1);
    assert!(!text(&early).contains("never fired"), "{}", text(&early));
    assert!(matches!(early.status.code(), Some(0 | 1)), "{}", text(&early));
    let _ = std::fs::remove_dir_all(&dir);
}
