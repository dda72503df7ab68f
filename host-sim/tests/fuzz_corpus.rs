//! The host's fuzz targets (`host-sim/fuzz/targets.rs`, run by `scripts/fuzz.sh` under
//! cargo-fuzz) replayed over their committed corpus (`host-sim/fuzz/corpus/<target>/`) in
//! every `cargo test`: inputs that once found a bug stay regression tests on stable, and the
//! seeds (the shipped URDFs, a run's and an FGSM run's partials, a local plan) must still be
//! accepted by today's readers, so a changed format fails here until the seeds are made again.

use std::path::{Path, PathBuf};

#[allow(dead_code)]
#[path = "../fuzz/targets.rs"]
mod targets;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{}: no corpus", dir.display());
    files.into_iter().map(|f| (f.clone(), std::fs::read(&f).unwrap())).collect()
}

#[test]
fn every_corpus_input_replays_without_a_panic() {
    type Body = fn(&[u8]);
    let runs: [(&str, Body); 3] =
        [("urdf", targets::urdf), ("partial", targets::partial), ("plan", targets::plan)];
    for (target, body) in runs {
        for (file, bytes) in corpus(target) {
            eprintln!("{target}: {}", file.display());
            body(&bytes);
        }
    }
}

#[test]
fn the_seeds_are_accepted_by_todays_readers() {
    use host_sim::shard::plan::PlanFile;
    use host_sim::shard::Partial;
    use host_sim::sim::urdf::Urdf;
    for name in ["anymal.urdf", "aliengo.urdf"] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/urdf");
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        Urdf::parse(&text, Path::new(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    for (file, bytes) in
        corpus("partial").into_iter().filter(|(f, _)| f.extension().is_some_and(|e| e == "json"))
    {
        if file.file_name().unwrap().to_string_lossy().starts_with("seed-") {
            Partial::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e:#}", file.display()));
        }
    }
    for (file, bytes) in corpus("plan")
        .into_iter()
        .filter(|(f, _)| f.file_name().unwrap().to_string_lossy().starts_with("seed-"))
    {
        PlanFile::parse(std::str::from_utf8(&bytes).unwrap(), host_sim::cli::merge::check_planned)
            .unwrap_or_else(|e| panic!("{}: {e:#}", file.display()));
    }
}
