//! The fuzz targets (`firmware/fuzz/targets.rs`, run by `scripts/fuzz.sh` under cargo-fuzz)
//! replayed over their committed corpus (`firmware/fuzz/corpus/<target>/`) in every
//! `cargo test`: inputs that once found a bug stay regression tests on the stable toolchain.
//!
//! [`the_seed_corpus_is_committed`]: the seeds that are not link sessions (every message
//! payload of `tests/link_bytes.rs`'s layouts, the shipped ANYmal victim and Aliengo mask
//! images and small truncations of them, a small shaped image), made by today's encoders,
//! are in the committed corpus byte for byte, so a changed layout or image fails here until
//! the corpus is recorded again. With `STAR_RECORD_CORPUS=<dir>` set, it writes them into
//! `<dir>` first (`STAR_RECORD_CORPUS=$PWD/firmware/fuzz/corpus` records them again). (The
//! session and frame-decoder seeds are recorded by `tests/link.rs` under the same
//! variable.)

use std::path::{Path, PathBuf};

#[allow(dead_code)]
#[path = "../fuzz/targets.rs"]
mod targets;

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::star::MaskBody;
use firmware::attack::{AttackSpec, BudgetUnit};
use firmware::link::msg::*;
use firmware::obs::{Observation, Perturbation, OBS_DIM};
use firmware::pd::PdGains;
use firmware::policy::VictimBody;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus")
}

#[test]
fn committed_corpus_passes_every_target() {
    let dir = corpus_dir();
    let mut total = 0u64;
    for (name, target) in targets::TARGETS {
        let mut files: Vec<_> = std::fs::read_dir(dir.join(name))
            .unwrap_or_else(|e| panic!("corpus of {name}: {e}"))
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        assert!(files.len() >= 3, "{name}: {} corpus files", files.len());
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            total += bytes.len() as u64;
            target(&bytes);
        }
    }
    assert!(total < 300 * 1024, "the committed corpus is {total} bytes: keep it under 300 KB");
    // The recorded episodes reach the controller: 2 episodes x 24 sensor frames answered.
    let [_, commands, _] = targets::session_replies(&std::fs::read(dir.join("session/node-star")).unwrap());
    assert_eq!(commands, 48);
}

fn payload(f: impl Fn(&mut [u8]) -> usize) -> Vec<u8> {
    let mut buf = vec![0u8; 1100];
    let n = f(&mut buf);
    buf.truncate(n);
    buf
}

#[test]
fn the_seed_corpus_is_committed() {
    let dir = corpus_dir();
    if let Some(out) = std::env::var_os("STAR_RECORD_CORPUS") {
        let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots");
        let victim = std::fs::read(robots.join("anymal/victim.img")).unwrap();
        let mask = std::fs::read(robots.join("aliengo/mask.img")).unwrap();
        for (target, name, bytes) in seed_corpus(&victim, &mask) {
            let d = Path::new(&out).join(target);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(name), bytes).unwrap();
        }
    }
    // The image seeds are the shipped images of the day they were recorded: today's parser
    // must read them, and the truncations must be theirs.
    let read = |name: &str| std::fs::read(dir.join("image_parse").join(name)).unwrap();
    let (victim, mask) = (read("anymal-victim.img"), read("aliengo-mask.img"));
    assert!(firmware::image::parse::<VictimBody>(aligned(&victim).get()).is_ok(), "anymal-victim.img");
    assert!(firmware::image::parse::<MaskBody>(aligned(&mask).get()).is_ok(), "aliengo-mask.img");
    let seeds = seed_corpus(&victim, &mask);
    assert!(seeds.len() >= 13, "{} seeds", seeds.len());
    let stale: Vec<String> = seeds
        .iter()
        .filter(|(target, name, bytes)| {
            std::fs::read(dir.join(target).join(name)).ok().as_ref() != Some(bytes)
        })
        .map(|(target, name, _)| format!("{target}/{name}"))
        .collect();
    assert!(
        stale.is_empty(),
        "seeds missing from or different in {}: {stale:?} (record them: STAR_RECORD_CORPUS=$PWD/firmware/fuzz/corpus cargo test -p star-firmware --test fuzz_corpus)",
        dir.display()
    );
}

/// `bytes` copied to a 4-byte aligned start (the image parser views weights in place).
struct Aligned(Vec<u8>, usize, usize);

impl Aligned {
    fn get(&self) -> &[u8] {
        &self.0[self.1..self.1 + self.2]
    }
}

