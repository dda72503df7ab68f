//! The controller: the PD law on the latest targets, the 100/400 Hz schedule, and the
//! latched safe mode; never a NaN or out-of-limit torque on any input (proptest over
//! arbitrary f32 bit patterns); in-bounds sensors keep it Running on the PD law, and
//! arbitrary bits lead only to Running (when they happen to be plausible) or the safe mode
//! the bounds check names, with damping torques (proptest).

use firmware::action::{Action, Torques};
use firmware::attack::single_step::RandomNoise;
use firmware::attack::{Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Mode, Tick};
use firmware::demo::{random_observation, random_victim};
use firmware::obs::{JointState, Observation, NUM_JOINTS, OBS_DIM};
use firmware::pd::clamp_symmetric;
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;
use firmware::safety::{Fault, SensorBounds};
use proptest::prelude::*;

fn body() -> Vec<f32> {
    let mut flat = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(11));
    flat
}

fn controller(flat: &[f32]) -> Controller<'_> {
    let policy = Policy::new(VictimBody::from_flat(flat).unwrap()).unwrap();
    Controller::new(policy, ControllerConfig::paper(80.0)).unwrap()
}

fn assert_safe_torques(tau: &Torques, limit: f32) {
    for t in tau.0 {
        assert!(t.is_finite() && t.abs() <= limit, "torque {t}");
    }
}

#[test]
fn policy_runs_every_fourth_tick_and_servo_tracks_its_targets() {
    let flat = body();
    let mut c = controller(&flat);
    let mut rng = FirmwareRng::seed_from_u64(1);
    let obs = random_observation(&mut rng);
    let budget = Budget::normalised(0.0);
    let mut control_ticks = 0;
    for t in 0..16u64 {
        let out = c.step(Tick(t), &obs, &mut NoAttack, &budget, &mut rng);
        if let Some(ctl) = out.control {
            control_ticks += 1;
            assert_eq!(t % 4, 0);
            // Targets = nominal + 0.3 * action.
            let p = c.policy();
            assert_eq!(ctl.targets, p.targets(&ctl.action));
        }
        let js = obs.joint_state();
        let g = &c.config().gains;
        for j in 0..12 {
            let want =
                (g.kp[j] * (c.targets().0[j] - js.q[j]) + g.kd[j] * (0.0 - js.qd[j])).clamp(-80.0, 80.0);
            assert_eq!(out.torques.0[j], want);
        }
    }
    assert_eq!(control_ticks, 4);
    assert_eq!(c.status().control_ticks, 4);
    assert_eq!(c.status().servo_ticks, 16);
}

#[test]
fn nan_sensor_latches_safe_mode_until_reset() {
    let flat = body();
    let mut c = controller(&flat);
    let mut rng = FirmwareRng::seed_from_u64(2);
    let mut obs = random_observation(&mut rng);
    let budget = Budget::normalised(0.0);
    c.step(Tick(0), &obs, &mut NoAttack, &budget, &mut rng);
    obs.joint_vel[3] = f32::NAN;
    let out = c.step(Tick(4), &obs, &mut NoAttack, &budget, &mut rng);
    assert_eq!(c.status().mode, Mode::Safe(Fault::NonFiniteSensor(22 + 3)));
    assert!(out.control.is_none());
    assert_eq!(out.torques.0[3], 0.0, "broken velocity sensor gives no torque");
    // Good data again: still safe (latched), damping only.
    obs.joint_vel[3] = 1.0;
    let out = c.step(Tick(8), &obs, &mut NoAttack, &budget, &mut rng);
    assert!(out.control.is_none());
    assert_eq!(out.torques.0[3], -2.0);
    c.reset();
    assert_eq!(c.status().mode, Mode::Running);
    assert!(c.step(Tick(0), &obs, &mut NoAttack, &budget, &mut rng).control.is_some());
}

#[test]
fn absurd_values_stale_targets_and_clock_faults() {
    let flat = body();
    let mut rng = FirmwareRng::seed_from_u64(3);
    let budget = Budget::normalised(0.0);
    let good = random_observation(&mut rng);

    let mut c = controller(&flat);
    let mut bad = good;
    bad.height = 1e9;
    c.step(Tick(0), &bad, &mut NoAttack, &budget, &mut rng);
    assert_eq!(c.status().mode, Mode::Safe(Fault::SensorOutOfRange(0)));

    let mut c = controller(&flat);
    c.step(Tick(0), &good, &mut NoAttack, &budget, &mut rng);
    c.servo_tick(Tick(9), &good.joint_state());
    assert_eq!(c.status().mode, Mode::Safe(Fault::StaleTargets));

    let mut c = controller(&flat);
    c.step(Tick(4), &good, &mut NoAttack, &budget, &mut rng);
    c.servo_tick(Tick(3), &good.joint_state());
    assert_eq!(c.status().mode, Mode::Safe(Fault::ClockWentBackwards));
}

