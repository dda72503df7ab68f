//! Fuzz-style properties of the readers of hostile files (issue 32): shard partials
//! (`read_partial`, then `merge`), plan files (`PlanFile::read`) and URDFs (`Urdf::parse`,
//! then `RobotModel::build`). Random bytes, mutated valid files and valid-looking files
//! with random figures never panic: each reader returns `Ok` or an `Err` with a message.
//! Whatever a partial reader accepts is within the ranges `Partial::validate` states.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use host_sim::shard::plan::PlanFile;
use host_sim::shard::{merge, read_partial, write_partial, Partial, TaskRecord, PARTIAL_FORMAT};
use host_sim::sim::model::RobotModel;
use host_sim::sim::urdf::Urdf;
use proptest::prelude::*;

/// A fresh folder under the system's temporary folder, one per case.
fn scratch(kind: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let d = std::env::temp_dir().join(format!(
        "host-sim-reader-fuzz-{}-{kind}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A run episode's record with the given figures.
fn run_record(reward: f64, velocity: f64, falls: u64, safe: u64, steps: u64) -> serde_json::Value {
    serde_json::json!({
        "mean_reward_per_step": reward, "mean_forward_velocity": velocity, "falls": falls,
        "safe_mode_entries": safe, "control_steps": steps, "trace_digest": 1u64,
    })
}

/// A sealed partial of shard `shard`/`shards` over `tasks` tasks, with `records` as its
/// tasks' records (task indices as given, not necessarily the shard's).
fn partial(
    shard: u32,
    shards: u32,
    tasks: usize,
    threads: usize,
    records: Vec<(usize, serde_json::Value)>,
) -> Partial {
    Partial {
        format: PARTIAL_FORMAT.into(),
        command: "run".into(),
        config: serde_json::json!({ "robot": "anymal" }),
        code: "fuzz".into(),
        artifacts: BTreeMap::from([("victim".into(), "00ff".into())]),
        shard,
        shards,
        tasks,
        wall_s: 1.0,
        threads,
        records: records
            .into_iter()
            .map(|(task, record)| TaskRecord { task, seconds: 0.1, record })
            .collect(),
        digest: String::new(),
    }
    .seal()
    .unwrap()
}

/// A valid partial's bytes (two shards of four tasks, shard 0).
fn valid_partial_bytes() -> Vec<u8> {
    let p =
        partial(0, 2, 4, 2, vec![(0, run_record(0.1, 0.8, 1, 0, 500)), (2, run_record(0.2, 0.9, 0, 0, 500))]);
    serde_json::to_vec(&p).unwrap()
}

/// Applies `edits` (position, byte, kind) to `bytes`: overwrite, insert or delete.
fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8, u8)]) -> Vec<u8> {
    for &(at, b, kind) in edits {
        if bytes.is_empty() {
            bytes.push(b);
            continue;
        }
        let at = at % bytes.len();
        match kind % 3 {
            0 => bytes[at] = b,
            1 => bytes.insert(at, b),
            _ => {
                bytes.remove(at);
            }
        }
    }
    bytes
}

/// Reads `bytes` as a partial file; an accepted partial is checked again against the
/// ranges its reader promises.
fn read_partial_bytes(bytes: &[u8]) -> Result<Partial, String> {
    let d = scratch("partial");
    let path = d.join("shard-0-of-2.json");
    std::fs::write(&path, bytes).unwrap();
    let got = read_partial(&path).map_err(|e| format!("{e:#}"));
    let _ = std::fs::remove_dir_all(&d);
    if let Ok(p) = &got {
        assert!(p.shard < p.shards && p.records.len() <= p.tasks);
        assert!(p.records.iter().all(|r| r.task < p.tasks && r.seconds.is_finite()));
    }
    got
}

/// Reads `bytes` as `plan.json`.
fn read_plan_bytes(bytes: &[u8]) -> Result<PlanFile, String> {
    let d = scratch("plan");
    std::fs::write(d.join("plan.json"), bytes).unwrap();
    let got = PlanFile::read(&d, host_sim::cli::merge::check_planned).map_err(|e| format!("{e:#}"));
    let _ = std::fs::remove_dir_all(&d);
    got
}

fn urdf_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/anymal/anymal.urdf");
    std::fs::read_to_string(path).unwrap()
}

