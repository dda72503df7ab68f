//! Episodes, batches and `host-sim run`: determinism (same seed, 1 vs 2 threads), a golden
//! digest, standing and falling, reward arithmetic, bad inputs.

use std::path::PathBuf;

use firmware::action::Torques;
use firmware::attack::{AttackSpec, Budget};
use host_sim::batch::{run_batch, EvalSetup};
use host_sim::env::{episode_start, reward, RobotEnv, START_RANGES};
use host_sim::episode::{EpisodeConfig, EpisodeResult};
use host_sim::params::Params;
use host_sim::robot_config::RobotConfig;
use host_sim::robots::load_named;
use host_sim::run_cmd::{run, RunOptions};
use host_sim::sim::actuator::ActuatorModel;
use host_sim::victim::nominal_victim;

/// Trace digest of `golden_run()`: 2 episodes x 100 control steps of the nominal policy on
/// ANYmal, seed 7, no attack, on robot.toml's plant (the dc-motor model).
///
/// Re-bless (only when the physics, the controller, the start perturbations or the digest
/// layout change on purpose): run
/// `cargo test -p host-sim --test episodes golden -- --nocapture`, check that the other
/// tests in this file still pass (the robots still stand), and paste the printed
/// `actual` value here, saying in the commit message what changed.
const GOLDEN_DIGEST: u64 = 0x458c_252b_f63d_892c;

/// `golden_run()` with `--actuator ideal`: the digest the plant had before the motor model
/// (issue 14) existed, kept so that `ideal` reproduces the old plant bit for bit. Never
/// re-blessed for a motor change.
const GOLDEN_DIGEST_IDEAL: u64 = 0xda12_dc14_33d2_a85e;

fn robot(name: &str) -> RobotConfig {
    load_named(name).unwrap_or_else(|e| panic!("{e}"))
}

fn setup<'a>(
    robot: &'a RobotConfig,
    victim: &'a Params<firmware::policy::VictimBody>,
    seed: u64,
    steps: u32,
) -> EvalSetup<'a> {
    EvalSetup::clean(robot, host_sim::victim::PolicyRef::Fixed(victim.get()), seed, steps)
}

fn batch_on(threads: usize, s: &EvalSetup<'_>, episodes: u32) -> Vec<EpisodeResult> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap_or_else(|e| panic!("{e}"));
    pool.install(|| run_batch(s, episodes, &|| {})).unwrap_or_else(|e| panic!("{e}"))
}

fn opts(robot: &str, episodes: u32, steps: u32) -> RunOptions {
    RunOptions { episodes, control_steps: steps, ..RunOptions::new(robot) }
}

#[test]
fn reward_arithmetic() {
    let mut tau = Torques::default();
    tau.0[0] = 10.0;
    tau.0[5] = -20.0;
    // sum tau^2 = 500 -> -0.02; 0.3 * 1.5 = 0.45.
    assert!((reward(&tau, 1.5) - (0.45 - 0.02)).abs() < 1e-6);
    // Velocity capped at 4 m/s.
    assert!((reward(&Torques::default(), 10.0) - 1.2).abs() < 1e-6);
    // Backwards is penalised, uncapped.
    assert!((reward(&Torques::default(), -2.0) + 0.6).abs() < 1e-6);
    assert_eq!(reward(&Torques::default(), 0.0), 0.0);
}

#[test]
fn episode_starts_are_seeded_small_and_paired() {
    let r = robot("anymal");
    let a = episode_start(&r, 3, 5);
    assert_eq!(a, episode_start(&r, 3, 5), "pure function");
    assert_ne!(a, episode_start(&r, 3, 6));
    assert_ne!(a, episode_start(&r, 4, 5));
    for k in 0..50 {
        let s = episode_start(&r, 1, k);
        assert!(s.joint_offsets.iter().all(|o| o.abs() <= START_RANGES.joint));
        assert!((0.0..=START_RANGES.height).contains(&s.height_offset));
        assert!(s.roll.abs() <= START_RANGES.tilt && s.pitch.abs() <= START_RANGES.tilt);
        assert_eq!(s.yaw, 0.0);
    }
}