fn any_f32() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn never_a_nan_or_out_of_limit_torque(
        values in proptest::collection::vec(any_f32(), OBS_DIM),
        offset in proptest::collection::vec(any_f32(), 12),
        ticks in 1u64..12,
    ) {
        let flat = body();
        let mut c = controller(&flat);
        let mut rng = FirmwareRng::seed_from_u64(4);
        let obs = Observation::from_array(values.as_slice().try_into().unwrap());
        let mut exploration = Action::default();
        exploration.0.copy_from_slice(&offset);
        c.set_exploration(exploration);
        let budget = Budget::normalised(0.1);
        for t in 0..ticks {
            let out = c.step(Tick(t), &obs, &mut NoAttack, &budget, &mut rng);
            assert_safe_torques(&out.torques, 80.0);
            if let Some(ctl) = out.control {
                prop_assert!(ctl.targets.0.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn servo_alone_is_safe_on_arbitrary_joint_bits(
        q in proptest::collection::vec(any_f32(), 12),
        qd in proptest::collection::vec(any_f32(), 12),
    ) {
        let flat = body();
        let mut c = controller(&flat);
        let js = JointState { q: q.as_slice().try_into().unwrap(), qd: qd.as_slice().try_into().unwrap() };
        let tau = c.servo_tick(Tick(0), &js);
        assert_safe_torques(&tau, 80.0);
        let tau = c.servo_tick(Tick(1), &js);
        assert_safe_torques(&tau, 80.0);
    }
}

/// An observation inside `SensorBounds::default()` with a margin: height 0-2 m (bounds -1..5),
/// an up vector of length 0.85-1.15 (0.8..1.2), |q| < 12 rad (4 pi), |v| < 19.9 m/s (20),
/// |w| < 49.9 rad/s (50), |qd| < 99 rad/s (100).
fn in_bounds_observation() -> impl Strategy<Value = Observation> {
    let f = |lim: f32| proptest::collection::vec(-lim..lim, NUM_JOINTS);
    (
        0.0f32..2.0,
        (0.0f32..core::f32::consts::PI, 0.0f32..core::f32::consts::TAU, 0.85f32..1.15),
        f(12.0),
        proptest::collection::vec(-19.9f32..19.9, 3),
        proptest::collection::vec(-49.9f32..49.9, 3),
        f(99.0),
    )
        .prop_map(|(height, (theta, phi, r), q, v, w, qd)| {
            let mut o = Observation { height, ..Observation::default() };
            o.up_in_body = [r * theta.sin() * phi.cos(), r * theta.sin() * phi.sin(), r * theta.cos()];
            o.joint_pos.copy_from_slice(&q);
            o.lin_vel.copy_from_slice(&v);
            o.ang_vel.copy_from_slice(&w);
            o.joint_vel.copy_from_slice(&qd);
            o
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Running mode: with plausible sensors (a new observation every physics step, two
    /// control periods, random-noise attack, an exploration offset) the controller never
    /// leaves Running, every action is the mean plus the offset, every target that action's,
    /// and every torque is the PD law on its latest targets, finite and within limits.
    #[test]
    fn in_bounds_sensors_stay_running_on_the_pd_law(
        obs in proptest::collection::vec(in_bounds_observation(), 8),
        offset in proptest::collection::vec(-3.0f32..3.0, NUM_JOINTS),
        seed in any::<u64>(),
    ) {
        let flat = body();
        let mut c = controller(&flat);
        let mut rng = FirmwareRng::seed_from_u64(seed);
        let mut exploration = Action::default();
        exploration.0.copy_from_slice(&offset);
        c.set_exploration(exploration);
        let budget = Budget::normalised(0.1);
        let bounds = SensorBounds::default();
        for (t, o) in obs.iter().enumerate() {
            prop_assert_eq!(bounds.check_observation(o), Ok(()), "the strategy stays in bounds");
            let out = c.step(Tick(t as u64), o, &mut RandomNoise, &budget, &mut rng);
            prop_assert_eq!(c.status().mode, Mode::Running, "tick {}", t);
            prop_assert_eq!(out.control.is_some(), t % 4 == 0);
            if let Some(ctl) = out.control {
                for ((a, m), o) in ctl.action.0.iter().zip(&ctl.mean.0).zip(&offset) {
                    prop_assert_eq!(a.to_bits(), (m + o).to_bits());
                }
                prop_assert_eq!(ctl.targets, c.policy().targets(&ctl.action));
            }
            let g = &c.config().gains;
            for (j, tau) in out.torques.0.iter().enumerate() {
                prop_assert!(tau.is_finite() && tau.abs() <= g.torque_limit[j], "torque {}", tau);
                let p = g.kp[j] * (c.targets().0[j] - o.joint_pos[j]);
                let d = g.kd[j] * (0.0 - o.joint_vel[j]);
                prop_assert_eq!(tau.to_bits(), clamp_symmetric(p + d, g.torque_limit[j]).to_bits());
            }
        }
        prop_assert_eq!(c.status().control_ticks, 2);
    }

    /// Arbitrary bit patterns: the controller either runs (the bits happen to be plausible)
    /// or enters exactly the safe mode the bounds check names, and stays there (latched) with
    /// damping-only torques: never a NaN torque, never a panic.
    #[test]
    fn arbitrary_bits_reach_only_the_named_safe_mode(
        values in proptest::collection::vec(any_f32(), OBS_DIM),
        ticks in 1u64..10,
    ) {
        let flat = body();
        let mut c = controller(&flat);
        let mut rng = FirmwareRng::seed_from_u64(5);
        let obs = Observation::from_array(values.as_slice().try_into().unwrap());
        let want = match SensorBounds::default().check_observation(&obs) {
            Ok(()) => Mode::Running,
            Err(f) => Mode::Safe(f),
        };
        let budget = Budget::normalised(0.1);
        for t in 0..ticks {
            let out = c.step(Tick(t), &obs, &mut NoAttack, &budget, &mut rng);
            assert_safe_torques(&out.torques, 80.0);
            if want == Mode::Running {
                // Plausible bits: only the targets may go stale, never before tick 9.
                prop_assert_eq!(c.status().mode, Mode::Running);
                continue;
            }
            prop_assert_eq!(c.status().mode, want, "tick {}", t);
            prop_assert!(out.control.is_none());
            for (tau, qd) in out.torques.0.iter().zip(&obs.joint_vel) {
                let v = if qd.is_finite() { *qd } else { 0.0 };
                prop_assert_eq!(tau.to_bits(), clamp_symmetric(-2.0 * v, 80.0).to_bits());
            }
        }
    }
}
