//! `host-sim reproduce` end to end, as a user runs it (the binary), on its smoke budget:
//! every file the index links exists, and `--retrain` evaluates the artifacts it trained.

use std::path::Path;
use std::process::Command;

fn reproduce(out: &Path, extra: &[&str]) -> String {
    let run = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(["reproduce", "--smoke", "--robot", "aliengo", "--threads", "2", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("host-sim runs");
    assert!(run.status.success(), "reproduce failed: {}", String::from_utf8_lossy(&run.stderr));
    std::fs::read_to_string(out.join("README.md")).expect("the index is written")
}

fn linked_files(index: &str) -> Vec<String> {
    index.split("](").skip(1).filter_map(|s| s.split(')').next()).map(str::to_string).collect()
}

#[test]
fn the_index_links_only_files_that_exist() {
    let out = std::env::temp_dir().join(format!("reproduce-smoke-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let index = reproduce(&out, &[]);
    let files = linked_files(&index);
    assert!(files.len() >= 8, "{index}");
    assert!(
        index.contains("(UTC) from ") && index.contains(" cores"),
        "the index says when, from what, where: {index}"
    );
    for f in files.iter().filter(|f| !index.contains(&format!("[`{f}`]({f}): not generated"))) {
        let meta = std::fs::metadata(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 0, "{f} is empty");
    }
    assert!(files.iter().any(|f| f == "aliengo/report.html"), "the page is indexed: {index}");
    for png in ["heatmap.png", "motion.png", "sweep.png", "victim_curve.png"] {
        let bytes = std::fs::read(out.join("aliengo").join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}");
    }
}

#[test]
fn retrain_evaluates_what_it_trained() {
    let out = std::env::temp_dir().join(format!("reproduce-retrain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let index = reproduce(&out, &["--retrain"]);
    let fresh = out.join("retrained/robots/aliengo");
    assert!(fresh.join("victim.img").is_file() && fresh.join("mask.img").is_file());
    assert!(index.contains("retrained artifacts"), "{index}");
    // One smoke iteration: the curves say so, the shipped ones have hundreds.
    assert!(index.contains("over 1 iterations"), "{index}");
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("aliengo/attacks_raw.json")).unwrap())
            .unwrap();
    assert!(table["victim"].as_str().unwrap().contains("retrained"), "{}", table["victim"]);
}
