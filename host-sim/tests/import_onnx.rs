//! `host-sim import --onnx` (issue 35): actors exported the way Isaac Lab and rsl_rl 6.1.0
//! export them (tests/fixtures/onnx, scripts/make_onnx_fixture.py) import with one command and give
//! onnxruntime's committed actions through `host-sim act`; a spec overrides the defaults;
//! unsupported ops, batch sizes and graphs are refused naming the node and op; malformed
//! files are clear errors that write nothing. No Python is needed.

use std::path::{Path, PathBuf};

mod support;
use support::{host_sim_in_process as host_sim, temp_dir};

use prost::Message;

use host_sim::image_io::ImageBytes;
use host_sim::import::onnx::proto::ModelProto;
use host_sim::import::onnx::{OnnxError, OnnxOptions};
use host_sim::import::ImportError;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/onnx")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(fixtures().join("reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
    let row = |r: &serde_json::Value| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    v.as_array().unwrap().iter().map(row).collect()
}

/// `host-sim act IMG --obs` on the model's committed observations: the worst absolute error
/// against onnxruntime, each value within `1e-5 + 1e-5 |ref|`.
fn act_against_onnxruntime(dir: &Path, image: &Path, model: &str) -> f64 {
    let doc = reference();
    let case = &doc["models"][model];
    let (obs, want) = (rows(&case["obs"]), rows(&case["actions"]));
    assert_eq!((obs.len(), want.len()), (8, 8), "{model}: 8 committed cases");
    let csv: String =
        obs.iter().map(|r| r.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(",") + "\n").collect();
    let (obs_path, out) = (dir.join("obs.csv"), dir.join("actions.csv"));
    std::fs::write(&obs_path, csv).unwrap();
    host_sim(&["act", s(image), "--obs", s(&obs_path), "--out", s(&out)]).unwrap_or_else(|e| panic!("{e:#}"));
    let text = std::fs::read_to_string(&out).unwrap();
    let got: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(got.len(), want.len(), "{model}: one row per observation");
    let mut worst = 0.0f64;
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g.len(), 12, "{model} case {k}");
        for (j, (g, w)) in g.iter().zip(w).enumerate() {
            let err = (g - w).abs();
            assert!(
                err <= 1e-5 + 1e-5 * w.abs(),
                "{model} case {k} action {j}: {g} against onnxruntime's {w}"
            );
            worst = worst.max(err);
        }
    }
    worst
}

fn import_onnx(model: &Path, out: &Path, extra: &[&str]) -> anyhow::Result<String> {
    let mut args = vec!["import", "--onnx", s(model), "--out", s(out)];
    args.extend_from_slice(extra);
    host_sim(&args)
}

