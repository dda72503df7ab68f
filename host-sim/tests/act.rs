//! `host-sim act` and `scripts/export_policy.py` (issue 35): every rsl_rl checkpoint layout
//! of tests/fixtures/rsl_rl exports, imports and gives rsl_rl's float64 actions and Jacobian
//! through the firmware; the legged_gym fixture gives its reference actions and targets; an
//! unknown layout and bad CSV are clear errors. The export needs `python3` with numpy.

use std::path::{Path, PathBuf};
use std::process::Command as Process;

mod support;
use support::{host_sim_in_process as host_sim, temp_dir};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("{v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The input rows of `cases[key]` as CSV (each value as JSON gives it).
fn obs_csv(cases: &[serde_json::Value], key: &str) -> String {
    let row =
        |c: &serde_json::Value| numbers(&c[key]).iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",");
    cases.iter().map(row).collect::<Vec<_>>().join("\n") + "\n"
}

/// `host-sim act` output: the header's names and the rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{e}"));
    let mut lines = text.lines();
    let header = lines.next().expect("a header").split(',').map(str::to_string).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or_else(|e| panic!("{v}: {e}"))).collect());
    (header, rows.collect())
}

/// Within `1e-5 + 1e-5 |want|` (the float32 firmware against a float64 reference).
fn assert_close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= 1e-5 + 1e-5 * w.abs(), "{what}[{i}]: {g} against the reference {w}");
    }
}

fn python(args: &[&str]) -> std::process::Output {
    Process::new("python3")
        .args(args)
        .current_dir(root())
        .output()
        .unwrap_or_else(|e| panic!("python3 (with numpy) is needed to test scripts/export_policy.py: {e}"))
}

/// `scripts/export_policy.py CHECKPOINT --robot anymal --out DIR`.
fn export(checkpoint: &Path, dir: &Path) -> std::process::Output {
    python(&[
        "scripts/export_policy.py",
        checkpoint.to_str().unwrap(),
        "--robot",
        "anymal",
        "--out",
        dir.to_str().unwrap(),
    ])
}

/// [`export`] then `host-sim import` into `dir`; returns the image and what the script
/// printed.
fn export_and_import(checkpoint: &Path, dir: &Path) -> (PathBuf, String) {
    let out = export(checkpoint, dir);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "export_policy.py {}: {stdout}{stderr}", checkpoint.display());
    let image = dir.join("policy.img");
    let spec = dir.join("policy.import.toml");
    host_sim(&["import", spec.to_str().unwrap(), "--out", image.to_str().unwrap()])
        .unwrap_or_else(|e| panic!("{e:#}"));
    (image, stdout.into_owned())
}

#[test]
fn every_rsl_rl_layout_exports_and_acts_as_rsl_rl_does() {
    let fixtures = root().join("tests/fixtures/rsl_rl");
    let reference = json(&fixtures.join("reference.json"));
    let cases = reference["cases"].as_array().unwrap();
    for (file, layout) in [
        ("rsl_rl-2.3.3.npz", "rsl_rl 2.x"),
        ("rsl_rl-3.3.0.npz", "rsl_rl 3.x"),
        ("rsl_rl-4.0.1.npz", "rsl_rl 4.x"),
        ("rsl_rl-6.1.0.npz", "rsl_rl 5.x-6.x"),
    ] {
        let dir = temp_dir(file);
        let (image, printed) = export_and_import(&fixtures.join(file), &dir);
        assert!(printed.contains(&format!("layout: {layout},")), "{file}: {printed}");
        let obs = dir.join("obs.csv");
        std::fs::write(&obs, obs_csv(cases, "obs")).unwrap();
        let out = dir.join("act.csv");
        let args = ["act", image.to_str().unwrap(), "--obs", obs.to_str().unwrap(), "--grad"];
        host_sim(&[&args[..], &["--out", out.to_str().unwrap()]].concat())
            .unwrap_or_else(|e| panic!("{e:#}"));
        let (header, rows) = read_csv(&out);
        assert_eq!(header.len(), 12 + 12 * 48, "{file}");
        assert_eq!((header[0].as_str(), header[12].as_str()), ("action_0", "d_action_0/d_x_0"));
        assert_eq!(rows.len(), cases.len());
        for (k, (row, case)) in rows.iter().zip(cases).enumerate() {
            assert_close(&format!("{file} case {k} action"), &row[..12], &numbers(&case["action"]));
            if let Some(jac) = case.get("jacobian") {
                let want: Vec<f64> = jac.as_array().unwrap().iter().flat_map(numbers).collect();
                assert_close(&format!("{file} case {k} jacobian"), &row[12..], &want);
            }
        }
    }
}

#[test]
fn an_unknown_checkpoint_layout_is_one_clear_error() {
    let checkpoint = root().join("tests/fixtures/rsl_rl/unknown-layout.npz");
    let dir = temp_dir("unknown");
    let out = export(&checkpoint, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("Traceback"), "{stderr}");
    for part in [
        "no rsl_rl actor",
        "Keys found: policy/net.layers.0.weight",
        "policy/log_std, epoch",
        "Supported: rsl_rl 2.x",
    ] {
        assert!(stderr.contains(part), "{part:?} not in: {stderr}");
    }
    assert!(!dir.join("out").exists(), "something was written");
}

