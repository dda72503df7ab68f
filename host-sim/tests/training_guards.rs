//! Guards for the trainers (issue 31, item 2): what must not change when their code moves.
//!
//! - Every shipped checkpoint (`robots/*/training/**/*.bin`) loads through its trainer's
//!   checkpoint code and re-saves byte for byte ([`SHIPPED_CHECKPOINTS`] lists them all,
//!   with the digest of each file; a file in an older format version, which today's code
//!   re-saves in the current one, has the digest of that re-saved form committed instead).
//! - A short run of each trainer, through the `host-sim` binary's command line (2
//!   iterations, 2 envs x 8 steps), gives the committed digests of its weights image and of
//!   its learning curve's deterministic columns ([`SHORT_RUNS`]).
//! - Resumed after 1 iteration, each trainer gives the uninterrupted run's outputs and final
//!   checkpoint (timings aside). The STAR defense and SA-PPO have that test already, through
//!   the same command-line code (`host-sim/learning/src/defend/tests.rs`,
//!   `tiny_defend_run_checkpoints_and_resumes_exactly` and
//!   `tiny_sa_ppo_run_regularises_after_the_warmup_and_resumes_exactly`), so here they get
//!   the digest only. State-level resume tests also live beside each trainer
//!   (`ppo/trainer_tests.rs`, `star_train/tests.rs`, `adv_train/tests.rs`).
//!
//! ## Regenerating the digests
//!
//! Only when a trainer's results change on purpose (a new default, a new curve column):
//!
//! ```text
//! cargo test -p host-sim --test training_guards -- --nocapture
//! ```
//!
//! prints one `actual` line per trainer (and per shipped checkpoint) in the form of the
//! constants below; a failing test prints its own. Paste the lines of what changed into
//! [`SHORT_RUNS`] / [`SHIPPED_CHECKPOINTS`] and say in the commit message what changed and
//! why. No environment variable turns a check off.

use std::path::{Path, PathBuf};
use std::process::Command;

use firmware::obs::{NUM_JOINTS, OBS_DIM};
use host_sim::adv_train::AdversaryKind;
use host_sim::{adv_train, defend, ppo, star_train};

/// The short runs: trainer, digest of its weights image, digest of its curve's
/// deterministic columns (FNV-1a 64, [`fnv`]). Each is [`short_run_args`]`(trainer)`.
///
/// Regenerate: see the module notes (`cargo test -p host-sim --test training_guards --
/// --nocapture` prints the `actual` lines). The lead changes `train-star`'s defaults on
/// purpose: update its line then.
const SHORT_RUNS: &[(&str, u64, u64)] = &[
    ("train-victim", 0xa0e6cff8916ee60b, 0xd8fa2baf5250694f),
    ("train-star", 0xf95d458b2bf81628, 0xcccd73a56cb996d4),
    ("train-adversary-optimal", 0xbd5718263d6d0d97, 0x35103cc694421e76),
    ("train-adversary-pa-ad", 0x03d0b9a34e9e364f, 0x668e44f7205f0747),
    ("defend-star", 0x1886ce98e4be83be, 0xae1f2ec3f4eb9183),
    ("defend-control", 0xf6e75637f42271f2, 0xf242f5f8abd5430a),
    ("defend-sa-ppo", 0xc84e88aab5671580, 0x0dd59d39845f0cf8),
];

/// Every shipped checkpoint: path under the workspace root, FNV-1a 64 of the file, and how
/// it re-saves through today's checkpoint code: `None` byte for byte (the file is in the
/// current format version), `Some(digest)` in the current version (these bytes' digest).
const SHIPPED_CHECKPOINTS: &[(&str, u64, Option<u64>)] = &[
    ("robots/aliengo/training/checkpoint.bin", 0xe40e33379a621718, None),
    ("robots/aliengo/training/defended_checkpoint.bin", 0xe62ce31883820d02, None),
    ("robots/aliengo/training/defense-control/checkpoint.bin", 0x4fab48131a3f77b1, None),
    ("robots/aliengo/training/defense-sa-ppo/checkpoint.bin", 0xbd4484f3488aaef1, None),
    ("robots/aliengo/training/optimal_checkpoint.bin", 0x8062c11fec3f8af2, None),
    ("robots/aliengo/training/pa-ad_checkpoint.bin", 0xd39a05ef2659184a, None),
    ("robots/aliengo/training/star_checkpoint.bin", 0x11d32f9698f3bc90, None),
    ("robots/aliengo/training/star_normalised_checkpoint.bin", 0xab486ddb9c60adfb, None),
    ("robots/anymal/training/checkpoint.bin", 0x31dc1976b4ec4e85, None),
    ("robots/anymal/training/defended_checkpoint.bin", 0x1930282edf9ec479, None),
    ("robots/anymal/training/defense-control/checkpoint.bin", 0xd77af3e12d6b7d09, None),
    ("robots/anymal/training/defense-sa-ppo/checkpoint.bin", 0x5f41e6f53bd546fd, None),
    ("robots/anymal/training/optimal_checkpoint.bin", 0xf9e748650cebb9ae, None),
    ("robots/anymal/training/pa-ad_checkpoint.bin", 0xfcfccf42e3f578ff, None),
    ("robots/anymal/training/star_checkpoint.bin", 0x78f4e733b4d0fb9b, None),
    ("robots/anymal/training/star_normalised_checkpoint.bin", 0xf740f076d1620776, None),
];