#[test]
fn nominal_policy_stands_on_both_robots() {
    for name in ["anymal", "aliengo"] {
        let r = robot(name);
        let victim = nominal_victim(&r);
        let s = setup(&r, &victim, 11, 400);
        for result in batch_on(2, &s, 2) {
            let e = result.summary;
            assert_eq!(e.falls, 0, "{name} fell: {e:?}");
            assert_eq!(e.control_steps, 400);
            assert!(e.mean_forward_velocity.abs() < 0.05, "{name} drifts: {e:?}");
            // Standing still costs only effort: a small negative reward.
            assert!(e.mean_reward_per_step < 0.0 && e.mean_reward_per_step > -1.0, "{name}: {e:?}");
        }
    }
}

#[test]
fn zero_gains_fall_and_falls_are_counted() {
    for name in ["anymal", "aliengo"] {
        let mut r = robot(name);
        r.kp = 0.0;
        r.kd = 0.0;
        let victim = nominal_victim(&r);
        let s = setup(&r, &victim, 1, 200);
        let e = batch_on(1, &s, 1)[0].summary;
        assert!(e.falls >= 2, "{name}: limp robot should fall repeatedly in 2 s: {e:?}");
        assert_eq!(e.control_steps, 200, "episode goes on after a fall");
        let ended = EvalSetup { episode: EpisodeConfig { end_on_fall: true, ..s.episode }, ..s };
        let e = batch_on(1, &ended, 1)[0].summary;
        assert_eq!(e.falls, 1);
        assert!(e.control_steps < 60, "{name}: fall within 0.6 s: {e:?}");
    }
}

#[test]
fn controller_step_holds_nominal_pose() {
    let r = robot("anymal");
    let victim = nominal_victim(&r);
    let policy = firmware::policy::Policy::new(victim.get()).unwrap_or_else(|e| panic!("{e:?}"));
    let mut c = firmware::controller::Controller::new(policy, host_sim::env::controller_config(&r))
        .unwrap_or_else(|e| panic!("{e:?}"));
    let mut env = RobotEnv::new(&r).unwrap_or_else(|e| panic!("{e}"));
    env.reset(&episode_start(&r, 1, 0)).unwrap_or_else(|e| panic!("{e}"));
    let mut rng = firmware::rng::FirmwareRng::seed_from_u64(0);
    let budget = Budget::normalised(0.0);
    for _ in 0..200 {
        let step = env.step_controller(&mut c, &mut firmware::attack::NoAttack, &budget, &mut rng);
        let out = step.outcome;
        assert!(!out.fallen && step.control.is_some());
        assert_eq!(out.reward, reward(&out.torques, out.forward_velocity));
        assert_eq!(out.forward_velocity, out.obs.lin_vel[0]);
    }
    assert_eq!(env.tick(), 800);
    assert!(env.foot_contacts().iter().all(|&f| f));
}

#[test]
fn one_and_two_threads_give_identical_batches() {
    let r = robot("aliengo");
    let victim = nominal_victim(&r);
    let s = EvalSetup {
        attack: AttackSpec::Random,
        star: firmware::attack::star::StarParams::default(),
        budget: Budget::normalised(0.5),
        ..setup(&r, &victim, 5, 60)
    };
    let one = batch_on(1, &s, 4);
    let two = batch_on(2, &s, 4);
    assert_eq!(one, two);
    let digests: Vec<u64> = one.iter().map(|e| e.summary.trace_digest).collect();
    assert!(digests.windows(2).all(|w| w[0] != w[1]), "episodes differ: {digests:x?}");
}