fn aligned(bytes: &[u8]) -> Aligned {
    let mut raw = vec![0u8; bytes.len() + 4];
    let off = raw.as_ptr().align_offset(4).min(3);
    raw[off..off + bytes.len()].copy_from_slice(bytes);
    Aligned(raw, off, bytes.len())
}

/// The seeds: target, file name, bytes (`victim` and `mask`: the image seeds, an ANYmal
/// victim image and an Aliengo mask image).
fn seed_corpus(victim: &[u8], mask: &[u8]) -> Vec<(&'static str, String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut write =
        |target: &'static str, name: &str, bytes: &[u8]| out.push((target, name.to_string(), bytes.to_vec()));
    // messages: selector byte (`targets::messages`: its value mod 8 picks the decoder), payload.
    let obs = Observation::from_array(&core::array::from_fn(|i| i as f32 * 0.25));
    let begin = BeginMsg {
        gains: PdGains::uniform(80.0, 2.0, 40.0),
        eps: 0.1,
        unit: BudgetUnit::Raw,
        rng_seed: 7,
        attack: AttackSpec::Iterative(Iterative { method: Method::EotPgd, steps: 20 }),
        timing: Some(TimingModel { cpi_milli: 2100, extra_cycles: 7, cycles_per_step: 420_000 }),
    };
    let plain = BeginMsg { unit: BudgetUnit::Normalised, attack: AttackSpec::Star, timing: None, ..begin };
    let mut cmd = CommandMsg::decode(&[0; COMMAND_LEN]).unwrap();
    cmd.tick = 8;
    cmd.flags = FLAG_CONTROL | FLAG_APPLIED;
    cmd.perturbation = Perturbation([0.1; OBS_DIM]);
    let seeds: Vec<(&str, u8, Vec<u8>)> = vec![
        ("load", 0, payload(|b| LoadMsg { slot: ImageSlot::Policy, offset: 1024, data: &[7; 40] }.encode(b))),
        ("begin-raw-timing", 1, payload(|b| begin.encode(b))),
        ("begin-star", 0x81, payload(|b| plain.encode(b))),
        ("sensor", 2, payload(|b| SensorMsg { tick: 4, obs }.encode(b))),
        ("command", 3, payload(|b| cmd.encode(b))),
        ("nak", 4, payload(|b| NakMsg::decode(&[8; NAK_LEN]).unwrap().encode(b))),
        ("ack", 5, payload(|b| AckMsg::of(MsgType::Hello).encode(b))),
        ("timing", 6, [2100u32, 7, 420_000, 500_000].iter().flat_map(|v| v.to_le_bytes()).collect()),
    ];
    for (name, sel, p) in seeds {
        write("messages", name, &[&[sel][..], &p].concat());
    }
    // image_parse: one real victim, one real mask, and small truncations.
    write("image_parse", "anymal-victim.img", victim);
    write("image_parse", "aliengo-mask.img", mask);
    write("image_parse", "victim-header-60", &victim[..60]);
    write("image_parse", "mask-header-600", &mask[..600]);
    write("image_parse", "shaped_elu_5_7_3.img", &small_shaped_image());
    out
}

/// A 5 -> 7 -> 3 ELU network on a 5-value layout (up axis, height, a command), as a shaped
/// image: the seed of the shaped-image paths.
fn small_shaped_image() -> Vec<u8> {
    use firmware::image::RobotId;
    use firmware::layout::{Layout, Source, SourceKind};
    use firmware::shaped::{Activation, Layer, Shape};
    use firmware::shaped_image::{image_len, write, ShapedParts};
    let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
    let shape = Shape::new(&[l(5, 7, Activation::Elu(1.0)), l(7, 3, Activation::Identity)]).unwrap();
    let s = |kind, scale| Source { kind, scale, offset: 0.0 };
    let layout = Layout::new(&[
        s(SourceKind::UpAxis, -1.0),
        s(SourceKind::Height, 2.0),
        s(SourceKind::Command(0.5), 1.0),
    ])
    .unwrap();
    let params: Vec<f32> = (0..shape.param_len()).map(|k| ((k % 13) as f32 - 6.0) * 0.05).collect();
    let parts = ShapedParts {
        shape,
        layout,
        obs_mean: &[0.1; 5],
        obs_var: &[2.0; 5],
        out_offset: &[0.5; 3],
        out_scale: &[0.25; 3],
        out_std: &[1.0; 3],
        params: &params,
    };
    let mut out = vec![0u8; image_len(&shape, &layout)];
    let n = write(RobotId::Anymal, &parts, &mut out).unwrap();
    out.truncate(n);
    out
}
