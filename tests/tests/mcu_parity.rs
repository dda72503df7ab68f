//! The firmware built for the Cortex-M4F and run in QEMU gives the same output bits as the
//! host build, for every tick configuration, the imported legged_gym fixture's included;
//! and the victim-only and victim + STAR ticks fit the 10 ms budget under the stated cost
//! model (instruction counts are deterministic). The Cortex-M7, M33 and M55 builds give the
//! same bits too, their verdicts follow from their cost models, and the deployable image
//! (victim + STAR) fits 160 KiB of flash on the M4F, with its STAR tick, weights in SRAM, at
//! most 30% of the period.
//!
//! Needs the cross toolchain and QEMU (scripts/install-cross.sh), so it is `#[ignore]`d:
//! `cargo test` lists it as ignored (never as passed), and scripts/test.sh runs it with
//! `--ignored`, where a missing tool fails it.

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

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn board_and_host_digests_match_and_the_victim_and_star_ticks_fit() {
    board::require_cross("mcu_parity");
    let _one = BOARD.lock().unwrap_or_else(|e| e.into_inner());
    // The legged_gym fixture (tests/fixtures/legged_gym), imported, rides along.
    let fixture = host_sim::workspace::root().join("tests/fixtures/legged_gym/policy.import.toml");
    let imported = host_sim::import::build(&fixture).expect("import the fixture");
    let imported_path = host_sim::workspace::root().join("target/mcu-parity-legged-gym.img");
    std::fs::write(&imported_path, &imported.bytes).unwrap();
    let report = wcet::run(None, Some(&imported_path), host_sim::mcu::Mcu::M4f).expect("wcet run");
    assert_table_rows_have_the_host_bits(&report);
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
    let bytes = ImageBytes::from_bytes(&imported.bytes, "fixture");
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
    println!("{}", wcet::table(&report));
}

/// Every table row of `report` (normalised units, and the `@raw` ones) has the digest the
/// host build of the firmware gives for the same replay, and none entered safe mode.
fn assert_table_rows_have_the_host_bits(report: &wcet::Report) {
    let dir = host_sim::workspace::root().join("target/board-qemu-images");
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

/// The board's images and the wcet runs share target/board-qemu-images: one run at a time.
static BOARD: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn the_m7_m33_and_m55_give_the_host_bits_and_the_m4f_deployable_image_fits_160_kib_and_30_percent() {
    board::require_cross("mcu_parity (MCU classes)");
    let _one = BOARD.lock().unwrap_or_else(|e| e.into_inner());
    for mcu in [Mcu::M7, Mcu::M33, Mcu::M55] {
        let report = wcet::run(None, None, mcu).unwrap_or_else(|e| panic!("wcet --mcu {mcu}: {e:#}"));
        assert_table_rows_have_the_host_bits(&report);
        assert!(report.deploy.same_bits_as_star_row, "{mcu}: the deployable image's STAR differs");
        // The verdicts follow from the exact counts under the class's stated cost model.
        for row in &report.rows {
            let us = report.cost_model.micros(row.worst_instructions, row.macs);
            assert_eq!(row.est_time_us, us, "{mcu} {}", row.config);
            assert_eq!((row.fits, row.fits_2_5_ms), (us <= 10_000.0, us <= 2_500.0), "{mcu} {}", row.config);
        }
        println!("{}", wcet::table(&report));
    }
    let m4f = wcet::run(None, None, Mcu::M4f).expect("wcet --mcu m4f");
    assert!(m4f.deploy.flash_bytes <= 160 * 1024, "deployable image: {} B of flash", m4f.deploy.flash_bytes);
    assert!(m4f.deploy.same_bits_as_star_row);
    // Its weights fit the part's SRAM, so its STAR tick reads them with no flash wait
    // states: at most 30% of the 10 ms period (issue 18).
    assert!(m4f.deploy.weights_in_sram, "deployable image: {} B of RAM", m4f.deploy.ram_bytes);
    let share = m4f.deploy.star.budget_share;
    assert!(share <= 0.30, "deployable image's STAR tick: {:.1}% of 10 ms", 100.0 * share);
}