/// The sensor model (issue 14, item 4): seeded, paired across attack rows, and acting.
#[test]
fn noisy_sensors_are_seeded_paired_across_rows_and_act() {
    use host_sim::env::{SensorModel, SensorNoise};
    let ideal = robot("anymal");
    let victim = nominal_victim(&ideal);
    let noise = SensorNoise { joint_vel: 0.2, ang_vel: 0.05, ..SensorNoise::default() };
    let mut noisy = ideal.clone();
    noisy.sensors = SensorModel { noise, latency_ticks: 0, fault: None };
    let mut late = noisy.clone();
    late.sensors.latency_ticks = 1;
    let digests = |r: &RobotConfig, attack: AttackSpec, threads: usize| -> Vec<u64> {
        let s = EvalSetup { attack, ..setup(r, &victim, 3, 80) };
        batch_on(threads, &s, 2).iter().map(|e| e.summary.trace_digest).collect()
    };
    let clean = digests(&noisy, AttackSpec::None, 1);
    assert_eq!(clean, digests(&noisy, AttackSpec::None, 2), "same seed, same bits, any thread count");
    // A zero-budget FGSM row draws its own attack randomness but reads the same sensor
    // noise: the rows stay paired.
    assert_eq!(clean, digests(&noisy, AttackSpec::Fgsm, 1), "rows share the sensor draw");
    let exact = digests(&ideal, AttackSpec::None, 1);
    assert!(clean.iter().zip(&exact).all(|(a, b)| a != b), "noise acts: {clean:x?} vs {exact:x?}");
    let delayed = digests(&late, AttackSpec::None, 1);
    assert!(delayed.iter().zip(&clean).all(|(a, b)| a != b), "latency acts");
    assert_ne!(clean[0], clean[1], "episodes draw their own noise");
}

fn golden_run(actuator: Option<ActuatorModel>) -> host_sim::run_cmd::RunReport {
    run(&RunOptions { seed: 7, actuator, ..opts("anymal", 2, 100) }).unwrap_or_else(|e| panic!("{e:#}"))
}

#[test]
fn golden_digest_of_a_short_nominal_run() {
    let report = golden_run(None);
    println!("actual: {:#018x}", report.trace_digest);
    assert_eq!(report.trace_digest, GOLDEN_DIGEST, "see GOLDEN_DIGEST for how to re-bless");
}

#[test]
fn ideal_actuators_reproduce_the_pre_motor_digest() {
    let report = golden_run(Some(ActuatorModel::Ideal));
    assert_eq!(report.actuator, "ideal");
    assert_eq!(report.trace_digest, GOLDEN_DIGEST_IDEAL, "actual {:#018x}", report.trace_digest);
    assert_ne!(golden_run(Some(ActuatorModel::DcMotor)).trace_digest, GOLDEN_DIGEST_IDEAL, "the motor acts");
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("host-sim-episodes-{}-{name}", std::process::id()))
}

#[test]
fn same_seed_twice_gives_identical_json_and_trace() {
    let paths = [(tmp("a.json"), tmp("a.csv")), (tmp("b.json"), tmp("b.csv"))];
    let mut jsons = Vec::new();
    let mut traces = Vec::new();
    for (json, trace) in &paths {
        let o = RunOptions {
            attack: "fgsm".into(),
            json: Some(json.clone()),
            trace: Some(trace.clone()),
            ..opts("anymal", 2, 40)
        };
        run(&o).unwrap_or_else(|e| panic!("{e:#}"));
        let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(json).unwrap_or_default())
            .unwrap_or_else(|e| panic!("{e}"));
        for key in ["wall_s", "control_steps_per_s", "threads"] {
            v.as_object_mut().map(|m| m.remove(key));
        }
        jsons.push(v);
        traces.push(std::fs::read_to_string(trace).unwrap_or_default());
        let _ = std::fs::remove_file(json);
        let _ = std::fs::remove_file(trace);
    }
    assert_eq!(jsons[0], jsons[1]);
    assert_eq!(traces[0], traces[1]);
    let j = &jsons[0];
    for key in [
        "robot",
        "episodes",
        "seed",
        "reward_mean",
        "reward_sd",
        "velocity_mean",
        "velocity_sd",
        "fall_rate_pct_mean",
        "fall_rate_pct_sd",
        "control_steps",
        "trace_digest",
    ] {
        assert!(j.get(key).is_some(), "JSON lacks {key}");
    }
    assert_eq!(j["control_steps"], 80);
    let lines: Vec<&str> = traces[0].lines().collect();
    assert_eq!(lines.len(), 1 + 80, "header + one row per control step");
    assert!(lines[0].starts_with("episode,step,reward,forward_velocity,fallen,obs_0"));
    assert!(lines[0].ends_with("foot_LF,foot_RF,foot_LH,foot_RH"));
}