/// The command line of `trainer`'s short run (2 iterations, 2 envs x 8 control steps, the
/// shipped ANYmal victim), into `out`; `iterations` overrides the count and `resume`
/// continues from a checkpoint (the run's other settings then come from it).
fn short_run_args(trainer: &str, out: &Path, iterations: u64, resume: Option<&Path>) -> Vec<String> {
    let it = iterations.to_string();
    let mut a: Vec<String> = match trainer {
        "train-victim" => vec!["train-victim".into()],
        "train-star" => vec!["train-star".into()],
        "train-adversary-optimal" => vec!["train-adversary".into()],
        "train-adversary-pa-ad" => vec!["train-adversary".into()],
        t if t.starts_with("defend-") => vec!["defend".into()],
        t => panic!("no short run for {t}"),
    };
    a.extend(["--robot", "anymal", "--iterations", &it, "--threads", "1", "--quiet"].map(String::from));
    a.extend(["--out".to_string(), out.display().to_string()]);
    if let Some(r) = resume {
        a.extend(["--resume".to_string(), r.display().to_string()]);
        return a;
    }
    a.extend(["--envs", "2", "--steps", "8", "--seed", "3"].map(String::from));
    match trainer {
        "train-adversary-optimal" => a.extend(["--kind", "optimal"].map(String::from)),
        "train-adversary-pa-ad" => a.extend(["--kind", "pa-ad"].map(String::from)),
        "defend-star" => a.extend(["--warmup", "1"].map(String::from)),
        // The clean fine-tuning control: STAR never switched on (warm-up = iterations).
        "defend-control" => a.extend(["--warmup", "2"].map(String::from)),
        "defend-sa-ppo" => {
            a.extend(["--method", "sa-ppo", "--smooth-steps", "3", "--warmup", "1"].map(String::from))
        }
        _ => {}
    }
    if trainer.starts_with("defend-") {
        a.extend(["--eval-episodes", "1", "--eval-steps", "10"].map(String::from));
    }
    a
}

/// The weights image a trainer writes into its output folder.
fn image_name(trainer: &str) -> &'static str {
    match trainer {
        "train-victim" => "victim.bin",
        "train-star" => "mask.img",
        "train-adversary-optimal" => "optimal.img",
        "train-adversary-pa-ad" => "pa-ad.img",
        _ => "defended.img",
    }
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("host-sim sits in the workspace").to_path_buf()
}

