//! `host-sim import` and `export-policy` (issue 16): the shipped victims make the round trip
//! byte for byte; the legged_gym fixture matches its float64 reference; its gradient with
//! respect to the sensed observation matches finite differences; bad inputs are clear
//! errors that write nothing.

use std::path::{Path, PathBuf};

mod support;
use support::{host_sim_in_process as host_sim, temp_dir};

use firmware::action::Action;
use firmware::imported::ImportedPolicy;
use firmware::obs::{Observation, OBS_DIM};
use firmware::shaped::Workspace;
use firmware::shaped_image;
use host_sim::cli::tool_args::{ExportArgs, ImportArgs};
use host_sim::cli::{execute, Command};
use host_sim::image_io::ImageBytes;
use host_sim::import::{build, Format};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixture() -> PathBuf {
    root().join("tests/fixtures/legged_gym")
}

fn export(image: &Path, out: &Path) {
    let opts = ExportArgs { image: image.to_path_buf(), out: out.to_path_buf() };
    execute(Command::ExportPolicy(Box::new(opts)), "").unwrap_or_else(|e| panic!("{e:#}"));
}

fn import(spec: &Path, out: &Path) -> anyhow::Result<String> {
    execute(
        Command::Import(Box::new(ImportArgs {
            spec: Some(spec.to_path_buf()),
            out: out.to_path_buf(),
            onnx: Default::default(),
        })),
        "",
    )
}

#[test]
fn shipped_victims_export_and_import_to_the_same_bytes() {
    for robot in ["anymal", "aliengo"] {
        let dir = temp_dir(&format!("round-trip-{robot}"));
        let shipped = root().join(format!("robots/{robot}/victim.img"));
        export(&shipped, &dir);
        let back = dir.join("victim.img");
        import(&dir.join("policy.import.toml"), &back).unwrap_or_else(|e| panic!("{e:#}"));
        let (a, b) = (std::fs::read(&shipped).unwrap(), std::fs::read(&back).unwrap());
        assert!(a == b, "{robot}: the re-imported victim differs from the shipped image");
        assert!(dir.join("victim.manifest.json").is_file());
    }
}

