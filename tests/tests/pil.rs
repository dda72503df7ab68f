//! Processor-in-the-loop (`host-sim pil`): the firmware image in QEMU drives the host's
//! physics and gives the same trajectory digest as the in-process controller, bit for bit
//! (no attack, STAR, PGD-10, and a flailing victim through falls and restarts);
//! timing-aware mode counts deadline misses on a configuration
//! that overruns by construction (EOT-PGD-20, about 9x the period); bad frames sent to the
//! real firmware are refused, counted and leave it running; a stalled link, a killed QEMU,
//! a missing QEMU or image are clear errors, and no QEMU process outlives its link. An
//! imported policy, the legged_gym fixture (764 KB), runs on the Cortex-M55's board (the
//! class whose part holds it) with the native run's digests; the program's own RAM (static
//! and stack) stays inside the reserve its policy's room is sized with (`PROGRAM_RAM` with
//! the victim, `IMPORTED_RAM` with an imported policy).
//!
//! Needs the cross toolchain and QEMU (scripts/install-cross.sh), so every test is
//! `#[ignore]`d: `cargo test` lists them as ignored (never as passed), and scripts/test.sh
//! runs them with `--ignored`, where a missing tool fails them (`board::require_cross`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use firmware::attack::{AttackSpec, BudgetUnit};
use firmware::link::frame::{encode, MAX_FRAME, VERSION};
use firmware::link::msg::{BeginMsg, MsgType, NakReason, SensorMsg, SENSOR_LEN};
use firmware::obs::Observation;
use host_sim::env::{episode_start, pd_gains, RobotEnv};
use host_sim::image_io::encode as encode_image;
use host_sim::mcu::{board, Mcu};
use host_sim::pil::link::{Reply, RxEvent};
use host_sim::pil::{self, FirmwareLink, PilError, PilOptions, QemuConfig};
use host_sim::run_cmd::{self, RunOptions};

/// The board's `pil` ELF, built once for all the tests of this binary.
fn elf() -> PathBuf {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| pil::board_elf(None).expect("building the board program")).clone()
}

fn robot_file(name: &str) -> PathBuf {
    host_sim::workspace::root().join("robots/anymal").join(name)
}

const STEPS: u32 = 50;

fn native_digest(attack: &str, episodes: u32) -> u64 {
    let mut o = RunOptions::new("anymal");
    o.policy = robot_file("victim.img").display().to_string();
    o.mask = Some(robot_file("mask.img"));
    o.attack = attack.into();
    o.control_steps = STEPS;
    o.episodes = episodes;
    o.threads = Some(1);
    run_cmd::run(&o).unwrap().trace_digest
}