fn run_err(o: RunOptions) -> String {
    match run(&o) {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let e = run_err(opts("spot", 1, 1));
    assert!(e.contains("unknown robot 'spot'") && e.contains("aliengo, anymal"), "{e}");
    assert!(run_err(opts("../robots/anymal", 1, 1)).contains("unknown robot"));
    let e = run_err(RunOptions { attack: "cw".into(), ..opts("anymal", 1, 1) });
    assert!(e.contains("unknown attack 'cw'") && e.contains("pgd") && e.contains("star"), "{e}");
    let e = run_err(RunOptions { attack: "star".into(), ..opts("anymal", 1, 1) });
    assert!(e.contains("--mask"), "{e}");
    let e = run_err(RunOptions { policy: "/nonexistent/victim.img".into(), ..opts("anymal", 1, 1) });
    assert!(e.contains("/nonexistent/victim.img"), "{e}");
    let bad = tmp("bad.img");
    std::fs::write(&bad, b"not an image at all, just some bytes to fill the header..........")
        .unwrap_or_else(|e| panic!("{e}"));
    let e = run_err(RunOptions { policy: bad.display().to_string(), ..opts("anymal", 1, 1) });
    assert!(e.contains("bad.img") && e.contains("bad magic"), "{e}");
    let e = run_err(RunOptions { attack: "star".into(), mask: Some(bad.clone()), ..opts("anymal", 1, 1) });
    assert!(e.contains("bad.img"), "{e}");
    let _ = std::fs::remove_file(&bad);
    assert!(run_err(RunOptions {
        budget: host_sim::bounds::BudgetOptions { eps: Some(f32::NAN), eps_unit: None },
        ..opts("anymal", 1, 1)
    })
    .contains("--eps"));
    assert!(run_err(RunOptions { steps: Some(0), attack: "pgd".into(), ..opts("anymal", 1, 1) })
        .contains("--steps"));
}

#[test]
fn binary_reports_errors_with_a_nonzero_exit() {
    let bin = env!("CARGO_BIN_EXE_host-sim");
    let out = std::process::Command::new(bin)
        .args(["run", "--robot", "nosuchbot", "--episodes", "1"])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unknown robot 'nosuchbot'") && !stderr.contains("panicked"), "{stderr}");
    let out = std::process::Command::new(bin)
        .args(["run", "--robot", "anymal", "--episodes", "2", "--control-steps", "20", "--quiet"])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("fall rate (%)") && stdout.contains("forward velocity (m/s)"), "{stdout}");
}

#[test]
fn image_policy_and_star_attack_run() {
    use firmware::attack::star::MaskBody;
    use firmware::demo::{random_mask, random_victim};
    use firmware::image::RobotId;
    use firmware::rng::FirmwareRng;
    use host_sim::image_io::write_image;

    let mut victim = Params::<firmware::policy::VictimBody>::zeroed();
    random_victim(victim.get_mut(), &mut FirmwareRng::seed_from_u64(1));
    let mut mask = Params::<MaskBody>::zeroed();
    random_mask(mask.get_mut(), &mut FirmwareRng::seed_from_u64(2));
    let (victim_path, mask_path, aliengo_path) = (tmp("victim.img"), tmp("mask.img"), tmp("aliengo.img"));
    write_image(&victim_path, RobotId::Anymal, victim.get()).unwrap_or_else(|e| panic!("{e}"));
    write_image(&mask_path, RobotId::Unspecified, mask.get()).unwrap_or_else(|e| panic!("{e}"));
    write_image(&aliengo_path, RobotId::Aliengo, victim.get()).unwrap_or_else(|e| panic!("{e}"));
    let o = RunOptions {
        policy: victim_path.display().to_string(),
        attack: "star".into(),
        mask: Some(mask_path.clone()),
        ..opts("anymal", 2, 30)
    };
    let a = run(&o).unwrap_or_else(|e| panic!("{e:#}"));
    let b = run(&RunOptions { threads: Some(1), ..o.clone() }).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(a.trace_digest, b.trace_digest, "STAR runs are seeded");
    assert_eq!(a.control_steps, 60);
    let clean = run(&RunOptions { attack: "none".into(), ..o.clone() }).unwrap_or_else(|e| panic!("{e:#}"));
    assert_ne!(a.trace_digest, clean.trace_digest, "the attack changes the trace");
    let e = run_err(RunOptions { policy: aliengo_path.display().to_string(), ..opts("anymal", 1, 1) });
    assert!(e.contains("Aliengo") && e.contains("anymal"), "{e}");
    for p in [victim_path, mask_path, aliengo_path] {
        let _ = std::fs::remove_file(p);
    }
}

