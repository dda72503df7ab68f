//! A trainer's output folder is locked while it trains (issue 32, class 5): with the folder
//! held (here by the test, as a first trainer would hold it), `train-victim`, `train-star`,
//! `train-adversary` and `defend` given the same `--out` are refused at once, naming the
//! folder and the holder, and write nothing there; once the holder lets go, a trainer runs.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("host-sim-out-lock-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn host_sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_host-sim")).args(args).output().unwrap()
}

/// A trainer's short-run arguments into `out` (1 iteration, 2 envs x 8 steps, ANYmal).
fn trainer_args<'a>(trainer: &'a [&'a str], out: &'a str) -> Vec<&'a str> {
    let mut a = trainer.to_vec();
    a.extend(["--robot", "anymal", "--iterations", "1", "--threads", "1", "--quiet", "--out", out]);
    a.extend(["--envs", "2", "--steps", "8", "--seed", "3"]);
    if trainer[0] == "defend" {
        a.extend(["--warmup", "1", "--eval-episodes", "1", "--eval-steps", "10"]);
    }
    a
}

#[test]
fn a_second_trainer_on_a_locked_out_folder_is_refused_at_once() {
    let trainers: [&[&str]; 4] =
        [&["train-victim"], &["train-star"], &["train-adversary", "--kind", "optimal"], &["defend"]];
    for trainer in trainers {
        let dir = scratch(trainer[0]);
        let out = dir.display().to_string();
        let held = host_sim::out_lock::lock(&dir).unwrap();
        let started = Instant::now();
        let run = host_sim(&trainer_args(trainer, &out));
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{trainer:?} ran on a locked folder: {stderr}");
        assert!(started.elapsed() < Duration::from_secs(60), "{trainer:?} waited for the lock");
        assert!(stderr.contains(&out) && stderr.contains("in use by"), "{trainer:?}: {stderr}");
        assert!(stderr.contains(&format!("pid {} host ", std::process::id())), "{trainer:?}: {stderr}");
        let written: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(
            written,
            vec![std::ffi::OsString::from(".lock")],
            "{trainer:?} wrote into a locked folder"
        );
        drop(held);
        if trainer[0] == "train-victim" {
            // Unlocked, the same command trains and leaves no lock behind.
            let run = host_sim(&trainer_args(trainer, &out));
            assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
            assert!(!dir.join(".lock").exists());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
