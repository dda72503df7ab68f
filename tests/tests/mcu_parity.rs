//! The firmware built for the Cortex-M4F and run in QEMU gives the same output bits as the
//! host build, for every tick configuration, the imported legged_gym fixture's included;
//! and the victim-only and victim + STAR ticks fit the 10 ms budget under the stated cost
//! model (instruction counts are deterministic). The Cortex-M7, M33 and M55 builds give the
//! same bits too, and the deployable image (victim + STAR) fits 160 KiB of flash on the M4F,
//! with its STAR tick, weights in SRAM, at most 30% of the period.
//!
//! Every class's worst-case instruction counts, per row and for the deployable image's STAR
//! tick, are the committed ones (tests/golden/mcu_instructions.csv) within
//! [`GOLDEN_TOLERANCE`]: the figures the time estimates and verdicts are made from.
//!
//! One `wcet` run per MCU class serves every test of this binary ([`report`]): each class's
//! board program and deployable image are built once per run.
//!
//! Needs the cross toolchain and QEMU (scripts/install-cross.sh), so it is `#[ignore]`d:
//! `cargo test` lists it as ignored (never as passed), and scripts/test.sh runs it with
//! `--ignored`, where a missing tool fails it.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use firmware::attack::star::MaskBody;
use firmware::attack::{AnyAttack, AttackSpec};
use firmware::image;
use firmware::policy::{Policy, VictimBody};
use firmware::replay::{
    ImportedReplay, Replay, BOARD_BUDGET, BOARD_PERIODS, BOARD_RAW_ATTACKS, BOARD_RAW_BUDGET, BOARD_SEED,
};
use host_sim::image_io::ImageBytes;
use host_sim::mcu::{board, Mcu};
use host_sim::wcet;

/// The classes in the order they are built: the M4F last, so that the images it leaves
/// (the imported fixture's among them) are the ones the PIL tests' M4F build then finds
/// unchanged, and cargo keeps that build.
const ORDER: [Mcu; 4] = [Mcu::M7, Mcu::M33, Mcu::M55, Mcu::M4f];

/// `host-sim wcet --mcu MCU`'s report, from one run per class for the whole test binary
/// (the first call runs every class, in [`ORDER`]; the M4F's with the imported legged_gym
/// fixture on board, which adds the `imported` rows and leaves the others as they are).
fn report(mcu: Mcu) -> &'static wcet::Report {
    static REPORTS: OnceLock<Vec<(Mcu, Result<wcet::Report, String>)>> = OnceLock::new();
    let all = REPORTS.get_or_init(|| {
        board::require_cross("mcu_parity");
        let imported = imported_fixture();
        ORDER
            .iter()
            .map(|&m| {
                let t0 = Instant::now();
                let policy = (m == Mcu::M4f).then_some(imported.as_path());
                let r = wcet::run(None, policy, m).map_err(|e| format!("{e:#}"));
                eprintln!("wcet --mcu {m}: {:.0} s", t0.elapsed().as_secs_f64());
                (m, r)
            })
            .collect()
    });
    match &all.iter().find(|(m, _)| *m == mcu).expect("every class is run").1 {
        Ok(r) => r,
        Err(e) => panic!("wcet --mcu {mcu}: {e}"),
    }
}