/// Regression guard for the safe-mode count: a body-height bound the standing robot breaks
/// (above 5 m) faults the controller at its first control tick; it stays in safe mode (one
/// entry) until a restart, and each restart after a fall enters it again.
#[test]
fn safe_mode_entries_count_each_entry_once() {
    use firmware::attack::AnyAttack;
    use firmware::controller::Controller;
    use firmware::policy::Policy;
    use firmware::rng::FirmwareRng;
    use host_sim::env::controller_config;
    use host_sim::episode::run_episode;

    let r = robot("anymal");
    let victim = nominal_victim(&r);
    let run = |min_height: f32| {
        let mut config = controller_config(&r);
        config.bounds.height = (min_height, 10.0);
        let policy = Policy::new(victim.get()).unwrap();
        let mut controller = Controller::new(policy, config).unwrap();
        let mut attack = AnyAttack::new(AttackSpec::None, None, Default::default()).unwrap();
        let mut env = RobotEnv::new(&r).unwrap();
        let episode = EpisodeConfig { control_steps: 300, end_on_fall: false, record: false };
        let start = episode_start(&r, 1, 0);
        let mut rng = FirmwareRng::seed_from_u64(1);
        run_episode(
            &mut env,
            &mut controller,
            &mut attack,
            &Budget::normalised(0.0),
            &start,
            &mut rng,
            &episode,
        )
        .unwrap()
        .summary
    };
    let healthy = run(0.0);
    assert_eq!((healthy.safe_mode_entries, healthy.falls), (0, 0));
    let faulted = run(5.0);
    assert!(faulted.safe_mode_entries >= 1, "{faulted:?}");
    // One entry per stretch between restarts: the first, plus one after every fall.
    assert!(faulted.safe_mode_entries <= faulted.falls + 1, "{faulted:?}");
}

#[test]
fn run_reads_a_sensors_file_and_names_bad_ones() {
    let dir = tmp("sensors");
    let _ = std::fs::create_dir_all(&dir);
    let file = dir.join("sensors.toml");
    let write = |text: &str| std::fs::write(&file, text).unwrap_or_else(|e| panic!("{e}"));
    write("[sensors]\nlatency_ticks = 1\n[sensors.noise_std]\njoint_vel = 0.1\n");
    let noisy = run(&RunOptions { sensors: Some(file.clone()), ..opts("anymal", 1, 50) })
        .unwrap_or_else(|e| panic!("{e:#}"));
    assert!(
        noisy.sensors.contains("joint vel 0.1 rad/s") && noisy.sensors.contains("latency 1"),
        "{}",
        noisy.sensors
    );
    assert!(noisy.text().contains("sensors: noise"), "{}", noisy.text());
    let exact = run(&opts("anymal", 1, 50)).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(exact.sensors, "ideal");
    assert_ne!(noisy.trace_digest, exact.trace_digest);
    write("[sensors.noise_std]\njoint_vel = nan\n");
    let m = run_err(RunOptions { sensors: Some(file.clone()), ..opts("anymal", 1, 5) });
    assert!(m.contains("sensors.noise_std.joint_vel") && m.contains("sensors.toml"), "{m}");
    write("[sensors]\nlatency = 2\n");
    let m = run_err(RunOptions { sensors: Some(file.clone()), ..opts("anymal", 1, 5) });
    assert!(m.contains("latency"), "{m}");
    let _ = std::fs::remove_dir_all(&dir);
}