/// A fresh scratch folder for `name`, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("training-guards-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the `host-sim` binary from the workspace root; panics with its output on failure.
fn host_sim(args: &[String]) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .args(args)
        .current_dir(workspace())
        .output()
        .expect("starting host-sim");
    assert!(
        out.status.success(),
        "host-sim {} failed ({}):\n{}\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// FNV-1a 64.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The columns of a learning curve that depend on the machine, not the run.
const TIMING_COLUMNS: [&str; 3] = ["env_steps_per_s", "sim_s", "update_s"];

/// A learning curve without its timing columns: the header and rows as CSV text.
fn deterministic_curve(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert!(TIMING_COLUMNS.iter().all(|t| header.contains(t)), "{}: {header:?}", path.display());
    let keep = |row: &str| -> String {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{}: {row}", path.display());
        let kept: Vec<&str> =
            cells.iter().zip(&header).filter(|(_, h)| !TIMING_COLUMNS.contains(h)).map(|(c, _)| *c).collect();
        kept.join(",")
    };
    std::iter::once(keep(&header.join(","))).chain(lines.map(keep)).collect::<Vec<_>>().join("\n")
}

/// What a short run leaves that must not depend on the machine: its weights image, its
/// curve without timings, and its final checkpoint re-encoded with every timing zeroed.
struct Outputs {
    image: Vec<u8>,
    curve: String,
    checkpoint: Vec<u8>,
}

impl Outputs {
    fn read(trainer: &str, dir: &Path) -> Self {
        let image = std::fs::read(dir.join(image_name(trainer))).unwrap();
        let curve = deterministic_curve(&dir.join("curve.csv"));
        let checkpoint = checkpoint_without_timings(trainer, &dir.join("checkpoint.bin"));
        Self { image, curve, checkpoint }
    }

    /// The line of [`SHORT_RUNS`] these outputs give.
    fn line(&self, trainer: &str) -> String {
        format!("(\"{trainer}\", {:#018x}, {:#018x}),", fnv(&self.image), fnv(self.curve.as_bytes()))
    }
}

/// Zeroes the timings of a PPO state (wall time, per-iteration rates and times).
fn untimed_ppo(s: &mut ppo::TrainState) {
    s.wall_s = 0.0;
    for h in &mut s.history {
        (h.steps_per_s, h.sim_s, h.update_s) = (0.0, 0.0, 0.0);
    }
}

fn untimed_adv<const D: usize>(path: &Path) -> Vec<u8> {
    let mut s = adv_train::checkpoint::load::<D>(path).unwrap();
    s.wall_s = 0.0;
    for h in &mut s.history {
        (h.steps_per_s, h.sim_s, h.update_s) = (0.0, 0.0, 0.0);
    }
    adv_train::checkpoint::encode(&s)
}

/// `trainer`'s checkpoint at `path`, loaded, its timings zeroed, encoded again.
fn checkpoint_without_timings(trainer: &str, path: &Path) -> Vec<u8> {
    match trainer {
        "train-victim" => {
            let mut s = ppo::checkpoint::load(path).unwrap();
            untimed_ppo(&mut s);
            ppo::checkpoint::encode(&s)
        }
        "train-star" => {
            let mut s = star_train::checkpoint::load(path).unwrap();
            s.wall_s = 0.0;
            for h in &mut s.history {
                (h.steps_per_s, h.sim_s, h.update_s) = (0.0, 0.0, 0.0);
            }
            star_train::checkpoint::encode(&s)
        }
        "train-adversary-optimal" => untimed_adv::<OBS_DIM>(path),
        "train-adversary-pa-ad" => untimed_adv::<NUM_JOINTS>(path),
        _ => {
            let mut s = defend::checkpoint::load(path).unwrap();
            s.wall_s = 0.0;
            untimed_ppo(&mut s.ppo);
            for h in &mut s.history {
                (h.ppo.steps_per_s, h.ppo.sim_s, h.ppo.update_s) = (0.0, 0.0, 0.0);
            }
            defend::checkpoint::encode(&s)
        }
    }
}

/// Runs `trainer`'s short run into `dir` and checks its digests against [`SHORT_RUNS`].
fn check_short_run(trainer: &str, dir: &Path) -> Outputs {
    host_sim(&short_run_args(trainer, dir, 2, None));
    let got = Outputs::read(trainer, dir);
    let line = got.line(trainer);
    println!("actual {line}");
    let &(_, image, curve) = SHORT_RUNS
        .iter()
        .find(|(t, ..)| *t == trainer)
        .unwrap_or_else(|| panic!("{trainer} not in SHORT_RUNS"));
    assert_eq!(
        (fnv(&got.image), fnv(got.curve.as_bytes())),
        (image, curve),
        "{trainer}: the short run's (image, curve) digests changed; if on purpose, the new line of SHORT_RUNS is\n    {line}\ncurve:\n{}",
        got.curve
    );
    got
}

/// The short run's digests, then the same run stopped after 1 iteration and resumed from
/// its checkpoint to 2: the same image, curve and final checkpoint (timings aside).
fn check_short_run_and_resume(trainer: &str) {
    let scratch = Scratch::new(trainer);
    let (whole, part) = (scratch.0.join("whole"), scratch.0.join("part"));
    let uninterrupted = check_short_run(trainer, &whole);
    host_sim(&short_run_args(trainer, &part, 1, None));
    let first = part.join("checkpoint-1.bin");
    std::fs::rename(part.join("checkpoint.bin"), &first).unwrap();
    host_sim(&short_run_args(trainer, &part, 2, Some(&first)));
    let resumed = Outputs::read(trainer, &part);
    assert!(resumed.image == uninterrupted.image, "{trainer}: the resumed run's weights image differs");
    assert_eq!(resumed.curve, uninterrupted.curve, "{trainer}: the resumed run's curve differs");
    assert!(
        resumed.checkpoint == uninterrupted.checkpoint,
        "{trainer}: the resumed run's final state differs"
    );
}

#[test]
fn train_victim_short_run_digests_and_resume() {
    check_short_run_and_resume("train-victim");
}

#[test]
fn train_star_short_run_digests_and_resume() {
    check_short_run_and_resume("train-star");
}

#[test]
fn train_adversary_optimal_short_run_digests_and_resume() {
    check_short_run_and_resume("train-adversary-optimal");
}

#[test]
fn train_adversary_pa_ad_short_run_digests_and_resume() {
    check_short_run_and_resume("train-adversary-pa-ad");
}

#[test]
fn defend_control_short_run_digests_and_resume() {
    check_short_run_and_resume("defend-control");
}

#[test]
fn defend_star_short_run_digests() {
    let scratch = Scratch::new("defend-star");
    check_short_run("defend-star", &scratch.0);
}

#[test]
fn defend_sa_ppo_short_run_digests() {
    let scratch = Scratch::new("defend-sa-ppo");
    check_short_run("defend-sa-ppo", &scratch.0);
}

/// Every `*.bin` under `robots/*/training/`, sorted, relative to the workspace root.
fn shipped_checkpoints() -> Vec<String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "bin") {
                out.push(p);
            }
        }
    }
    let root = workspace();
    let mut found = Vec::new();
    for robot in std::fs::read_dir(root.join("robots")).unwrap() {
        let training = robot.unwrap().path().join("training");
        if training.is_dir() {
            walk(&training, &mut found);
        }
    }
    let mut names: Vec<String> =
        found.iter().map(|p| p.strip_prefix(&root).unwrap().to_string_lossy().replace('\\', "/")).collect();
    names.sort();
    names
}