/// The legged_gym fixture (tests/fixtures/legged_gym), imported, as a shaped image file.
fn imported_fixture() -> PathBuf {
    let fixture = host_sim::workspace::root().join("tests/fixtures/legged_gym/policy.import.toml");
    let imported = host_sim::import::build(&fixture).expect("import the fixture");
    let path = host_sim::workspace::root().join("target/mcu-parity-legged-gym.img");
    std::fs::write(&path, &imported.bytes).unwrap();
    path
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn board_and_host_digests_match_and_the_victim_and_star_ticks_fit() {
    board::require_cross("mcu_parity");
    let report = report(Mcu::M4f);
    assert_table_rows_have_the_host_bits(report);
    // Run-time shapes (firmware::shaped) give the fixed network's bits on the MCU too.
    for (fixed, shaped) in [("net-fixed", "net-shaped"), ("net-fixed+grad", "net-shaped+grad")] {
        let row = |n: &str| {
            report.rows.iter().find(|r| r.config == n).unwrap_or_else(|| panic!("no board row {n}"))
        };
        assert_eq!(row(fixed).digest, row(shaped).digest, "{shaped} differs from {fixed}");
        println!(
            "{fixed}: {:.2} instr/MAC, {shaped}: {:.2} instr/MAC",
            row(fixed).instr_per_mac,
            row(shaped).instr_per_mac
        );
    }
    // The imported network on the MCU: the host's bits, forward and with the gradient.
    let fixture =
        std::fs::read(host_sim::workspace::root().join("target/mcu-parity-legged-gym.img")).unwrap();
    let bytes = ImageBytes::from_bytes(&fixture, "fixture");
    let image = firmware::shaped_image::parse(bytes.bytes()).unwrap();
    let policy = firmware::imported::ImportedPolicy::new(&image.parts).unwrap();
    let mut work = firmware::shaped::Workspace::new();
    for (name, grad) in [("imported", false), ("imported+grad", true)] {
        let mut replay = ImportedReplay::new(BOARD_SEED, grad);
        for _ in 0..BOARD_PERIODS {
            let obs = replay.next_observation();
            replay.tick(&policy, &obs, &mut work).unwrap();
        }
        let row =
            report.rows.iter().find(|r| r.config == name).unwrap_or_else(|| panic!("no board row {name}"));
        assert_eq!(row.digest, format!("{:016x}", replay.digest()), "{name}: MCU and host outputs differ");
    }
    for name in ["victim", "star", "servo"] {
        let row = report.rows.iter().find(|r| r.config == name).unwrap();
        assert!(row.fits, "{name} does not fit: {:.0} us", row.est_time_us);
    }
    // Regression: the dense layers run in firmware::kernel's assembly (2.39 instructions per
    // MAC when measured; Rust's loop, as before the kernel, is 2.86). Exact counts, so a
    // lost cfg or a slower kernel fails here rather than in a README figure.
    let net = report.rows.iter().find(|r| r.config == "net-fixed").unwrap();
    assert!(net.instr_per_mac < 2.5, "net-fixed: {:.3} instructions per MAC", net.instr_per_mac);
    println!("{}", wcet::table(report));
}

/// Every table row of `report` (normalised units, and the `@raw` ones) has the digest the
/// host build of the firmware gives for the same replay, and none entered safe mode.
fn assert_table_rows_have_the_host_bits(report: &wcet::Report) {
    let dir = host_sim::mcu::board::images_dir();
    let victim_img = ImageBytes::read(&dir.join("victim.img")).unwrap();
    let mask_img = ImageBytes::read(&dir.join("mask.img")).unwrap();
    let victim = victim_img.parse::<VictimBody>().unwrap().body;
    let mask = image::parse::<MaskBody>(mask_img.bytes()).unwrap().body;
    let policy = Policy::new(victim).unwrap();
    let mut checked = 0;
    // Every table row in normalised units, and a few in raw sensor units (`@raw`).
    let normalised = AttackSpec::TABLE.into_iter().map(|s| (s, BOARD_BUDGET, ""));
    let raw = BOARD_RAW_ATTACKS.into_iter().map(|s| (s, BOARD_RAW_BUDGET, "@raw"));
    for (spec, budget, unit) in normalised.chain(raw) {
        let attack = AnyAttack::new(spec, Some(mask), Default::default()).unwrap();
        let mut replay = Replay::new(policy.clone(), attack, budget, BOARD_SEED).unwrap();
        for _ in 0..BOARD_PERIODS {
            replay.run_period();
        }
        let name = match spec.steps() {
            Some(n) => format!("{}-{n}{unit}", spec.name()),
            None if spec == AttackSpec::None => "victim".into(),
            None => format!("{}{unit}", spec.name()),
        };
        let row =
            report.rows.iter().find(|r| r.config == name).unwrap_or_else(|| panic!("no board row {name}"));
        assert_eq!(row.digest, format!("{:016x}", replay.digest()), "{name}: MCU and host outputs differ");
        assert!(!row.safe_mode, "{name}: the controller went to safe mode");
        checked += 1;
    }
    assert_eq!(checked, AttackSpec::TABLE.len() + BOARD_RAW_ATTACKS.len());
    // The learned attacks over the stand-in critic, adversary and director.
    let read = |name: &str| ImageBytes::read(&dir.join(name)).unwrap();
    let (c, a, d) = (read("critic.img"), read("optimal.img"), read("pa-ad.img"));
    let nets = firmware::attack::AttackNets {
        mask: Some(mask),
        critic: Some(c.parse::<firmware::attack::critic::CriticBody>().unwrap().body),
        adversary: Some(a.parse::<firmware::attack::optimal::AdversaryBody>().unwrap().body),
        director: Some(d.parse::<firmware::attack::paad::DirectorBody>().unwrap().body),
    };
    for spec in AttackSpec::LEARNED {
        let attack = AnyAttack::with_nets(spec, &nets, Default::default()).unwrap();
        let mut replay = Replay::new(policy.clone(), attack, BOARD_BUDGET, BOARD_SEED).unwrap();
        for _ in 0..BOARD_PERIODS {
            replay.run_period();
        }
        let name = match spec.steps() {
            Some(n) => format!("{}-{n}", spec.name()),
            None => spec.name().to_string(),
        };
        let row =
            report.rows.iter().find(|r| r.config == name).unwrap_or_else(|| panic!("no board row {name}"));
        assert_eq!(row.digest, format!("{:016x}", replay.digest()), "{name}: MCU and host outputs differ");
        assert!(!row.safe_mode, "{name}: the controller went to safe mode");
    }
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn the_m7_m33_and_m55_give_the_host_bits_and_the_m4f_deployable_image_fits_160_kib_and_30_percent() {
    board::require_cross("mcu_parity (MCU classes)");
    for mcu in [Mcu::M7, Mcu::M33, Mcu::M55] {
        let report = report(mcu);
        assert_table_rows_have_the_host_bits(report);
        assert!(report.deploy.same_bits_as_star_row, "{mcu}: the deployable image's STAR differs");
        println!("{}", wcet::table(report));
    }
    let m4f = report(Mcu::M4f);
    assert!(m4f.deploy.flash_bytes <= 160 * 1024, "deployable image: {} B of flash", m4f.deploy.flash_bytes);
    assert!(m4f.deploy.same_bits_as_star_row);
    // Its weights fit the part's SRAM, so its STAR tick reads them with no flash wait
    // states: at most 30% of the 10 ms period (issue 18).
    assert!(m4f.deploy.weights_in_sram, "deployable image: {} B of RAM", m4f.deploy.ram_bytes);
    let share = m4f.deploy.star.budget_share;
    assert!(share <= 0.30, "deployable image's STAR tick: {:.1}% of 10 ms", 100.0 * share);
}

/// How far a worst-case instruction count may move from its golden value: 2%, or 100
/// instructions for the smallest rows (the servo tick's 700), whichever is more. The counts
/// are exact and repeat run after run for one build (QEMU `-icount shift=0`, read at
/// SysTick's 31-50-instruction granularity), so any change is a change of code or of the
/// cross compiler; the tolerance lets another release of Debian's rustc reorder a few
/// instructions, while a lost kernel (2.39 -> 2.86 instructions per MAC, +20%) or an attack
/// that evaluates the network once more per step is far outside it.
const GOLDEN_TOLERANCE: (f64, u64) = (0.02, 100);

/// The committed counts: `mcu,config,worst_instructions` per line.
///
/// Regenerate (only when the firmware, the board program or the cross compiler changed on
/// purpose): run `cargo test -p integration-tests --test mcu_parity -- --ignored`, which
/// writes every class's counts to target/mcu-instructions.actual.csv, check the changes,
/// copy that file over tests/golden/mcu_instructions.csv and say why in the commit message.
const GOLDEN: &str = include_str!("../golden/mcu_instructions.csv");

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn every_class_s_worst_instruction_counts_are_the_golden_ones() {
    board::require_cross("mcu_parity (golden instruction counts)");
    let mut actual = String::from("mcu,config,worst_instructions\n");
    for mcu in Mcu::ALL {
        let r = report(mcu);
        let deploy = std::iter::once((r.deploy.star.config.as_str(), r.deploy.star.worst_instructions));
        for (config, worst) in
            r.rows.iter().map(|row| (row.config.as_str(), row.worst_instructions)).chain(deploy)
        {
            actual += &format!("{mcu},{config},{worst}\n");
        }
    }
    let out = host_sim::workspace::root().join("target/mcu-instructions.actual.csv");
    std::fs::write(&out, &actual).unwrap();
    let parse = |text: &str| -> Vec<(String, u64)> {
        text.lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let (key, n) = l.rsplit_once(',').unwrap_or_else(|| panic!("golden line {l:?}"));
                (key.to_string(), n.trim().parse().unwrap_or_else(|e| panic!("golden line {l:?}: {e}")))
            })
            .collect()
    };
    let (want, got) = (parse(GOLDEN), parse(&actual));
    let mut problems = Vec::new();
    for (key, n) in &got {
        match want.iter().find(|(k, _)| k == key) {
            None => problems.push(format!("{key}: {n} instructions, no golden count")),
            Some((_, g)) => {
                let change = *n as f64 / *g as f64 - 1.0;
                let (relative, absolute) = GOLDEN_TOLERANCE;
                if change.abs() > relative && n.abs_diff(*g) > absolute {
                    problems.push(format!("{key}: {n} instructions, golden {g} ({:+.1}%)", 100.0 * change));
                }
            }
        }
    }
    for (key, _) in want.iter().filter(|(k, _)| !got.iter().any(|(g, _)| g == k)) {
        problems.push(format!("{key}: a golden count, no such row any more"));
    }
    assert!(
        problems.is_empty(),
        "worst-case instruction counts outside {}% (and {} instructions) of tests/golden/mcu_instructions.csv:\n{}\n(all counts: {})",
        100.0 * GOLDEN_TOLERANCE.0,
        GOLDEN_TOLERANCE.1,
        problems.join("\n"),
        out.display()
    );
}