#[test]
fn the_legged_gym_fixture_acts_as_its_reference() {
    let fixture = root().join("tests/fixtures/legged_gym");
    let dir = temp_dir("legged-gym");
    let image = dir.join("policy.img");
    let spec = fixture.join("policy.import.toml");
    host_sim(&["import", spec.to_str().unwrap(), "--out", image.to_str().unwrap()])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let reference = json(&fixture.join("reference.json"));
    let cases = reference["cases"].as_array().unwrap();
    let obs = dir.join("obs.csv");
    let header = (0..48).map(|k| format!("x{k}")).collect::<Vec<_>>().join(",");
    std::fs::write(&obs, format!("# the reference's inputs\n{header}\n{}", obs_csv(cases, "input"))).unwrap();
    let text = host_sim(&["act", image.to_str().unwrap(), "--obs", obs.to_str().unwrap(), "--targets"])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let out = dir.join("printed.csv");
    std::fs::write(&out, text).unwrap();
    let (header, rows) = read_csv(&out);
    assert_eq!(header.len(), 24);
    assert_eq!(rows.len(), 16);
    for (k, (row, case)) in rows.iter().zip(cases).enumerate() {
        assert_close(&format!("case {k} action"), &row[..12], &numbers(&case["action"]));
        assert_close(&format!("case {k} target"), &row[12..], &numbers(&case["target"]));
    }
}

#[test]
fn a_victim_image_acts_on_its_34_value_observation() {
    use firmware::obs::Observation;
    use firmware::policy::{Policy, VictimTrace};
    let dir = temp_dir("victim");
    let victim = root().join("robots/anymal/victim.img");
    let obs: Vec<f32> = (0..34).map(|i| (i as f32 - 17.0) / 20.0).collect();
    let file = dir.join("obs.csv");
    std::fs::write(&file, obs.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(",") + "\n").unwrap();
    let out = dir.join("act.csv");
    let args =
        ["act", victim.to_str().unwrap(), "--obs", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    host_sim(&[&args[..], &["--grad"]].concat()).unwrap_or_else(|e| panic!("{e:#}"));
    let (_, rows) = read_csv(&out);
    let body = host_sim::victim::load_victim(&victim).unwrap_or_else(|e| panic!("{e}")).body;
    let policy = Policy::new(body.get()).unwrap();
    let act = |o: &[f32]| {
        let o: [f32; 34] = o.try_into().unwrap();
        policy.act(&policy.normalise(&Observation::from_array(&o)), &mut VictimTrace::default())
    };
    let got: Vec<f32> = rows[0][..12].iter().map(|v| *v as f32).collect();
    assert_eq!(got, act(&obs).0, "the firmware's own action, bit for bit");
    // The Jacobian against central differences in raw units (a hundredth of the normaliser's
    // std: the network is near linear over it).
    for k in [0, 5, 20, 30] {
        let h = 1e-2 * policy.obs_std()[k];
        let (mut up, mut down) = (obs.clone(), obs.clone());
        up[k] += h;
        down[k] -= h;
        let (a_up, a_down) = (act(&up), act(&down));
        for j in 0..12 {
            let fd = f64::from(a_up.0[j] - a_down.0[j]) / f64::from(2.0 * h);
            let got = rows[0][12 + j * 34 + k];
            assert!((got - fd).abs() <= 2e-3 + 2e-2 * fd.abs(), "d a{j}/d x{k}: {got} against {fd}");
        }
    }
}

#[test]
fn bad_observation_files_are_clear_errors_that_write_nothing() {
    let dir = temp_dir("bad");
    let victim = root().join("robots/anymal/victim.img");
    let row = vec!["0.5"; 34].join(",");
    for (what, text, message) in [
        ("wrong width", "1,2,3\n".to_string(), "line 1: 3 values, the policy takes 34 (height 1, up_axis 3"),
        (
            "NaN",
            format!("{row}\n{}\n", row.replacen("0.5", "nan", 1)),
            "line 2, column 1: \"nan\" is not finite",
        ),
        (
            "not a number",
            format!("{row}\n{}\n", row.replacen("0.5", "0.5x", 1)),
            "line 2, column 1: \"0.5x\"",
        ),
        ("empty", "# nothing\n".to_string(), "no rows of numbers"),
    ] {
        let obs = dir.join("obs.csv");
        std::fs::write(&obs, text).unwrap();
        let out = dir.join("out.csv");
        let err = host_sim(&[
            "act",
            victim.to_str().unwrap(),
            "--obs",
            obs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .expect_err(what);
        let text = format!("{err:#}");
        assert!(text.contains(message) && text.contains("obs.csv"), "{what}: {text}");
        assert!(!out.exists(), "{what}: something was written");
    }
}
