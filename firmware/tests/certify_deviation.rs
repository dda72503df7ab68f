//! The certified action deviation and radius (`firmware::certify::{deviation, radius}`) on
//! the shipped victims (robots/*/victim.img) at each robot's budget (robot.toml: ANYmal raw
//! 0.1, Aliengo raw 0.025) and on demo victims:
//!
//! - soundness, the check of issue 33 item 2: at every state tried, the certified bound on
//!   the largest action deviation is at least what the firmware's PGD-20 with random
//!   restarts reaches, for IBP, CROWN-IBP and CROWN;
//! - the certified radius: PGD-20 at the radius stays within `delta`, the bound at the
//!   refuted end is over it, CROWN's radius is at least IBP's;
//! - a bad `delta` is an error.
//!
//! `shipped_victims_deviation_report` prints bound / reached per method
//! (`cargo test -p star-firmware --test certify_deviation report -- --nocapture`).

mod support;

use firmware::attack::{BudgetSpec, BudgetUnit};
use firmware::certify::deviation::{deviation_bound, reached_deviation};
use firmware::certify::radius::certified_radius;
use firmware::certify::{budget, BoundMethod, CertifyError, VictimCertifyWork};
use firmware::demo::{random_observation, random_victim};
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;

fn demo(seed: u64) -> Vec<f32> {
    let mut storage = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut storage).unwrap(), &mut FirmwareRng::seed_from_u64(seed));
    storage
}

/// The robots' budgets, as robot.toml states them.
const ROBOTS: [(&str, f32); 2] = [("anymal", 0.1), ("aliengo", 0.025)];

/// Per method, the mean of bound / reached over `states` random states, asserting bound >=
/// reached at each.
fn bound_over_reached(storage: &[f32], spec: BudgetSpec, states: usize, seed: u64) -> [f64; 3] {
    let policy = Policy::new(VictimBody::from_flat(storage).unwrap()).unwrap();
    let b = budget(spec, &policy).unwrap();
    let mut work = Box::new(VictimCertifyWork::new());
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut sum = [0.0f64; 3];
    for state in 0..states {
        let obs = random_observation(&mut rng);
        let reached = reached_deviation(&policy, &obs, &b, 20, 4, &mut rng);
        assert!(reached > 0.0, "state {state}: PGD moved nothing");
        for (s, m) in sum.iter_mut().zip(BoundMethod::ALL) {
            let d = deviation_bound(&policy, &obs, &b, m, &mut *work).unwrap();
            assert!(
                d.bound >= reached,
                "state {state} {spec:?} {}: bound {} under reached {reached}",
                m.name(),
                d.bound
            );
            *s += f64::from(d.bound / reached);
        }
    }
    sum.map(|s| s / states as f64)
}

#[test]
fn the_certified_deviation_is_never_below_what_pgd_reaches() {
    for (robot, eps) in ROBOTS {
        let storage = support::shipped_victim(robot);
        for spec in [BudgetSpec::new(eps, BudgetUnit::Raw), BudgetSpec::new(0.05, BudgetUnit::Normalised)] {
            bound_over_reached(&storage, spec, 12, 1);
        }
    }
    bound_over_reached(&demo(4), BudgetSpec::new(0.05, BudgetUnit::Normalised), 12, 2);
}

#[test]
fn the_certified_radius_holds_and_crown_certifies_at_least_as_far_as_ibp() {
    for (robot, eps) in ROBOTS {
        let storage = support::shipped_victim(robot);
        let policy = Policy::new(VictimBody::from_flat(&storage).unwrap()).unwrap();
        let mut work = Box::new(VictimCertifyWork::new());
        let mut rng = FirmwareRng::seed_from_u64(3);
        for state in 0..4 {
            let obs = random_observation(&mut rng);
            // delta: what PGD reaches at the robot's budget, so the radius is near it.
            let at_budget = budget(BudgetSpec::new(eps, BudgetUnit::Raw), &policy).unwrap();
            let delta = reached_deviation(&policy, &obs, &at_budget, 20, 2, &mut rng);
            let mut radii = Vec::new();
            for m in [BoundMethod::Ibp, BoundMethod::Crown] {
                let r = certified_radius(&policy, &obs, BudgetUnit::Raw, delta, m, &mut *work, 24).unwrap();
                let what = format!("{robot} state {state} {} delta {delta}: {r:?}", m.name());
                assert!(r.eps > 0.0 && r.eps < eps * 1.0001, "{what}: radius beyond PGD's own budget");
                let at = budget(BudgetSpec::new(r.eps, BudgetUnit::Raw), &policy).unwrap();
                assert!(deviation_bound(&policy, &obs, &at, m, &mut *work).unwrap().bound <= delta, "{what}");
                assert!(
                    reached_deviation(&policy, &obs, &at, 20, 4, &mut rng) <= delta,
                    "{what}: PGD beyond delta"
                );
                let refuted = r.refuted.unwrap();
                let past = budget(BudgetSpec::new(refuted, BudgetUnit::Raw), &policy).unwrap();
                assert!(
                    deviation_bound(&policy, &obs, &past, m, &mut *work).unwrap().bound > delta,
                    "{what}"
                );
                radii.push(r.eps);
            }
            assert!(
                radii[1] >= radii[0],
                "{robot} state {state}: CROWN radius {} under IBP's {}",
                radii[1],
                radii[0]
            );
        }
    }
}