#[test]
fn the_legged_gym_fixture_round_trips_as_a_shaped_image() {
    let imported = build(&fixture().join("policy.import.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(imported.format, Format::Shaped);
    assert_eq!(imported.shape.macs(), 48 * 512 + 512 * 256 + 256 * 128 + 128 * 12);
    let dir = temp_dir("fixture-round-trip");
    let image = dir.join("legged_gym.img");
    std::fs::write(&image, &imported.bytes).unwrap();
    export(&image, &dir.join("export"));
    let again = build(&dir.join("export/policy.import.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert!(again.bytes == imported.bytes, "export then import changed the shaped image");
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("{v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

fn f32s<const N: usize>(v: &serde_json::Value) -> [f32; N] {
    let n = numbers(v);
    std::array::from_fn(|i| n[i] as f32)
}

/// Float32 firmware results against the float64 reference: within `1e-6 + 1e-6 |ref|`
/// (the largest action error measured is 9.1e-8: about a tenth of it).
fn assert_close(what: &str, got: &[f32], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "{what}");
    let mut worst = 0.0f64;
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = 1e-6 + 1e-6 * w.abs();
        assert!((f64::from(*g) - w).abs() <= tol, "{what}[{i}]: {g} against the reference {w}");
        worst = worst.max((f64::from(*g) - w).abs());
    }
    worst
}

fn fixture_policy(bytes: &ImageBytes) -> ImportedPolicy<'_> {
    let image = shaped_image::parse(bytes.bytes()).unwrap_or_else(|e| panic!("{e}"));
    ImportedPolicy::new(&image.parts).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_fixture_matches_its_float64_reference() {
    let imported = build(&fixture().join("policy.import.toml")).unwrap_or_else(|e| panic!("{e}"));
    let bytes = ImageBytes::from_bytes(&imported.bytes, "fixture");
    let policy = fixture_policy(&bytes);
    let text = std::fs::read_to_string(fixture().join("reference.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 16);
    let mut work = Workspace::new();
    let mut worst = 0.0f64;
    for (k, case) in cases.iter().enumerate() {
        let obs = Observation::from_array(&f32s::<OBS_DIM>(&case["obs"]));
        let last = Action(f32s::<12>(&case["last_action"]));
        let mut input = [0.0f32; 48];
        policy.input(&obs, &last, &mut input).unwrap();
        assert_close(&format!("case {k} input"), &input, &numbers(&case["input"]));
        let a = policy.act(&obs, &last, &mut work).unwrap();
        worst = worst.max(assert_close(&format!("case {k} action"), &a.0, &numbers(&case["action"])));
        assert_close(&format!("case {k} target"), &policy.targets(&a).0, &numbers(&case["target"]));
    }
    eprintln!("largest action error against the float64 reference: {worst:.3e}");
}

#[test]
fn gradient_with_respect_to_the_sensed_observation_matches_finite_differences() {
    let imported = build(&fixture().join("policy.import.toml")).unwrap_or_else(|e| panic!("{e}"));
    let bytes = ImageBytes::from_bytes(&imported.bytes, "fixture");
    let policy = fixture_policy(&bytes);
    let mut work = Workspace::new();
    let obs = firmware::demo::random_observation(&mut firmware::rng::FirmwareRng::seed_from_u64(4));
    let last = Action([0.1; 12]);
    let da = Action(std::array::from_fn(|i| (i as f32 - 5.5) / 6.0));
    policy.act(&obs, &last, &mut work).unwrap();
    let g = policy.obs_gradient(&mut work, &da).unwrap();
    let objective = |o: &Observation| -> f64 {
        let a = policy.act(o, &last, &mut Workspace::new()).unwrap();
        a.0.iter().zip(&da.0).map(|(x, d)| f64::from(*x) * f64::from(*d)).sum()
    };
    for j in 0..OBS_DIM {
        let h = 1e-2f32;
        let mut v = *obs.as_array();
        v[j] += h;
        let up = objective(&Observation::from_array(&v));
        v[j] -= 2.0 * h;
        let down = objective(&Observation::from_array(&v));
        let fd = (up - down) / (2.0 * f64::from(h));
        let tol = 2e-3 + 2e-2 * fd.abs();
        assert!((f64::from(g[j]) - fd).abs() <= tol, "d/d obs[{j}]: {} against {fd}", g[j]);
    }
    assert_eq!(g[0], 0.0, "legged_gym does not read the body height");
    let std = policy.obs_std();
    assert_eq!(std[0], 1.0, "an unread dimension keeps 1 raw unit per normalised unit");
    assert_eq!(std[16], 0.5, "lin_vel is scaled by 2: 0.5 m/s per input unit");
    assert_eq!(std[22], 20.0, "joint velocity by 0.05: 20 rad/s per input unit");
}

/// A copy of the fixture with `edit` applied to its spec and `weights` to its tensors.
fn broken(name: &str, edit: &dyn Fn(String) -> String, weights: &dyn Fn(&mut Vec<u8>)) -> PathBuf {
    let dir = temp_dir(name);
    let spec = std::fs::read_to_string(fixture().join("policy.import.toml")).unwrap();
    std::fs::write(dir.join("policy.import.toml"), edit(spec)).unwrap();
    let mut w = std::fs::read(fixture().join("policy.safetensors")).unwrap();
    weights(&mut w);
    std::fs::write(dir.join("policy.safetensors"), w).unwrap();
    dir
}

fn header_len(w: &[u8]) -> usize {
    8 + u64::from_le_bytes(w[..8].try_into().unwrap()) as usize
}

#[test]
fn bad_inputs_are_clear_errors_and_write_nothing() {
    let same = |s: String| s;
    let keep = |_: &mut Vec<u8>| {};
    let nan = |w: &mut Vec<u8>| {
        let at = header_len(w);
        w[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    };
    let cases: [(&str, PathBuf, &str); 7] = [
        (
            "missing tensor",
            broken("missing", &|s| s.replace("actor.4.bias", "actor.5.bias"), &keep),
            "tensor \"actor.5.bias\" is not in the weights file (it has: actor.0.bias, actor.0.weight",
        ),
        (
            "wrong shape",
            broken("shape", &|s| s.replace("\"actor.2.bias\"", "\"actor.4.bias\""), &keep),
            "tensor \"actor.4.bias\" has shape [128], expected [256] for layer 1's bias",
        ),
        (
            "layers that do not chain",
            broken("chain", &|s| s.replacen("actor.2.weight", "actor.4.weight", 1), &keep),
            "tensor \"actor.4.weight\" has shape [128, 256], expected [128, 512]: layer 0 has 512 outputs",
        ),
        (
            "unknown activation",
            broken("activation", &|s| s.replacen("\"elu\"", "\"gelu\"", 1), &keep),
            "layer 0: activation \"gelu\" is not one of",
        ),
        ("NaN weight", broken("nan", &same, &nan), "value 0 is not finite"),
        (
            "layout and input width",
            broken(
                "width",
                &|s| {
                    s.replace(
                        "source = \"last_action\"",
                        "source = \"joint_vel\"\n[[layout]]\nsource = \"height\"",
                    )
                },
                &keep,
            ),
            "the layout builds 49 values, the first layer takes 48",
        ),
        (
            "unknown source",
            broken("source", &|s| s.replace("\"up_axis\"", "\"gravity\""), &keep),
            "layout source 2: unknown source \"gravity\"",
        ),
    ];
    for (what, dir, message) in cases {
        let out = dir.join("out.img");
        let err = import(&dir.join("policy.import.toml"), &out).map(|_| ()).expect_err(what);
        let text = format!("{err:#}");
        assert!(text.contains(message), "{what}: {text}");
        assert!(!out.exists() && !dir.join("out.manifest.json").exists(), "{what}: something was written");
    }
}

#[test]
fn an_imported_policy_runs_in_the_commands_that_take_a_victim() {
    let dir = temp_dir("commands");
    let image = dir.join("legged_gym.img");
    import(&fixture().join("policy.import.toml"), &image).unwrap_or_else(|e| panic!("{e:#}"));
    let img = image.to_str().unwrap();
    let out = |name: &str| dir.join(name).display().to_string();
    let small = ["--episodes", "2", "--control-steps", "20"];
    let run =
        host_sim(&[&["run", "--robot", "anymal", "--policy", img, "--attack", "pgd"][..], &small].concat());
    assert!(run.unwrap_or_else(|e| panic!("run: {e:#}")).contains("reward per step"));
    let eval_out = out("eval");
    host_sim(&[&["eval", "--robot", "anymal", "--victim", img, "--out", &eval_out][..], &small].concat())
        .unwrap_or_else(|e| panic!("eval: {e:#}"));
    let heatmap_out = out("heatmap");
    host_sim(&["heatmap", "--robot", "anymal", "--victim", img, "--steps", "5", "--out", &heatmap_out])
        .unwrap_or_else(|e| panic!("heatmap: {e:#}"));
    let star_out = out("star");
    let star = ["train-star", "--robot", "anymal", "--victim", img, "--iterations", "1", "--envs", "2"];
    host_sim(&[&star[..], &["--steps", "10", "--out", &star_out, "--quiet"]].concat())
        .unwrap_or_else(|e| panic!("train-star: {e:#}"));
    let mask = format!("{star_out}/mask.img");
    let study_out = out("study");
    host_sim(
        &[
            &["star-study", "--robot", "anymal", "--victim", img, "--mask", &mask, "--out", &study_out][..],
            &small,
        ]
        .concat(),
    )
    .unwrap_or_else(|e| panic!("star-study: {e:#}"));
    for f in [
        format!("{eval_out}/attacks_raw.md"),
        format!("{heatmap_out}/heatmap.png"),
        format!("{study_out}/star_study.md"),
    ] {
        assert!(Path::new(&f).is_file(), "{f} not written");
    }
    // motion draws the shipped victim only, and says so.
    let e = host_sim::analysis::Shipped::load_with("anymal", Some(img)).map(|s| s.victim.fixed().is_none());
    assert!(e.unwrap_or_else(|e| panic!("{e:#}")), "the fixture is an imported policy");
}

#[test]
fn run_warns_of_a_mask_trained_against_another_victim_as_eval_does() {
    let dir = temp_dir("mask-warning");
    let image = dir.join("legged_gym.img");
    import(&fixture().join("policy.import.toml"), &image).unwrap_or_else(|e| panic!("{e:#}"));
    let mask = root().join("robots/anymal/mask.img");
    let (img, m) = (image.to_str().unwrap(), mask.to_str().unwrap());
    let args = ["run", "--robot", "anymal", "--policy", img, "--attack", "star", "--mask", m];
    let text = host_sim(&[&args[..], &["--episodes", "1", "--control-steps", "5"]].concat())
        .unwrap_or_else(|e| panic!("run: {e:#}"));
    let (policy, _) = host_sim::victim::PolicyImage::read(&image).unwrap();
    let unit = host_sim::robots::load_named("anymal").unwrap().attack_budget.unit;
    let eval_says = host_sim::provenance::star_mask_warnings(&mask, unit, policy.as_ref().digest());
    assert!(eval_says.iter().any(|w| w.contains("trained against another victim")), "{eval_says:?}");
    for w in &eval_says {
        assert!(text.contains(&format!("Warning: {w}")), "run does not say {w:?}:\n{text}");
    }
    // The shipped victim with its own mask: no warning.
    let shipped = root().join("robots/anymal/victim.img");
    let args = ["run", "--robot", "anymal", "--policy", shipped.to_str().unwrap(), "--attack", "star"];
    let text = host_sim(&[&args[..], &["--mask", m, "--episodes", "1", "--control-steps", "5"]].concat())
        .unwrap_or_else(|e| panic!("run: {e:#}"));
    assert!(!text.contains("Warning:"), "{text}");
}

/// Issue 32: the weights the spec names are an input of the path check (an `--out` or its
/// manifest over them is refused, the weights intact), `--out .` names the folder, and a
/// weights path that is a FIFO or a device is refused without being read.
#[test]
fn import_outputs_never_overwrite_the_weights_and_name_a_file() {
    let same = |s: String| s;
    let keep = |_: &mut Vec<u8>| {};
    let dir = broken("paths", &same, &keep);
    let spec = dir.join("policy.import.toml");
    let weights = std::fs::read(dir.join("policy.safetensors")).unwrap();
    let e = format!("{:#}", import(&spec, &dir.join("policy.safetensors")).unwrap_err());
    assert!(e.contains("the spec's weights") && e.contains("overwrite an input"), "{e}");
    // Weights named x.manifest.json: the manifest of --out x.img would replace them.
    let m = broken("paths-manifest", &|s: String| s.replace("policy.safetensors", "x.manifest.json"), &keep);
    std::fs::rename(m.join("policy.safetensors"), m.join("x.manifest.json")).unwrap();
    let e = format!("{:#}", import(&m.join("policy.import.toml"), &m.join("x.img")).unwrap_err());
    assert!(e.contains("image manifest") && e.contains("the spec's weights"), "{e}");
    assert_eq!(std::fs::read(m.join("x.manifest.json")).unwrap(), weights);
    for out in [Path::new("."), dir.as_path()] {
        let e = format!("{:#}", import(&spec, out).unwrap_err());
        assert!(e.contains("names a folder"), "{}: {e}", out.display());
    }
    let fifo = broken("paths-fifo", &|s: String| s.replace("policy.safetensors", "w.fifo"), &keep);
    assert!(std::process::Command::new("mkfifo").arg(fifo.join("w.fifo")).status().unwrap().success());
    let e = format!("{:#}", import(&fifo.join("policy.import.toml"), &fifo.join("x.img")).unwrap_err());
    assert!(e.contains("not a regular file"), "{e}");
    assert_eq!(std::fs::read(dir.join("policy.safetensors")).unwrap(), weights);
}
