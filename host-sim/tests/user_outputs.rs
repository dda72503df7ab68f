//! Nothing of a user's overwrites what ships (issue 35): without `--out`, a command given a
//! policy other than the shipped ones writes into the folder named for it, never into
//! results/<robot>/; eval's tracked outputs are the same bytes run after run (wall times go
//! to the terminal and the ignored STEM.timing.json).

use std::path::{Path, PathBuf};

mod support;
use support::{host_sim_in_process as host_sim, workspace_root};

use host_sim::analysis::{default_out, policy_results_dir};

/// What marks a wall time in a file the commands write.
fn has_wall_time(text: &str) -> bool {
    ["\"wall_s\"", "s wall", "Wall time"].iter().any(|m| text.contains(m))
}

#[test]
fn a_users_policy_gets_its_own_folder_and_shipped_images_keep_results() {
    let shipped = workspace_root().join("robots/anymal/victim.img");
    assert_eq!(policy_results_dir("anymal", None), None);
    assert_eq!(policy_results_dir("anymal", Some(shipped.to_str().unwrap())), None);
    assert_eq!(
        policy_results_dir("anymal", Some("my_policy/policy.img")),
        Some(PathBuf::from("my_policy/policy-results/anymal"))
    );
    assert!(policy_results_dir("anymal", Some("nominal"))
        .unwrap()
        .ends_with("target/nominal-results/anymal"));
    let given = Path::new("somewhere");
    assert_eq!(default_out(Some(given), "anymal", Some("my_policy/policy.img")), given);
    assert!(default_out(None, "anymal", None).ends_with("results/anymal"));
}

#[test]
fn eval_of_a_users_policy_writes_beside_it_the_same_bytes_twice() {
    let dir = std::env::temp_dir().join(format!("host-sim-user-outputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let image = support::import_legged_gym(&dir);
    let shipped_table = workspace_root().join("results/anymal/attacks_raw.md");
    let before = std::fs::read(&shipped_table).ok();
    let args = ["eval", "--robot", "anymal", "--victim", image.to_str().unwrap(), "--quiet"];
    let small = ["--episodes", "2", "--control-steps", "20"];
    let out = dir.join("legged_gym-results/anymal");
    let mut runs = Vec::new();
    for _ in 0..2 {
        let printed = host_sim(&[&args[..], &small].concat()).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(printed.contains("s wall"), "the terminal keeps the wall time: {printed}");
        let files: Vec<(String, Vec<u8>)> = ["attacks_raw", "attacks_normalised"]
            .iter()
            .flat_map(|stem| ["md", "csv", "json"].map(|ext| format!("{stem}.{ext}")))
            .map(|name| {
                let bytes = std::fs::read(out.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
                (name, bytes)
            })
            .collect();
        for (name, bytes) in &files {
            assert!(!has_wall_time(&String::from_utf8_lossy(bytes)), "{name} holds a wall time");
        }
        let timing = std::fs::read_to_string(host_sim::timing::path(&out, "attacks_raw")).unwrap();
        assert!(timing.contains("\"wall_s\""), "{timing}");
        runs.push(files);
    }
    assert!(runs[0] == runs[1], "eval wrote other bytes the second time");
    assert_eq!(std::fs::read(&shipped_table).ok(), before, "the shipped results changed");
}

/// Every tracked file under results/ (as `git ls-files` lists them) is free of wall times
/// (`host-sim reproduce` keeps them in the untracked `results/reproduce.timing.json`).
#[test]
fn no_tracked_result_holds_a_wall_time() {
    let listed = std::process::Command::new("git")
        .args(["ls-files", "results"])
        .current_dir(workspace_root())
        .output()
        .expect("git ls-files");
    let files = String::from_utf8_lossy(&listed.stdout);
    let with: Vec<&str> = files
        .lines()
        .filter(|f| {
            std::fs::read(workspace_root().join(f)).is_ok_and(|b| has_wall_time(&String::from_utf8_lossy(&b)))
        })
        .collect();
    assert!(!files.is_empty() && with.is_empty(), "wall times in: {with:?}");
}

/// A trainer's manifest (and export-critic's) records as its `command` the binary's argv
/// joined by spaces, exactly as before the library stopped reading argv: the binary passes
/// it in.
#[test]
fn manifests_record_the_command_line_as_given() {
    let dir = std::env::temp_dir().join(format!("host-sim-command-line-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let exe = env!("CARGO_BIN_EXE_host-sim");
    let (star, critic) = (dir.join("star"), dir.join("critic.img"));
    let runs: [(Vec<String>, PathBuf); 2] = [
        (
            ["train-star", "--robot", "anymal", "--victim", "nominal", "--iterations", "1", "--envs", "2"]
                .iter()
                .map(|s| s.to_string())
                .chain(["--steps", "8", "--threads", "1", "--quiet", "--out"].map(String::from))
                .chain([star.display().to_string()])
                .collect(),
            star.join("manifest.json"),
        ),
        (
            ["export-critic", "--robot", "anymal", "--out"]
                .map(String::from)
                .into_iter()
                .chain([critic.display().to_string()])
                .collect(),
            critic.with_extension("manifest.json"),
        ),
    ];
    for (args, manifest) in runs {
        let out = std::process::Command::new(exe).args(&args).current_dir(workspace_root()).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
        assert_eq!(m["command"], serde_json::json!(format!("{exe} {}", args.join(" "))), "{args:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