/// The deviation bound is the farther end of the farthest joint, on either side.
#[test]
fn max_deviation_takes_the_farther_end_of_every_joint() {
    let storage = demo(2);
    let policy = Policy::new(VictimBody::from_flat(&storage).unwrap()).unwrap();
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(2));
    let b = budget(BudgetSpec::new(0.05, BudgetUnit::Normalised), &policy).unwrap();
    let mut work = Box::new(VictimCertifyWork::new());
    let d = deviation_bound(&policy, &obs, &b, BoundMethod::Crown, &mut *work).unwrap();
    let mut bounds = d.bounds;
    for j in 0..12 {
        bounds.action_lo.0[j] = d.clean.0[j] - 0.1;
        bounds.action_hi.0[j] = d.clean.0[j] + 0.1;
    }
    bounds.action_lo.0[7] = d.clean.0[7] - 0.5;
    bounds.action_hi.0[3] = d.clean.0[3] + 0.3;
    let m = bounds.max_deviation(&d.clean);
    assert!((0.5..0.5001).contains(&m), "{m}");
    bounds.action_hi.0[2] = d.clean.0[2] + 0.7;
    let m = bounds.max_deviation(&d.clean);
    assert!((0.7..0.7001).contains(&m), "{m}");
}

#[test]
fn a_bad_delta_is_an_error() {
    let storage = demo(1);
    let policy = Policy::new(VictimBody::from_flat(&storage).unwrap()).unwrap();
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(1));
    let mut work = Box::new(VictimCertifyWork::new());
    for delta in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let r = certified_radius(&policy, &obs, BudgetUnit::Raw, delta, BoundMethod::Crown, &mut *work, 8);
        assert_eq!(r, Err(CertifyError::BadDelta));
    }
    // A delta below the rounding margin certifies nothing; a huge one everything.
    let r =
        certified_radius(&policy, &obs, BudgetUnit::Raw, 1e-30, BoundMethod::Crown, &mut *work, 8).unwrap();
    assert_eq!((r.eps, r.refuted), (0.0, Some(0.0)));
    let r = certified_radius(&policy, &obs, BudgetUnit::Normalised, 1e30, BoundMethod::Ibp, &mut *work, 8)
        .unwrap();
    assert_eq!(r.refuted, None);
}

/// Bound / reached (PGD-20, 4 random restarts) on the shipped victims at each robot's raw
/// budget, per method, and the mean certified radius for the reached deviation.
#[test]
fn shipped_victims_deviation_report() {
    println!("shipped victims, 24 random near-standing states each: certified deviation bound / PGD-20 (4 restarts) reached");
    println!("{:<28} {:>8} {:>10} {:>8}", "robot, budget", "IBP", "CROWN-IBP", "CROWN");
    for (robot, eps) in ROBOTS {
        let storage = support::shipped_victim(robot);
        for spec in [BudgetSpec::new(eps, BudgetUnit::Raw), BudgetSpec::new(eps / 2.0, BudgetUnit::Raw)] {
            let r = bound_over_reached(&storage, spec, 24, 5);
            let name = format!("{robot}, raw {}", spec.eps);
            println!("{name:<28} {:>8.2} {:>10.2} {:>8.2}", r[0], r[1], r[2]);
            assert!(r[2] <= r[1] && r[1] <= r[0] && r[2] >= 1.0, "{name}: {r:?}");
        }
    }
}
