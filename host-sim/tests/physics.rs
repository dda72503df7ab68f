//! Fidelity tests of the quadruped physics (both robots): standing under a PD hold, joint
//! anchor drift, fixed-base tracking, fall detection, determinism, observation layout.
//!
//! The PD servo is written inline (tau = kp (q_ref - q) - kd qd, clamped to the torque
//! limits); the firmware's controller replaces it in the real loop.

use std::path::{Path, PathBuf};

use host_sim::robot_config::{RobotConfig, NUM_JOINTS};
use host_sim::sim::{InitialState, PhysicsSettings, QuadrupedWorld, PHYSICS_DT};

fn robot_dir(robot: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots").join(robot)
}

fn load(robot: &str) -> RobotConfig {
    let dir = robot_dir(robot);
    match RobotConfig::load(&dir.join("robot.toml")) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

fn world(config: &RobotConfig, settings: PhysicsSettings) -> QuadrupedWorld {
    match QuadrupedWorld::with_settings(config, config.robot_dir(), settings) {
        Ok(w) => w,
        Err(e) => panic!("{e}"),
    }
}

/// The PD servo the tests use.
fn pd(config: &RobotConfig, world: &QuadrupedWorld, q_ref: &[f32; NUM_JOINTS]) -> [f32; NUM_JOINTS] {
    let (q, qd) = world.joint_state();
    std::array::from_fn(|k| {
        let limit = config.torque_limits[k];
        (config.kp * (q_ref[k] - q[k]) - config.kd * qd[k]).clamp(-limit, limit)
    })
}

/// Seconds to steps at the physics rate.
fn steps(seconds: f32) -> usize {
    (seconds / PHYSICS_DT).round() as usize
}

struct StandingRun {
    /// Trunk height range over the last 2 s, m.
    late_height: (f32, f32),
    /// Step of the first non-foot contact, if any.
    fell_at: Option<usize>,
    /// Foot contacts at the end.
    feet: [bool; 4],
    /// Largest joint anchor error seen, m.
    max_anchor: f32,
}

/// 4 s of PD hold of the nominal pose after a drop of `drop` metres.
fn stand(robot: &str, drop: f32) -> StandingRun {
    stand_with(&load(robot), drop)
}

/// [`stand`] with an explicit configuration.
fn stand_with(config: &RobotConfig, drop: f32) -> StandingRun {
    let mut w = world(config, PhysicsSettings::default());
    let start = InitialState { height_offset: drop, ..Default::default() };
    w.reset(&start).unwrap_or_else(|e| panic!("{e}"));
    let mut run =
        StandingRun { late_height: (f32::MAX, f32::MIN), fell_at: None, feet: [false; 4], max_anchor: 0.0 };
    for step in 0..steps(4.0) {
        let tau = pd(config, &w, &config.nominal_joint_angles);
        w.apply_torques_and_step(&tau);
        if w.fallen() && run.fell_at.is_none() {
            run.fell_at = Some(step);
        }
        run.max_anchor = run.max_anchor.max(w.max_joint_anchor_error());
        if step >= steps(2.0) {
            let h = w.observation()[0];
            run.late_height = (run.late_height.0.min(h), run.late_height.1.max(h));
        }
    }
    run.feet = w.foot_contacts();
    run
}

fn check_standing(robot: &str) {
    check_run(robot, &stand(robot, 0.02));
}

fn check_run(robot: &str, run: &StandingRun) {
    let (lo, hi) = run.late_height;
    println!(
        "{robot}: height over last 2 s {lo:.4}..{hi:.4} m, anchor error max {:.3} mm",
        run.max_anchor * 1e3
    );
    assert_eq!(run.fell_at, None, "{robot}: non-foot contact");
    assert_eq!(run.feet, [true; 4], "{robot}: all four feet on the ground");
    assert!(hi - lo < 0.01, "{robot}: height not steady: {lo}..{hi}");
    assert!(lo > 0.3, "{robot}: trunk sank to {lo} m");
    assert!(run.max_anchor < 1e-3, "{robot}: joint anchor drift {} m", run.max_anchor);
}

/// The `dc-motor` plant (torque-speed envelope, friction, armature) of both robots, with the
/// parameters documented in their robot.toml, holds the nominal pose as the ideal one does.
#[test]
fn dc_motor_plant_stands_after_a_small_drop() {
    for robot in ["anymal", "aliengo"] {
        let mut config = load(robot);
        assert!(config.actuators.dc_motor.is_some(), "{robot}: dc-motor parameters documented");
        config.actuators.model = host_sim::sim::actuator::ActuatorModel::DcMotor;
        check_run(robot, &stand_with(&config, 0.02));
    }
}

#[test]
fn anymal_stands_after_a_small_drop() {
    check_standing("anymal");
}

#[test]
fn aliengo_stands_after_a_small_drop() {
    check_standing("aliengo");
}

/// Mean absolute tracking error, rad, of a 1 Hz, 0.3 rad sinusoid about the nominal pose on
/// every joint, base fixed in the air, over 2 s after a 1 s settle.
fn fixed_base_tracking_error(robot: &str) -> f32 {
    let config = load(robot);
    let settings = PhysicsSettings { fixed_base: true, ..Default::default() };
    let mut w = world(&config, settings);
    let lift = InitialState { height_offset: 0.5, ..Default::default() };
    w.reset(&lift).unwrap_or_else(|e| panic!("{e}"));
    let (mut sum, mut count) = (0.0f64, 0usize);
    for step in 0..steps(3.0) {
        let t = step as f32 * PHYSICS_DT;
        let phase = (2.0 * std::f32::consts::PI * t).sin();
        let q_ref: [f32; NUM_JOINTS] = std::array::from_fn(|k| config.nominal_joint_angles[k] + 0.3 * phase);
        let tau = pd(&config, &w, &q_ref);
        w.apply_torques_and_step(&tau);
        if step >= steps(1.0) {
            let (q, _) = w.joint_state();
            let t_next = (step + 1) as f32 * PHYSICS_DT;
            let phase_next = (2.0 * std::f32::consts::PI * t_next).sin();
            for (k, q_k) in q.iter().enumerate() {
                let target = config.nominal_joint_angles[k] + 0.3 * phase_next;
                sum += f64::from((target - q_k).abs());
                count += 1;
            }
        }
    }
    (sum / count as f64) as f32
}

#[test]
fn fixed_base_sinusoid_is_tracked() {
    for robot in ["anymal", "aliengo"] {
        let err = fixed_base_tracking_error(robot);
        println!("{robot}: mean |error| {:.1} mrad on a 1 Hz 0.3 rad sinusoid", err * 1e3);
        // Bound: 40 mrad (13 % of the amplitude); measured values are in PHYSICS.md.
        assert!(err < 0.04, "{robot}: mean tracking error {err} rad");
    }
}

#[test]
fn zero_gains_fall_is_detected_within_half_a_second() {
    for robot in ["anymal", "aliengo"] {
        let config = load(robot);
        let mut w = world(&config, PhysicsSettings::default());
        let fell_at = (0..steps(0.5)).find(|_| {
            w.apply_torques_and_step(&[0.0; NUM_JOINTS]);
            w.fallen()
        });
        println!("{robot}: limp robot fell at step {fell_at:?}");
        assert!(fell_at.is_some(), "{robot}: no fall detected in 0.5 s");
    }
}

/// 1 s of PD tracking of a perturbed start with a moving target; every observation.
fn trajectory(config: &RobotConfig, w: &mut QuadrupedWorld) -> Vec<[f32; 34]> {
    let start = InitialState {
        joint_offsets: std::array::from_fn(|k| 0.01 * (k as f32 - 6.0)),
        height_offset: 0.03,
        roll: 0.02,
        pitch: -0.01,
        base_linear_velocity: [0.1, 0.0, 0.0],
        ..Default::default()
    };
    w.reset(&start).unwrap_or_else(|e| panic!("{e}"));
    (0..steps(1.0))
        .map(|step| {
            let s = (step as f32 * 0.05).sin();
            let q_ref = std::array::from_fn(|k| config.nominal_joint_angles[k] + 0.2 * s);
            let tau = pd(config, w, &q_ref);
            w.apply_torques_and_step(&tau);
            w.observation()
        })
        .collect()
}

fn bits(obs: &[[f32; 34]]) -> Vec<u32> {
    obs.iter().flatten().map(|v| v.to_bits()).collect()
}

#[test]
fn same_inputs_give_bit_identical_observations() {
    let config = load("anymal");
    let mut a = world(&config, PhysicsSettings::default());
    let mut b = world(&config, PhysicsSettings::default());
    let first = bits(&trajectory(&config, &mut a));
    assert_eq!(first, bits(&trajectory(&config, &mut b)), "two worlds differ");
    assert_eq!(first, bits(&trajectory(&config, &mut a)), "a reset world differs");
}

#[test]
fn observation_layout_matches_raisim() {
    let config = load("anymal");
    let mut w = world(&config, PhysicsSettings::default());
    let obs = w.observation();
    assert!((obs[0] - config.trunk_height).abs() < 1e-6, "height {}", obs[0]);
    assert!((obs[1]).abs() < 1e-6 && (obs[2]).abs() < 1e-6 && (obs[3] - 1.0).abs() < 1e-6);
    for k in 0..NUM_JOINTS {
        assert!((obs[4 + k] - config.nominal_joint_angles[k]).abs() < 1e-5, "joint {k}");
    }
    assert!(obs[16..].iter().all(|v| v.abs() < 1e-6), "at rest");

    // Pitched by 0.2 rad, yawed by 90 degrees, moving along world x at 1 m/s, spinning
    // about world z at 0.5 rad/s, one joint moving at 2 rad/s.
    let pitch = 0.2f32;
    let start = InitialState {
        pitch,
        yaw: std::f32::consts::FRAC_PI_2,
        base_linear_velocity: [1.0, 0.0, 0.0],
        base_angular_velocity: [0.0, 0.0, 0.5],
        joint_velocities: std::array::from_fn(|k| if k == 4 { 2.0 } else { 0.0 }),
        ..Default::default()
    };
    w.reset(&start).unwrap_or_else(|e| panic!("{e}"));
    let obs = w.observation();
    let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
    // World z in the body frame: third row of R = Rz(yaw) Ry(pitch).
    assert!(
        close(obs[1], -pitch.sin()) && close(obs[2], 0.0) && close(obs[3], pitch.cos()),
        "{:?}",
        &obs[1..4]
    );
    // World +x is the body's -y after a 90 degree yaw (and pitch mixes nothing in y).
    assert!(close(obs[17], -1.0), "body linvel {:?}", &obs[16..19]);
    // World z spin in the body frame: (-sin p, 0, cos p) * 0.5.
    assert!(close(obs[19], -0.5 * pitch.sin()) && close(obs[21], 0.5 * pitch.cos()), "{:?}", &obs[19..22]);
    assert!(close(obs[22 + 4], 2.0) && close(obs[22 + 3], 0.0), "joint velocities {:?}", &obs[22..]);
}

#[test]
fn non_finite_inputs_do_not_panic() {
    let config = load("aliengo");
    let mut w = world(&config, PhysicsSettings::default());
    let bad = InitialState { roll: f32::NAN, ..Default::default() };
    assert!(w.reset(&bad).is_err());
    let mut tau = [0.0; NUM_JOINTS];
    tau[0] = f32::NAN;
    tau[1] = f32::INFINITY;
    tau[2] = 1e9;
    w.apply_torques_and_step(&tau);
    assert!(w.observation().iter().all(|v| v.is_finite()));
}

#[test]
fn robots_have_their_reference_masses() {
    for (robot, mass, bodies) in [("anymal", 30.42, 13), ("aliengo", 24.94, 13)] {
        let w = world(&load(robot), PhysicsSettings::default());
        let total: f32 = w.model().bodies.iter().map(|b| b.mass.mass()).sum();
        assert!((total - mass).abs() < 0.01, "{robot}: {total} kg");
        assert_eq!(w.body_poses().len(), bodies);
        assert!(w.link_poses().len() > bodies, "{robot}: merged links are listed");
    }
}

/// `trunk_mass_scale` (the plant report's +-20% variation) acts: under the same PD hold a
/// heavier trunk settles lower and a lighter one higher, and both still stand.
#[test]
fn heavier_trunk_settles_lower_under_the_same_pd() {
    for robot in ["anymal", "aliengo"] {
        let mut config = load(robot);
        let settle = |scale: f32, config: &mut RobotConfig| {
            config.trunk_mass_scale = scale;
            let run = stand_with(config, 0.02);
            assert_eq!((run.fell_at, run.feet), (None, [true; 4]), "{robot} x{scale}: does not stand");
            run.late_height.0
        };
        let (light, nominal, heavy) =
            (settle(0.8, &mut config), settle(1.0, &mut config), settle(1.2, &mut config));
        assert!(light > nominal && nominal > heavy, "{robot}: heights {light} / {nominal} / {heavy} m");
    }
}

/// First physics step (from 0) after which `fallen()` holds, with zero torques, within 1 s.
fn fall_step(config: &RobotConfig, settings: PhysicsSettings, start: &InitialState) -> Option<usize> {
    let mut w = world(config, settings);
    w.reset(start).unwrap_or_else(|e| panic!("{e}"));
    (0..steps(1.0)).find(|_| {
        w.apply_torques_and_step(&[0.0; NUM_JOINTS]);
        w.fallen()
    })
}

/// Regression: with ground colliders on the feet only, a fall (zero torques, from four
/// starts) is found at the same physics step as with every body's colliders, on both robots.
#[test]
fn feet_only_contacts_find_each_fall_at_the_same_step() {
    let feet_only = PhysicsSettings::feet_only();
    for robot in ["anymal", "aliengo"] {
        let config = load(robot);
        for start in [
            InitialState::default(),
            InitialState { roll: 0.6, ..Default::default() },
            InitialState { pitch: 0.5, height_offset: 0.1, ..Default::default() },
            InitialState { roll: -0.3, base_linear_velocity: [1.0, 0.5, -0.5], ..Default::default() },
        ] {
            let all = fall_step(&config, PhysicsSettings::default(), &start);
            assert!(all.is_some(), "{robot} {start:?}: no fall in 1 s");
            assert_eq!(fall_step(&config, feet_only, &start), all, "{robot} {start:?}");
        }
    }
}
