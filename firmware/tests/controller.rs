//! The controller: the PD law on the latest targets, the 100/400 Hz schedule, and the
//! latched safe mode; never a NaN or out-of-limit torque on any input (proptest over
//! arbitrary f32 bit patterns).

use firmware::action::Torques;
use firmware::attack::{Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Mode, Tick};
use firmware::demo::{random_observation, random_victim};
use firmware::obs::{JointState, Observation, OBS_DIM};
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;
use firmware::safety::Fault;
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
        ff in proptest::collection::vec(any_f32(), 12),
        ticks in 1u64..12,
    ) {
        let flat = body();
        let mut c = controller(&flat);
        let mut rng = FirmwareRng::seed_from_u64(4);
        let obs = Observation::from_array(values.as_slice().try_into().unwrap());
        let mut tau_ff = Torques::default();
        tau_ff.0.copy_from_slice(&ff);
        c.set_feedforward(tau_ff);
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