/// Loads `bytes` (read from `path`) through the checkpoint code of the trainer its magic
/// names and encodes the state again.
fn resave(path: &Path, bytes: &[u8]) -> Vec<u8> {
    let magic: &[u8] = &bytes[..8.min(bytes.len())];
    if magic == ppo::checkpoint::MAGIC {
        ppo::checkpoint::encode(&ppo::checkpoint::decode(bytes, path).unwrap())
    } else if magic == star_train::checkpoint::MAGIC {
        star_train::checkpoint::encode(&star_train::checkpoint::decode(bytes, path).unwrap())
    } else if magic == adv_train::checkpoint::MAGIC {
        match adv_train::checkpoint::kind_of(path).unwrap() {
            AdversaryKind::Optimal => {
                adv_train::checkpoint::encode(&adv_train::checkpoint::decode::<OBS_DIM>(bytes, path).unwrap())
            }
            AdversaryKind::PaAd => adv_train::checkpoint::encode(
                &adv_train::checkpoint::decode::<NUM_JOINTS>(bytes, path).unwrap(),
            ),
        }
    } else if magic == defend::checkpoint::MAGIC {
        defend::checkpoint::encode(&defend::checkpoint::decode(bytes, path).unwrap())
    } else {
        panic!("{}: no trainer's checkpoint (magic {magic:?})", path.display())
    }
}

#[test]
fn every_shipped_checkpoint_loads_and_resaves_byte_for_byte() {
    let root = workspace();
    let names = shipped_checkpoints();
    let mut lines = Vec::new();
    let mut problems = Vec::new();
    for name in &names {
        let path = root.join(name);
        let bytes = std::fs::read(&path).unwrap();
        let again = resave(&path, &bytes);
        let migrated = (again != bytes).then(|| fnv(&again));
        if let Some(d) = migrated {
            // An older format version: today's code writes the current one, and that form
            // is a fixed point (it loads and re-saves byte for byte).
            assert_eq!(resave(&path, &again), again, "{name}: the re-saved form does not re-save to itself");
            println!("{name}: format version {} re-saves as the current one ({d:#018x})", version(&bytes));
        }
        let line = format!(
            "(\"{name}\", {:#018x}, {}),",
            fnv(&bytes),
            migrated.map_or("None".to_string(), |d| format!("Some({d:#018x})"))
        );
        println!("actual {line}");
        match SHIPPED_CHECKPOINTS.iter().find(|(n, ..)| n == name) {
            Some(&(_, file, resaved)) if (file, resaved) == (fnv(&bytes), migrated) => {}
            Some(_) => problems.push(format!("{name} changed: now {line}")),
            None => problems.push(format!("{name} is not listed: {line}")),
        }
        lines.push(line);
    }
    for (listed, ..) in SHIPPED_CHECKPOINTS {
        if !names.iter().any(|n| n == listed) {
            problems.push(format!("{listed} is listed but not shipped"));
        }
    }
    assert!(!names.is_empty(), "no shipped checkpoint found under robots/*/training/");
    assert!(
        problems.is_empty(),
        "shipped checkpoints:\n{}\nthe list, if the change is on purpose:\n{}",
        problems.join("\n"),
        lines.join("\n")
    );
}

/// A checkpoint's format version (the u32 after the magic).
fn version(bytes: &[u8]) -> u32 {
    u32::from_le_bytes(bytes[8..12].try_into().unwrap())
}