fn pil_opts(attack: &str, episodes: u32) -> PilOptions {
    let mut o = PilOptions::new("anymal");
    o.attack = attack.into();
    o.control_steps = STEPS;
    o.episodes = episodes;
    o.elf = Some(elf());
    o
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn pil_trajectories_equal_the_native_run_bit_for_bit() {
    board::require_cross("pil parity");
    for (attack, episodes) in [("none", 2), ("star", 1), ("pgd", 1)] {
        let t0 = Instant::now();
        let report = pil::run(&pil_opts(attack, episodes)).unwrap();
        let row = &report.rows[0];
        let native = native_digest(attack, episodes);
        assert_eq!(row.run.trace_digest, native, "{attack}: PIL and native trajectories differ");
        assert_eq!(row.mcu.control_ticks, u64::from(STEPS * episodes));
        assert_eq!((row.mcu.deadline_misses, row.mcu.safe_steps), (0, 0));
        assert_eq!(row.mcu.link.crc_errors + row.mcu.link.out_of_order + row.mcu.link.bad_messages, 0);
        // The tick ran the network on board: at least its VMUL and VADD per multiply-accumulate.
        let macs = firmware::policy::VictimNet::MACS as u64;
        assert!(u64::from(row.mcu.worst_control_instructions) > 2 * macs, "{:?}", row.mcu);
        println!(
            "{attack}: digest {:#018x} = native; {:.0} PIL control ticks/s; worst {} instructions ({:.1} s)",
            native,
            row.ticks_per_s(),
            row.mcu.worst_control_instructions,
            t0.elapsed().as_secs_f64()
        );
    }
}

/// A victim that flails: a random network whose actions are scaled up, so the robot falls
/// and the episode restarts (the `Reset` path) several times.
fn flailing_victim() -> PathBuf {
    let robot = host_sim::robots::load_named("anymal").unwrap();
    let mut p = host_sim::victim::nominal_victim(&robot);
    firmware::demo::random_victim(p.get_mut(), &mut firmware::rng::FirmwareRng::seed_from_u64(11));
    let body = p.get_mut();
    body.obs_var = [1.0; 34];
    body.out_offset = robot.nominal_joint_angles;
    body.out_scale = [3.0; 12];
    let path = std::env::temp_dir().join(format!("star-pil-flail-{}.img", std::process::id()));
    host_sim::image_io::write_image(&path, firmware::image::RobotId::Unspecified, p.get()).unwrap();
    path
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn parity_holds_through_falls_and_restarts() {
    board::require_cross("pil parity with falls");
    let victim = flailing_victim();
    let mut native = RunOptions::new("anymal");
    native.policy = victim.display().to_string();
    native.control_steps = 150;
    native.episodes = 1;
    native.threads = Some(1);
    let want = run_cmd::run(&native).unwrap();
    let mut o = pil_opts("none", 1);
    o.policy = Some(native.policy.clone());
    o.control_steps = 150;
    let got = pil::run(&o).unwrap();
    let _ = std::fs::remove_file(&victim);
    let falls = want.episodes[0].falls;
    assert!(falls >= 2, "the flailing victim fell {falls} times: no restarts tested");
    assert_eq!(got.rows[0].run.episodes[0].falls, falls);
    assert_eq!(got.rows[0].run.trace_digest, want.trace_digest, "PIL and native differ across restarts");
    println!("{falls} falls; digest {:#018x} = native", want.trace_digest);
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn timing_mode_counts_deadline_misses_of_an_overrunning_attack() {
    board::require_cross("pil timing");
    let mut o = pil_opts("eot-pgd-20,none", 1);
    o.control_steps = 12;
    o.timing = true;
    let report = pil::run(&o).unwrap();
    let (eot, none) = (&report.rows[0].mcu, &report.rows[1].mcu);
    // EOT-PGD-20 costs ~9x the 10 ms period under the cost model: every tick misses.
    assert_eq!(eot.control_ticks, 12);
    assert_eq!(eot.deadline_misses, 12, "{eot:?}");
    assert_eq!(u64::from(eot.link.deadline_misses), 12);
    assert!(eot.worst_latency_us > 10_000.0, "{eot:?}");
    // The victim alone fits (one physics step of latency): no misses, but the trajectory
    // differs from the zero-latency run.
    assert_eq!(none.deadline_misses, 0, "{none:?}");
    assert!(none.worst_latency_us < 2500.0, "{none:?}");
    let mut plain = pil_opts("none", 1);
    plain.control_steps = 12;
    let zero_latency = pil::run(&plain).unwrap();
    assert_ne!(zero_latency.rows[0].run.trace_digest, report.rows[1].run.trace_digest);
    println!("{}", report.text());
}

/// A link with the shipped ANYmal victim and mask loaded and an episode begun.
fn session(timeout: Duration) -> (FirmwareLink, host_sim::robot_config::RobotConfig) {
    let robot = host_sim::robots::load_named("anymal").unwrap();
    let mut cfg = QemuConfig::new(&elf());
    cfg.timeout = timeout;
    let mut link = FirmwareLink::qemu(&cfg).unwrap();
    let victim = host_sim::victim::load_victim(&robot_file("victim.img")).unwrap();
    let mask = host_sim::victim::load_mask(&robot_file("mask.img")).unwrap();
    let (v, m) = (encode_image(victim.robot, victim.body.get()), encode_image(mask.robot, mask.body.get()));
    link.load_images(&v, Some(&m)).unwrap();
    link.begin(&BeginMsg {
        gains: pd_gains(&robot),
        eps: 0.1,
        unit: BudgetUnit::Normalised,
        rng_seed: 5,
        attack: AttackSpec::Star,
        timing: None,
    })
    .unwrap();
    link.reset().unwrap();
    (link, robot)
}

fn first_obs(robot: &host_sim::robot_config::RobotConfig) -> Observation {
    let mut env = RobotEnv::new(robot).unwrap();
    env.reset(&episode_start(robot, 1, 0)).unwrap()
}

fn sensor_frame(seq: u32, tick: u64, obs: &Observation) -> Vec<u8> {
    let mut p = [0u8; SENSOR_LEN];
    SensorMsg { tick, obs: *obs }.encode(&mut p);
    let mut out = vec![0u8; MAX_FRAME];
    let n = encode(MsgType::Sensor as u8, seq, &p, &mut out).unwrap();
    out.truncate(n);
    out
}

fn gone(pid: u32) -> bool {
    !Path::new(&format!("/proc/{pid}")).exists()
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn bad_frames_to_the_real_firmware_are_refused_counted_and_harmless() {
    board::require_cross("pil bad frames");
    let (mut clean, robot) = session(Duration::from_secs(5));
    let (mut link, _) = session(Duration::from_secs(5));
    let obs = first_obs(&robot);
    let want = clean.sensor(0, &obs).unwrap();

    // A corrupt frame: NAK(Crc) with the expected sequence number and fail-safe torques.
    let seq = link.seq();
    let mut bad = sensor_frame(seq, 0, &obs);
    bad[30] ^= 0x40;
    link.send_raw(&bad, "corrupt Sensor").unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let RxEvent::Frame { kind, seq: s, payload } = link.recv_until(deadline, "corrupt Sensor").unwrap()
    else {
        panic!("no frame")
    };
    let Some(Reply::Nak(nak)) = pil::link::parse_reply(kind, &payload) else { panic!("not a NAK") };
    assert_eq!((s, nak.reason, nak.expected_seq), (seq, NakReason::Crc as u8, seq));
    assert!(nak.torques.0.iter().all(|t| *t == 0.0), "no good sensor frame yet: zero torque");

    // Out of order: refused with its reason, nothing run; the host continues at the
    // number the firmware expects.
    link.set_seq(seq + 7);
    let e = link.sensor(0, &obs).unwrap_err();
    assert!(matches!(e, PilError::Refused { reason: Some(NakReason::OutOfOrder), .. }), "{e}");
    assert_eq!(link.seq(), seq);

    // The real frame now: the same answer as on the clean link, bit for bit.
    let got = link.sensor(0, &obs).unwrap();
    assert_eq!(got.torques, want.torques);
    assert_eq!(got.perturbation, want.perturbation);
    assert_eq!((got.stats.crc_errors, got.stats.out_of_order), (1, 1));
    assert_eq!(clean.sensor(1, &obs).unwrap().torques, link.sensor(1, &obs).unwrap().torques);
    let pids = (clean.pid(), link.pid());
    drop((clean, link));
    assert!(gone(pids.0) && gone(pids.1), "QEMU outlived its link");
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn a_stalled_link_times_out_and_qemu_is_killed() {
    board::require_cross("pil stall");
    let (mut link, _) = session(Duration::from_millis(400));
    let pid = link.pid();
    // A header that promises 1000 payload bytes which never come, and nothing after it: the
    // firmware waits for them (it never guesses at a clock), the host's read timeout fires.
    // (A whole frame after the header would end the cut frame at once: firmware/tests/link.rs.)
    link.send_raw(&[0xA5, 0x5A, MsgType::Sensor as u8, VERSION, 0, 0, 0, 0, 0xE8, 0x03], "stall").unwrap();
    let t0 = Instant::now();
    let e = link.recv_until(t0 + Duration::from_millis(400), "stall").unwrap_err();
    let waited = t0.elapsed();
    assert!(matches!(e, PilError::Stall { .. }), "{e}");
    assert!(e.to_string().contains("stall"), "{e}");
    assert!(waited >= Duration::from_millis(400) && waited < Duration::from_secs(3), "{waited:?}");
    drop(link);
    assert!(gone(pid), "QEMU {pid} still there after the link was dropped");
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn qemu_dying_mid_run_is_reported_with_its_cause() {
    board::require_cross("pil kill");
    let (mut link, robot) = session(Duration::from_secs(5));
    let obs = first_obs(&robot);
    link.sensor(0, &obs).unwrap();
    let pid = link.pid();
    let status = std::process::Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
    assert!(status.success());
    let t0 = Instant::now();
    let e = link.sensor(1, &obs).unwrap_err();
    assert!(matches!(e, PilError::FirmwareDied { .. }), "{e}");
    assert!(e.to_string().contains("QEMU exited"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(3));
    drop(link);
    assert!(gone(pid));
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn missing_qemu_missing_image_and_a_broken_image_are_clear_errors() {
    board::require_cross("pil harness errors");
    let mut cfg = QemuConfig::new(&elf());
    cfg.qemu = "/nonexistent/qemu-system-arm".into();
    let e = FirmwareLink::qemu(&cfg).err().unwrap();
    assert!(matches!(e, PilError::QemuMissing), "{e}");
    assert!(e.to_string().contains("not installed"), "{e}");

    let e = FirmwareLink::qemu(&QemuConfig::new(Path::new("/nonexistent/pil"))).err().unwrap();
    assert!(matches!(e, PilError::ImageMissing(_)), "{e}");

    // Not an ELF: QEMU refuses it and exits; the error carries its stderr.
    let junk = std::env::temp_dir().join(format!("star-pil-junk-{}.elf", std::process::id()));
    std::fs::write(&junk, b"not an elf").unwrap();
    let t0 = Instant::now();
    let e = FirmwareLink::qemu(&QemuConfig::new(&junk)).err().unwrap();
    let _ = std::fs::remove_file(&junk);
    assert!(matches!(e, PilError::FirmwareDied { .. }), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(10));
    println!("{e}");
}

/// The legged_gym fixture (`tests/fixtures/legged_gym`), imported as a user's policy is
/// (`host-sim import`'s build), written once for this binary's tests.
fn legged_gym() -> PathBuf {
    static IMG: OnceLock<PathBuf> = OnceLock::new();
    IMG.get_or_init(|| {
        let spec = host_sim::workspace::root().join("tests/fixtures/legged_gym/policy.import.toml");
        let imported = host_sim::import::build(&spec).unwrap();
        let path = std::env::temp_dir().join(format!("star-pil-legged-gym-{}.img", std::process::id()));
        std::fs::write(&path, &imported.bytes).unwrap();
        path
    })
    .clone()
}

/// The board's `pil` ELF for the Cortex-M55, built once.
fn m55_elf() -> PathBuf {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| pil::board_elf_for(None, Mcu::M55).expect("building the M55's PIL program")).clone()
}

fn run_digest_of(policy: &Path, attack: &str, episodes: u32) -> u64 {
    let mut o = RunOptions::new("anymal");
    o.policy = policy.display().to_string();
    o.mask = (attack == "star").then(|| robot_file("mask.img"));
    o.attack = attack.into();
    o.control_steps = STEPS;
    o.episodes = episodes;
    o.threads = Some(1);
    run_cmd::run(&o).unwrap().trace_digest
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn the_legged_gym_fixture_on_the_m55_equals_the_native_run_bit_for_bit() {
    board::require_cross("pil parity of an imported policy");
    let image = legged_gym();
    assert_eq!(std::fs::metadata(&image).unwrap().len(), 764_204);
    let macs = 48 * 512 + 512 * 256 + 256 * 128 + 128 * 12;
    for (attack, episodes) in [("none", 2), ("star", 1), ("pgd", 1)] {
        let t0 = Instant::now();
        let mut o = pil_opts(attack, episodes);
        o.policy = Some(image.display().to_string());
        o.mcu = Mcu::M55;
        o.elf = Some(m55_elf());
        let report = pil::run(&o).unwrap();
        let row = &report.rows[0];
        let native = run_digest_of(&image, attack, episodes);
        assert_eq!(row.run.trace_digest, native, "{attack}: PIL (M55) and native trajectories differ");
        assert_eq!(row.mcu.control_ticks, u64::from(STEPS * episodes));
        assert_eq!((row.mcu.deadline_misses, row.mcu.safe_steps), (0, 0));
        assert_eq!(row.mcu.link.crc_errors + row.mcu.link.out_of_order + row.mcu.link.bad_messages, 0);
        // The tick ran the imported network on board: at least an instruction per MAC.
        assert!(u64::from(row.mcu.worst_control_instructions) > macs, "{:?}", row.mcu);
        println!(
            "legged_gym {attack}: digest {native:#018x} = native; {:.0} PIL control ticks/s; worst {} \
             instructions ({:.1} s)",
            row.ticks_per_s(),
            row.mcu.worst_control_instructions,
            t0.elapsed().as_secs_f64()
        );
    }
}

/// The `pil` program's RAM besides its two weights buffers, after `attacks` have run on
/// `policy` on `mcu`'s board: static RAM less the mask buffer, and the stack's peak (the
/// program writes it to stderr when the link closes).
fn program_ram(mcu: Mcu, elf: &Path, policy: &[u8], forward_macs: u64, attacks: &[AttackSpec]) -> (u64, u64) {
    let robot = host_sim::robots::load_named("anymal").unwrap();
    let mut cfg = QemuConfig::new(elf);
    cfg.mcu = mcu;
    cfg.timeout = Duration::from_secs(60);
    let mut link = FirmwareLink::qemu(&cfg).unwrap();
    let mask = host_sim::victim::load_mask(&robot_file("mask.img")).unwrap();
    link.load_images(policy, Some(&encode_image(mask.robot, mask.body.get()))).unwrap();
    for &spec in attacks {
        let setup = pil::Setup {
            robot: &robot,
            spec,
            budget: firmware::attack::Budget::normalised(0.1),
            seed: 1,
            timing: Some(pil::timing_model_for(spec, forward_macs, mcu)),
            clock_mhz: mcu.cost().clock_mhz,
            control_steps: 1,
        };
        pil::run_attack(&mut link, &setup, 1).unwrap();
    }
    let stderr = link.close(Duration::from_secs(10));
    let peak: u64 = stderr
        .lines()
        .find_map(|l| l.strip_prefix("pil: stack peak ")?.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no stack peak on the board's stderr: {stderr:?}"));
    let (_, ram) = board::elf_sizes(elf).unwrap();
    let mask_len = <firmware::attack::star::MaskBody as firmware::image::ImageBody>::IMAGE_LEN as u64;
    (ram - mask_len, peak)
}

#[test]
#[ignore = "needs the Cortex-M toolchain"]
fn the_pil_programs_own_ram_fits_the_reserve_its_policy_buffer_is_sized_with() {
    board::require_cross("pil RAM reserve");
    use firmware::link::session::{IMPORTED_RAM, PROGRAM_RAM};
    let image = std::fs::read(legged_gym()).unwrap();
    let macs = (48 * 512 + 512 * 256 + 256 * 128 + 128 * 12) as u64;
    let victim = host_sim::victim::load_victim(&robot_file("victim.img")).unwrap();
    let victim = encode_image(victim.robot, victim.body.get());
    let victim_macs = firmware::policy::VictimNet::MACS as u64;
    let cases = [
        ("M55, legged_gym", Mcu::M55, m55_elf(), &image[..], macs, IMPORTED_RAM as u64),
        ("M4F, shipped victim", Mcu::M4f, elf(), &victim[..], victim_macs, PROGRAM_RAM as u64),
    ];
    for (what, mcu, elf, policy, macs, reserve) in cases {
        let (statics, stack) = program_ram(mcu, &elf, policy, macs, &AttackSpec::TABLE);
        println!("{what}, every attack of the tables: {statics} bytes static + {stack} stack <= {reserve}");
        assert!(statics + stack <= reserve, "{what}: {statics} + {stack} > {reserve}");
    }
}