/// Parses `text` as a URDF and builds its model; errors must have a message.
fn parse_and_build(text: &str) {
    match Urdf::parse(text, Path::new("fuzz.urdf")) {
        Ok(urdf) => {
            if let Err(e) = RobotModel::build(&urdf) {
                assert!(!e.to_string().is_empty());
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

fn figure() -> impl Strategy<Value = serde_json::Value> {
    prop_oneof![
        any::<f64>()
            .prop_map(|x| serde_json::Number::from_f64(x)
                .map_or(serde_json::Value::Null, serde_json::Value::Number)),
        (-1e3f64..1e3).prop_map(Into::into),
        any::<i64>().prop_map(Into::into),
        any::<u64>().prop_map(Into::into),
        prop::sample::select(vec!["NaN", "inf", "-inf", "x", ""]).prop_map(Into::into),
        Just(serde_json::Value::Null),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_a_reader(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = read_partial_bytes(&bytes);
        let _ = read_plan_bytes(&bytes);
        parse_and_build(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn a_mutated_partial_never_panics_and_an_edit_is_refused(
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8),
    ) {
        let valid = valid_partial_bytes();
        prop_assert!(read_partial_bytes(&valid).is_ok());
        let bytes = mutate(valid.clone(), &edits);
        let got = read_partial_bytes(&bytes);
        // An edit that changes the content (not only its layout) fails the digest.
        if let Ok(p) = got {
            let original: Partial = serde_json::from_slice(&valid).unwrap();
            prop_assert_eq!(p, original);
        }
    }

    #[test]
    fn partials_with_random_figures_are_sealed_and_still_checked(
        shard in prop_oneof![0u32..4, any::<u32>()],
        shards in prop_oneof![1u32..4, any::<u32>()],
        tasks in prop_oneof![0usize..6, any::<usize>()],
        threads in prop_oneof![1usize..4, any::<usize>()],
        figures in prop::collection::vec((any::<usize>(), figure(), figure(), figure(), figure(), figure()), 0..4),
    ) {
        let records: Vec<(usize, serde_json::Value)> = figures
            .into_iter()
            .map(|(task, r, v, f, s, n)| {
                let record = serde_json::json!({
                    "mean_reward_per_step": r, "mean_forward_velocity": v, "falls": f,
                    "safe_mode_entries": s, "control_steps": n, "trace_digest": 1u64,
                });
                (if tasks > 0 { task % tasks.min(8) } else { task }, record)
            })
            .collect();
        let p = partial(shard, shards, tasks, threads, records);
        let d = scratch("sealed");
        let path = write_partial(&d, &p).unwrap();
        let got = read_partial(&path);
        let _ = std::fs::remove_dir_all(&d);
        if let Ok(p) = got {
            for r in &p.records {
                let x = &r.record;
                let reward = x["mean_reward_per_step"].as_f64().unwrap();
                prop_assert!(reward.is_finite() && reward.abs() <= host_sim::shard::MAX_REWARD_PER_STEP);
                let v = x["mean_forward_velocity"].as_f64().unwrap();
                prop_assert!(v.is_finite() && v.abs() <= host_sim::shard::MAX_SPEED);
                let steps = x["control_steps"].as_u64().unwrap();
                prop_assert!(x["falls"].as_u64().unwrap() <= steps);
                prop_assert!(x["safe_mode_entries"].as_u64().unwrap() <= steps);
            }
            // Merging what was accepted never panics either (a lone shard of several is refused).
            let _ = merge(&[(path.clone(), p)]);
        }
    }

    #[test]
    fn plans_with_random_counts_never_panic(
        shards in any::<u32>(),
        threads in any::<usize>(),
        command in prop::collection::vec(prop::sample::select(vec!["run", "eval", "check", "--robot", "anymal", "--threads", "0", "x"]), 0..4),
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 0..4),
    ) {
        let plan = serde_json::json!({
            "command": command, "shards": shards, "threads": threads,
            "host_sim": "host-sim", "workdir": ".", "partials": "p",
        });
        let bytes = mutate(serde_json::to_vec(&plan).unwrap(), &edits);
        if let Ok(p) = read_plan_bytes(&bytes) {
            prop_assert!((1..=host_sim::shard::MAX_SHARDS).contains(&p.shards));
            prop_assert!(host_sim::cli_args::THREADS.contains(&p.threads));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_urdf_never_panics(
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..16),
    ) {
        let bytes = mutate(urdf_text().into_bytes(), &edits);
        parse_and_build(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn a_urdf_with_random_numbers_never_panics(
        values in prop::collection::vec(prop::sample::select(vec![
            "0", "-1", "1e308", "-1e308", "NaN", "inf", "-inf", "1e-320", "", "x", "1 2", "0 0 0",
        ]), 1..24),
        at in prop::collection::vec(any::<usize>(), 1..24),
    ) {
        // Replaces the contents of random quoted attribute values by hostile numbers.
        let text = urdf_text();
        let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
        let pairs: Vec<(usize, usize)> = quotes.chunks(2).filter(|c| c.len() == 2).map(|c| (c[0], c[1])).collect();
        let mut chosen: Vec<(usize, usize, &str)> = at
            .iter()
            .zip(&values)
            .map(|(i, v)| { let (a, b) = pairs[i % pairs.len()]; (a, b, *v) })
            .collect();
        chosen.sort_by_key(|c| std::cmp::Reverse(c.0));
        chosen.dedup_by_key(|c| c.0);
        let mut out = text.clone();
        for (a, b, v) in chosen {
            out.replace_range(a + 1..b, v);
        }
        parse_and_build(&out);
    }
}