#[test]
fn isaac_lab_and_rsl_rl_exports_import_with_one_command_and_give_onnxruntimes_actions() {
    let models = [
        ("isaac_lab_anymal.onnx", serde_json::json!([48, 128, 128, 128, 12])),
        ("isaac_lab_anymal_opset11.onnx", serde_json::json!([48, 128, 128, 128, 12])),
        ("rsl_rl_6.1.0.onnx", serde_json::json!([48, 64, 32, 12])),
    ];
    for (model, widths) in models {
        let dir = temp_dir(model);
        let image = dir.join("policy.img");
        let said =
            import_onnx(&fixtures().join(model), &image, &["--robot", "anymal", "--layout", "legged-gym"])
                .unwrap_or_else(|e| panic!("{model}: {e:#}"));
        assert!(said.contains("shaped image, format 2") && said.contains("48 values in"), "{said}");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("policy.manifest.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["widths"], widths, "{model}");
        assert!(manifest["onnx"].as_str().unwrap().ends_with(model));
        assert!(manifest["command"].as_str().unwrap().contains("--layout legged-gym"));
        // The normaliser is folded into the image's, not dropped.
        let bytes = ImageBytes::read(&image).unwrap();
        let parts = firmware::shaped_image::parse(bytes.bytes()).unwrap().parts;
        assert!(parts.obs_mean.iter().any(|m| *m != 0.0) && parts.obs_var.iter().any(|v| *v != 1.0));
        assert_eq!(parts.out_scale, &[0.5; 12], "legged_gym's action scale");
        let worst = act_against_onnxruntime(&dir, &image, model);
        eprintln!("{model}: largest action error against onnxruntime {worst:.3e}");
    }
}

#[test]
fn the_legged_gym_preset_is_the_layout_of_the_legged_gym_fixture_spec() {
    let spec = host_sim::import::spec::ImportSpec::read(&fixtures().join("../legged_gym/policy.import.toml"))
        .unwrap();
    assert_eq!(firmware::layout::Layout::legged_gym(), spec.layout().unwrap());
}

#[test]
fn matmul_add_mul_sub_tanh_relu_leaky_relu_identity_and_a_dynamic_batch_import() {
    let dir = temp_dir("ops");
    let image = dir.join("ops.img");
    import_onnx(&fixtures().join("ops.onnx"), &image, &["--robot", "anymal", "--layout", "legged-gym"])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let worst = act_against_onnxruntime(&dir, &image, "ops.onnx");
    eprintln!("ops.onnx: largest action error against onnxruntime {worst:.3e}");
}

#[test]
fn a_joint_order_reorders_the_joint_inputs_and_the_outputs_into_the_robots() {
    // Isaac Lab's ANYmal order: by joint type, legs LF, LH, RF, RH.
    let names = [
        "LF_HAA", "LH_HAA", "RF_HAA", "RH_HAA", "LF_HFE", "LH_HFE", "RF_HFE", "RH_HFE", "LF_KFE", "LH_KFE",
        "RF_KFE", "RH_KFE",
    ];
    let robot = [
        "LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE", "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA",
        "RH_HFE", "RH_KFE",
    ];
    let perm: Vec<usize> = names.iter().map(|n| robot.iter().position(|r| r == n).unwrap()).collect();
    let dir = temp_dir("joint-order");
    let image = dir.join("policy.img");
    let order = names.join(",");
    import_onnx(
        &fixtures().join("isaac_lab_anymal.onnx"),
        &image,
        &["--robot", "anymal", "--layout", "legged-gym", "--joint-order", &order],
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    // The policy's inputs, its joint blocks (12.., 24.., 36..) moved into the robot's order;
    // the image's action j is the policy's output i where perm[i] = j.
    let doc = reference();
    let case = &doc["models"]["isaac_lab_anymal.onnx"];
    let (obs, want) = (rows(&case["obs"]), rows(&case["actions"]));
    let bytes = ImageBytes::read(&image).unwrap();
    let parts = firmware::shaped_image::parse(bytes.bytes()).unwrap().parts;
    let policy = firmware::imported::ImportedPolicy::new(&parts).unwrap();
    let mut work = firmware::shaped::Workspace::new();
    for (x, a) in obs.iter().zip(&want) {
        let mut y: Vec<f32> = x.iter().map(|v| *v as f32).collect();
        for start in [12, 24, 36] {
            for (i, p) in perm.iter().enumerate() {
                y[start + p] = x[start + i] as f32;
            }
        }
        let got = policy.act_layout(&y, &mut work).unwrap();
        for (i, p) in perm.iter().enumerate() {
            let (g, w) = (f64::from(got.0[*p]), a[i]);
            assert!((g - w).abs() <= 1e-5 + 1e-5 * w.abs(), "policy joint {i} (robot {p}): {g} against {w}");
        }
    }
    let err = import_onnx(
        &fixtures().join("isaac_lab_anymal.onnx"),
        &dir.join("x.img"),
        &["--robot", "anymal", "--layout", "legged-gym", "--joint-order", "LF_HAA,LF_HAA"],
    )
    .unwrap_err();
    assert!(format!("{err:#}").contains("2 names, the robot has 12 joints"), "{err:#}");
}

#[test]
fn a_spec_overrides_the_defaults_and_disagreeing_flags_are_refused() {
    let dir = temp_dir("spec");
    let spec = dir.join("overrides.toml");
    let offset = "[0.1, 0.4, -0.6, -0.1, 0.4, -0.6, 0.1, -0.4, 0.6, -0.1, -0.4, 0.6]";
    std::fs::write(&spec, format!("robot = \"anymal\"\nlayout = \"legged-gym\"\n[action]\nscale = 0.25\noffset = {offset}\nstd = 0.3\n"))
        .unwrap();
    let image = dir.join("policy.img");
    host_sim(&["import", s(&spec), "--onnx", s(&fixtures().join("ops.onnx")), "--out", s(&image)])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let bytes = ImageBytes::read(&image).unwrap();
    let parts = firmware::shaped_image::parse(bytes.bytes()).unwrap().parts;
    assert_eq!(parts.out_scale, &[0.25; 12]);
    assert_eq!(parts.out_std, &[0.3; 12]);
    assert_eq!(parts.out_offset[0], 0.1);
    // The actions do not depend on the action map.
    act_against_onnxruntime(&dir, &image, "ops.onnx");

    let err = host_sim(&[
        "import",
        s(&spec),
        "--onnx",
        s(&fixtures().join("ops.onnx")),
        "--robot",
        "aliengo",
        "--out",
        s(&dir.join("x.img")),
    ])
    .unwrap_err();
    assert!(format!("{err:#}").contains("disagree"), "{err:#}");
    // A spec's normaliser on a graph that has one would apply two.
    std::fs::write(
        &spec,
        "robot = \"anymal\"\nlayout = \"legged-gym\"\n[normaliser]\nmean = 0.0\nvar = 1.0\n",
    )
    .unwrap();
    let err = host_sim(&[
        "import",
        s(&spec),
        "--onnx",
        s(&fixtures().join("isaac_lab_anymal.onnx")),
        "--out",
        s(&dir.join("x.img")),
    ])
    .unwrap_err();
    assert!(format!("{err:#}").contains("has a normaliser"), "{err:#}");
    assert!(!dir.join("x.img").exists());
    // Without a layout, the error names the presets.
    let err =
        import_onnx(&fixtures().join("ops.onnx"), &dir.join("x.img"), &["--robot", "anymal"]).unwrap_err();
    assert!(format!("{err:#}").contains("--layout legged-gym"), "{err:#}");
}

/// ops.onnx, decoded, changed by `edit`, written to `dir`.
fn edited(dir: &Path, name: &str, edit: impl FnOnce(&mut ModelProto)) -> PathBuf {
    let mut model = ModelProto::decode(&std::fs::read(fixtures().join("ops.onnx")).unwrap()[..]).unwrap();
    edit(&mut model);
    let path = dir.join(name);
    std::fs::write(&path, model.encode_to_vec()).unwrap();
    path
}

fn build(path: &Path) -> Result<host_sim::import::Imported, ImportError> {
    let args = OnnxOptions {
        onnx: Some(path.into()),
        robot: Some("anymal".into()),
        layout: Some("legged-gym".into()),
        joint_order: None,
    };
    host_sim::import::onnx::build(path, &args, None)
}

#[test]
fn an_unsupported_op_is_refused_naming_the_node_and_the_op() {
    let dir = temp_dir("unsupported");
    let path = edited(&dir, "sigmoid.onnx", |m| {
        let node = m.graph.as_mut().unwrap().node.iter_mut().find(|n| n.name == "tanh0").unwrap();
        node.op_type = "Sigmoid".into();
    });
    match build(&path) {
        Err(ImportError::Onnx(OnnxError::Unsupported { node, op, .. })) => {
            assert_eq!((node.as_str(), op.as_str()), ("tanh0", "Sigmoid"));
        }
        other => panic!("expected an unsupported-op error, got {other:?}"),
    }
    let out = dir.join("sigmoid.img");
    let err = import_onnx(&path, &out, &["--robot", "anymal", "--layout", "legged-gym"]).unwrap_err();
    assert!(format!("{err:#}").contains("node \"tanh0\" (op Sigmoid) is not supported"), "{err:#}");
    assert!(!out.exists(), "a refused import writes nothing");

    // A branch (a node reading the input a second time) is not a chain.
    let path = edited(&dir, "branch.onnx", |m| {
        let node = m.graph.as_mut().unwrap().node.iter_mut().find(|n| n.name == "add0").unwrap();
        node.input[1] = "obs".into();
    });
    let err = build(&path).unwrap_err();
    assert!(
        matches!(&err, ImportError::Onnx(OnnxError::Unsupported { node, op, .. }) if node == "add0" && op == "Add"),
        "{err}"
    );

    // A fixed batch of 2.
    let path = edited(&dir, "batch2.onnx", |m| {
        let input = &mut m.graph.as_mut().unwrap().input[0];
        let dim =
            &mut input.r#type.as_mut().unwrap().tensor_type.as_mut().unwrap().shape.as_mut().unwrap().dim[0];
        dim.dim_value = Some(2);
        dim.dim_param = None;
    });
    let err = build(&path).unwrap_err();
    assert!(err.to_string().contains("batch dimension 2"), "{err}");

    // An op outside the default domain, and a Gemm with the input transposed.
    let path =
        edited(&dir, "domain.onnx", |m| m.graph.as_mut().unwrap().node[0].domain = "com.microsoft".into());
    assert!(
        matches!(build(&path), Err(ImportError::Onnx(OnnxError::Unsupported { node, .. })) if node == "norm_mul")
    );
    let path = edited(&dir, "trans_a.onnx", |m| {
        let node = m.graph.as_mut().unwrap().node.iter_mut().find(|n| n.name == "gemm1").unwrap();
        node.attribute.push(host_sim::import::onnx::proto::AttributeProto {
            name: "transA".into(),
            r#type: 2,
            i: 1,
            ..Default::default()
        });
    });
    assert!(build(&path).unwrap_err().to_string().contains("transA"));

    // A normaliser that multiplies input 5 by -1 (a negative divisor), and one of the wrong width.
    let path = edited(&dir, "negative.onnx", |m| {
        let t = m.graph.as_mut().unwrap().initializer.iter_mut().find(|t| t.name == "scale").unwrap();
        t.raw_data[20..24].copy_from_slice(&(-1.0f32).to_le_bytes());
    });
    let err = build(&path).unwrap_err();
    assert!(matches!(err, ImportError::Onnx(OnnxError::Normaliser { index: 5, .. })), "{err}");
    let path = edited(&dir, "width.onnx", |m| {
        let t = m.graph.as_mut().unwrap().initializer.iter_mut().find(|t| t.name == "scale").unwrap();
        t.dims = vec![1, 47];
        t.raw_data.truncate(47 * 4);
    });
    let err = build(&path).unwrap_err();
    assert!(
        matches!(&err, ImportError::Onnx(OnnxError::Unsupported { node, op, .. }) if node == "norm_mul" && op == "Mul"),
        "{err}"
    );
}

#[test]
fn malformed_files_are_clear_errors_never_panics() {
    let dir = temp_dir("malformed");
    let good = std::fs::read(fixtures().join("ops.onnx")).unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("truncated.onnx", good[..good.len() / 2].to_vec()),
        ("empty.onnx", Vec::new()),
        ("text.onnx", b"this is not a protobuf \xff\xff\xff\xff".to_vec()),
        ("garbage.onnx", (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect()),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let out = dir.join(format!("{name}.img"));
        let err = import_onnx(&path, &out, &["--robot", "anymal", "--layout", "legged-gym"])
            .expect_err(&format!("{name} imported"));
        let text = format!("{err:#}");
        assert!(text.contains(name), "{name}: the error names the file: {text}");
        assert!(!out.exists(), "{name}: nothing written");
    }
    // Every prefix of a valid file is an error or a model, never a panic.
    for len in (0..good.len()).step_by(97) {
        let path = dir.join("prefix.onnx");
        std::fs::write(&path, &good[..len]).unwrap();
        assert!(build(&path).is_err(), "a {len}-byte prefix imported");
    }
    // An initializer in an external file that is missing.
    let path = dir.join("isaac_lab_anymal.onnx");
    std::fs::copy(fixtures().join("isaac_lab_anymal.onnx"), &path).unwrap();
    let err = build(&path).unwrap_err();
    assert!(err.to_string().contains("isaac_lab_anymal.onnx.data"), "{err}");
}

/// Issue 35: nothing of a user's is overwritten. The ONNX actor's external data file (named
/// inside the model) is an input of the path check: an `--out` onto it is refused before
/// anything is written, and the file keeps its bytes.
#[test]
fn an_out_onto_the_models_external_data_is_refused() {
    let dir = temp_dir("external-data");
    for f in ["isaac_lab_anymal.onnx", "isaac_lab_anymal.onnx.data"] {
        std::fs::copy(fixtures().join(f), dir.join(f)).unwrap();
    }
    let data = dir.join("isaac_lab_anymal.onnx.data");
    let before = std::fs::read(&data).unwrap();
    let e = import_onnx(
        &dir.join("isaac_lab_anymal.onnx"),
        &data,
        &["--robot", "anymal", "--layout", "legged-gym"],
    )
    .expect_err("an --out onto the external data must be refused");
    assert!(format!("{e:#}").contains("external data"), "{e:#}");
    assert_eq!(std::fs::read(&data).unwrap(), before);
}

/// Issue 35 item 6: an ONNX actor imported the Isaac Lab way goes the whole way, through the
/// PIL link too: `pil --native` (the controller behind `host-sim serve`) runs it with `run`'s
/// trajectories, bit for bit.
#[test]
fn an_onnx_import_runs_behind_the_pil_link_as_run_runs_it() {
    let dir = temp_dir("pil-imported");
    let image = dir.join("policy.img");
    import_onnx(
        &fixtures().join("isaac_lab_anymal.onnx"),
        &image,
        &["--robot", "anymal", "--layout", "legged-gym"],
    )
    .unwrap();
    let mut pil = host_sim::pil::PilOptions::new("anymal");
    pil.policy = Some(s(&image).to_string());
    pil.attack = "fgsm".into();
    pil.control_steps = 40;
    pil.native = true;
    pil.server = Some(PathBuf::from(env!("CARGO_BIN_EXE_host-sim")));
    let row = host_sim::pil::run(&pil).unwrap().rows.remove(0);
    let mut run = host_sim::run_cmd::RunOptions::new("anymal");
    run.policy = s(&image).to_string();
    run.attack = "fgsm".into();
    run.control_steps = 40;
    run.episodes = pil.episodes;
    run.threads = Some(1);
    let want = host_sim::run_cmd::run(&run).unwrap().trace_digest;
    assert_eq!(row.run.trace_digest, want, "the ONNX policy over the link and run differ");
    assert_eq!(row.mcu.control_ticks, 40 * u64::from(pil.episodes));
}
