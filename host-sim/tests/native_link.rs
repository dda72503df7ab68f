//! `host-sim serve`, the firmware's controller behind the PIL link on stdin/stdout, built
//! for this machine: a plant on the other end of the link (here `host-sim pil --native`)
//! gets `run`'s trajectories bit for bit, with no QEMU; the server writes nothing but
//! frames and ends cleanly when its input closes; flags that mean nothing without QEMU are
//! refused. An imported policy (the legged_gym fixture, 764 KB) runs behind the link too,
//! bit for bit with `run`; the M4F's board cannot hold it, and `pil` says so in words
//! before anything starts.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use host_sim::pil::{self, PilOptions};
use host_sim::run_cmd::{self, RunOptions};

mod support;

fn server() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_host-sim"))
}

fn robot_file(name: &str) -> PathBuf {
    host_sim::workspace::root().join("robots/anymal").join(name)
}

fn native_pil(attack: &str, episodes: u32, steps: u32) -> PilOptions {
    let mut o = PilOptions::new("anymal");
    o.attack = attack.into();
    o.control_steps = steps;
    o.episodes = episodes;
    o.native = true;
    o.server = Some(server());
    o
}

fn run_digest(attack: &str, attack_steps: Option<u32>, episodes: u32, steps: u32) -> u64 {
    let mut o = RunOptions::new("anymal");
    o.policy = robot_file("victim.img").display().to_string();
    o.mask = (attack == "star").then(|| robot_file("mask.img"));
    o.attack = attack.into();
    o.steps = attack_steps;
    o.control_steps = steps;
    o.episodes = episodes;
    o.threads = Some(1);
    run_cmd::run(&o).unwrap().trace_digest
}

#[test]
fn native_link_trajectories_equal_run_bit_for_bit() {
    // PGD-20 over 2 x 200 steps makes the victim fall: the `Reset` path is in the digest too.
    let cases = [("none", None, 2, 50), ("star", None, 1, 50), ("pgd", Some(20), 2, 200)];
    for (attack, attack_steps, episodes, steps) in cases {
        let label = attack_steps.map_or(attack.to_string(), |n| format!("{attack}-{n}"));
        let report = pil::run(&native_pil(&label, episodes, steps)).unwrap();
        assert!(report.native);
        let row = &report.rows[0];
        let digest = run_digest(attack, attack_steps, episodes, steps);
        assert_eq!(row.run.trace_digest, digest, "{label}: link and run differ");
        assert_eq!(row.mcu.control_ticks, u64::from(steps * episodes));
        assert_eq!(row.mcu.link.crc_errors + row.mcu.link.out_of_order + row.mcu.link.bad_messages, 0);
        // Nothing but frames from `serve`: no byte the host could not read as one.
        assert_eq!(report.host_link.bad_frames, 0);
        // No instruction counter on the host: the replies say 0, and the report says none.
        assert_eq!(row.mcu.worst_control_instructions, 0);
        assert!(report.to_json()["rows"][0]["pil"]["worst_control_instructions"].is_null());
        assert_eq!(report.to_json()["controller"], "native");
        if attack == "pgd" {
            assert!(row.run.fall_rate_pct.mean > 0.0, "{label}: no fall, so no restart was checked");
        }
    }
}

#[test]
fn serve_writes_nothing_and_exits_zero_when_its_input_closes() {
    let mut child = Command::new(server())
        .arg("serve")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = Vec::new();
    child.stdout.take().unwrap().read_to_end(&mut out).unwrap();
    assert!(child.wait().unwrap().success());
    assert!(out.is_empty(), "serve wrote {} bytes that are not replies", out.len());
}

#[test]
fn native_pil_refuses_flags_that_need_qemu() {
    let mut o = native_pil("none", 1, 50);
    o.timing = true;
    let e = o.check_flags().unwrap_err().to_string();
    assert!(e.contains("--timing with --native"), "{e}");
    let mut o = native_pil("none", 1, 50);
    o.elf = Some(PathBuf::from("pil.elf"));
    let e = o.check_flags().unwrap_err().to_string();
    assert!(e.contains("--elf with --native"), "{e}");
    // Issue 32: an attack that needs a network the link does not load is refused before
    // any controller starts (it was a Nak BadContent detail 10 after starting).
    for attack in ["critic", "optimal", "pa-ad", "fgsm,critic"] {
        let e = native_pil(attack, 1, 50).check_flags().unwrap_err().to_string();
        assert!(
            e.contains("loads only the victim and STAR's mask") && e.contains("host-sim run"),
            "{attack}: {e}"
        );
    }
    native_pil("star", 1, 50).check_flags().unwrap();
}

