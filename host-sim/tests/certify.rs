//! `host-sim certify` on a few states of the shipped ANYmal victim (issue 33, item 2): at
//! every state the certified bound is at least what PGD-20 with restarts reached, CROWN's
//! bound is at most IBP's, the radius is positive and verified (recomputed here with the
//! firmware's own functions from the observation the JSON records); a bad `--delta` is
//! refused with exit 2 and a message naming the flag.

use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::temp_dir;

use firmware::attack::BudgetSpec;
use firmware::certify::deviation::deviation_bound;
use firmware::certify::{budget, BoundMethod, VictimCertifyWork};
use firmware::obs::Observation;
use firmware::policy::Policy;
use host_sim::certify::StateRow;

fn host_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_host-sim")).args(args).output().unwrap()
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `certify` of the shipped ANYmal victim: 2 episodes of 12 steps, every 4th, delta 0.1.
fn certify_anymal(out: &Path, threads: &str) -> Output {
    let out = out.to_str().unwrap();
    let args = ["--episodes", "2", "--control-steps", "12", "--every", "4", "--delta", "0.1"];
    host_sim(&[&["certify", "--robot", "anymal"], &args[..], &["--threads", threads, "--out", out]].concat())
}

#[test]
fn certify_on_the_shipped_anymal_victim_is_sound_and_its_radius_verified() {
    let out = temp_dir("anymal");
    let o = certify_anymal(&out, "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in host_sim::certify::OUTPUTS {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let j = read_json(&out.join("certify.json"));
    let delta = j["delta"].as_f64().unwrap() as f32;
    let spec = {
        let unit = match j["budget"]["unit"].as_str().unwrap() {
            "raw" => firmware::attack::BudgetUnit::Raw,
            _ => firmware::attack::BudgetUnit::Normalised,
        };
        BudgetSpec::new(j["budget"]["eps"].as_f64().unwrap() as f32, unit)
    };
    let rows: Vec<StateRow> = serde_json::from_value(j["states"].clone()).unwrap();
    assert_eq!(rows.len(), 2 * 3, "steps 0, 4, 8 of two episodes");

    let shipped = host_sim::workspace::root().join("robots/anymal/victim.img");
    let victim = host_sim::victim::load_victim(&shipped).unwrap();
    let policy = Policy::new(victim.body.get()).unwrap();
    let mut work = Box::new(VictimCertifyWork::new());
    for r in &rows {
        let what = format!("episode {} step {}", r.episode, r.step);
        assert!(r.reached > 0.0, "{what}: PGD moved nothing");
        let [ibp, crown] = [&r.methods[0], &r.methods[1]];
        assert_eq!((ibp.method.as_str(), crown.method.as_str()), ("ibp", "crown"), "{what}");
        for m in &r.methods {
            assert!(
                m.bound >= r.reached,
                "{what} {}: bound {} under reached {}",
                m.method,
                m.bound,
                r.reached
            );
            assert!(m.radius > 0.0, "{what} {}: radius {}", m.method, m.radius);
            assert!(m.radius_bound <= delta, "{what} {}: {m:?}", m.method);
            // The radius, verified independently from the recorded observation.
            let obs = Observation::from_array(&r.obs.clone().try_into().unwrap());
            let method = if m.method == "ibp" { BoundMethod::Ibp } else { BoundMethod::Crown };
            let at = budget(BudgetSpec::new(m.radius, spec.unit), &policy).unwrap();
            let d = deviation_bound(&policy, &obs, &at, method, &mut *work).unwrap();
            assert!(
                d.bound <= delta,
                "{what} {}: bound {} at the radius over delta {delta}",
                m.method,
                d.bound
            );
            let at_budget = budget(spec, &policy).unwrap();
            let d = deviation_bound(&policy, &obs, &at_budget, method, &mut *work).unwrap();
            assert_eq!(d.bound, m.bound, "{what} {}: the recorded bound is not the firmware's", m.method);
        }
        assert!(crown.bound <= ibp.bound, "{what}: CROWN {} over IBP {}", crown.bound, ibp.bound);
        assert!(
            crown.radius >= ibp.radius,
            "{what}: CROWN's radius {} under IBP's {}",
            crown.radius,
            ibp.radius
        );
    }
    let md = std::fs::read_to_string(out.join("certify.md")).unwrap();
    assert!(md.contains("| ibp |") && md.contains("| crown |"), "{md}");

    // Deterministic: another thread count gives the same bytes.
    let again = temp_dir("anymal-again");
    let o = certify_anymal(&again, "1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in host_sim::certify::OUTPUTS {
        assert_eq!(
            std::fs::read(out.join(name)).unwrap(),
            std::fs::read(again.join(name)).unwrap(),
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn a_bad_delta_is_exit_2_with_the_reason() {
    let out = temp_dir("bad-delta");
    for delta in ["0", "-0.5", "nan", "inf", "abc"] {
        let flag = format!("--delta={delta}");
        let o = host_sim(&["certify", "--robot", "anymal", &flag, "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{flag}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("--delta") && e.contains("> 0"), "{flag}: {e}");
    }
    assert!(!out.join("certify.json").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_unsound_row_is_found() {
    let row = |bound: f32| StateRow {
        episode: 0,
        step: 4,
        obs: vec![0.0; 34],
        last_action: vec![0.0; 12],
        reached: 0.5,
        methods: vec![host_sim::certify::MethodRow {
            method: "crown".into(),
            bound,
            tightness: None,
            radius: 0.01,
            radius_refuted: Some(0.02),
            radius_bound: 0.05,
        }],
    };
    assert!(host_sim::certify::unsound(&[row(0.5), row(0.7)]).is_empty());
    let bad = host_sim::certify::unsound(&[row(0.7), row(0.4), row(f32::NAN)]);
    assert_eq!(bad.len(), 2, "{bad:?}");
    assert!(bad[0].contains("step 4") && bad[0].contains("crown"), "{bad:?}");
}

/// An imported policy (the Isaac Lab ANYmal ONNX fixture): sound at every state, and
/// without `--out` the outputs go to the folder named for the image, not under results/.
#[test]
fn certify_works_on_an_imported_policy_and_writes_beside_it() {
    let dir = temp_dir("imported");
    let image = dir.join("isaac.img");
    let onnx = host_sim::workspace::root().join("tests/fixtures/onnx/isaac_lab_anymal.onnx");
    let o = host_sim(&[
        "import",
        "--onnx",
        onnx.to_str().unwrap(),
        "--robot",
        "anymal",
        "--layout",
        "legged-gym",
        "--out",
        image.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = host_sim(&[
        "certify",
        "--robot",
        "anymal",
        "--policy",
        image.to_str().unwrap(),
        "--episodes",
        "1",
        "--control-steps",
        "9",
        "--every",
        "4",
        "--method",
        "crown-ibp",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("isaac-results/anymal");
    let j = read_json(&out.join("certify.json"));
    let rows: Vec<StateRow> = serde_json::from_value(j["states"].clone()).unwrap();
    assert_eq!(rows.iter().map(|r| r.step).collect::<Vec<_>>(), [0, 4, 8]);
    for r in &rows {
        assert_eq!(r.methods[1].method, "crown-ibp");
        assert!(r.methods.iter().all(|m| m.bound >= r.reached && m.radius > 0.0), "{r:?}");
        assert!(r.methods[1].bound <= r.methods[0].bound, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