#[test]
fn native_pil_without_a_server_refuses_a_program_that_is_not_host_sim() {
    // This test binary is not host-sim: running its `serve` would run the test harness.
    let mut o = native_pil("none", 1, 50);
    o.server = None;
    let e = format!("{:#}", pil::run(&o).unwrap_err());
    assert!(e.contains("pass --server PATH"), "{e}");
}

#[test]
fn native_pil_names_a_server_that_cannot_start() {
    let mut o = native_pil("none", 1, 50);
    o.server = Some(PathBuf::from("/nonexistent/host-sim"));
    let e = format!("{:#}", pil::run(&o).unwrap_err());
    assert!(e.contains("/nonexistent/host-sim serve"), "{e}");
}

/// `run`'s digest of `policy` under `attack` (the shipped mask for STAR).
fn run_digest_of(policy: &std::path::Path, attack: &str, episodes: u32, steps: u32) -> u64 {
    let mut o = RunOptions::new("anymal");
    o.policy = policy.display().to_string();
    o.mask = (attack == "star").then(|| robot_file("mask.img"));
    o.attack = attack.into();
    o.control_steps = steps;
    o.episodes = episodes;
    o.threads = Some(1);
    run_cmd::run(&o).unwrap().trace_digest
}

#[test]
fn an_imported_policy_behind_the_native_link_equals_run_bit_for_bit() {
    let dir = support::temp_dir("native-legged-gym");
    let image = support::import_legged_gym(&dir);
    assert_eq!(std::fs::metadata(&image).unwrap().len(), 764_204, "the fixture's image");
    for (attack, episodes, steps) in [("none", 2, 30), ("star", 1, 30), ("pgd", 1, 20)] {
        let mut o = native_pil(attack, episodes, steps);
        o.policy = Some(image.display().to_string());
        let report = pil::run(&o).unwrap();
        let row = &report.rows[0];
        let want = run_digest_of(&image, attack, episodes, steps);
        assert_eq!(row.run.trace_digest, want, "{attack}: the imported policy over the link and run differ");
        assert_eq!(row.mcu.control_ticks, u64::from(steps * episodes));
        assert_eq!(row.mcu.link.crc_errors + row.mcu.link.out_of_order + row.mcu.link.bad_messages, 0);
        println!("{attack}: digest {want:#018x} = run");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_board_that_cannot_hold_the_policy_refuses_it_in_words_before_starting() {
    let dir = support::temp_dir("pil-refusal");
    let image = support::import_legged_gym(&dir);
    let mut o = PilOptions::new("anymal");
    o.policy = Some(image.display().to_string());
    o.control_steps = 5;
    // No toolchain, QEMU or build is needed to refuse it: the check comes first.
    let e = format!("{:#}", pil::run(&o).unwrap_err());
    println!("{e}");
    for words in [
        "the policy image is 764204 bytes",
        "the Cortex-M4F board cannot hold it",
        "STM32F429",
        "196608 bytes (192 KiB) of SRAM",
        "51820 for STAR's mask buffer",
        "98304 for itself with this policy",
        "leaving 46484 bytes for it",
        "--mcu m55",
        "host-sim run --policy",
    ] {
        assert!(e.contains(words), "missing {words:?} in: {e}");
    }
    assert!(!e.contains("--mcu m33") && !e.contains("--mcu m7"), "neither holds it: {e}");
    // The classes' buffers, from their parts' SRAM: the victim fits all but the M7's, the
    // fixture the M55's alone.
    let victim = <firmware::policy::VictimBody as firmware::image::ImageBody>::IMAGE_LEN;
    use firmware::link::node::PolicyFormat;
    for (mcu, holds_victim, holds_fixture) in [
        (host_sim::mcu::Mcu::M4f, true, false),
        (host_sim::mcu::Mcu::M7, false, false),
        (host_sim::mcu::Mcu::M33, true, false),
        (host_sim::mcu::Mcu::M55, true, true),
    ] {
        let (fixed, imported) =
            (pil::board_room(PolicyFormat::Fixed, mcu), pil::board_room(PolicyFormat::Imported, mcu));
        assert_eq!(fixed, pil::board_capacity(mcu), "the buffer is the victim's room");
        assert_eq!(
            (fixed >= victim, imported >= 764_204),
            (holds_victim, holds_fixture),
            "{mcu}: {fixed}, {imported}"
        );
    }
    o.mcu = host_sim::mcu::Mcu::M7;
    o.policy = None;
    let e = format!("{:#}", pil::run(&o).unwrap_err());
    assert!(e.contains("the policy image is 90636 bytes") && e.contains("STM32F767"), "{e}");
    let mut n = native_pil("none", 1, 5);
    n.mcu = host_sim::mcu::Mcu::M55;
    let e = n.check_flags().unwrap_err().to_string();
    assert!(e.contains("--mcu m55 with --native"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
