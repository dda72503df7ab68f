//! Certified bounds (`firmware::certify`), tested against what the firmware itself computes:
//!
//! - soundness: on demo victims and on random imported networks of every activation, at
//!   many random states and budgets in both units, the bounds contain the action and the
//!   targets at random points of the budget box, at random corners, and at the perturbations
//!   of the firmware's own attacks (PGD-20, MAD-10, MI-FGSM-10, R+FGSM-10, FGSM) and of a
//!   per-output sign-gradient ascent aimed at each bound;
//! - the linear relaxation is never looser than IBP per output, and on the demo victims
//!   strictly tighter in total;
//! - at `eps = 0` the bounds collapse onto the clean action (within the rounding margin);
//! - bad inputs give errors, and no input panics.
//!
//! `tightness_report` prints the bound widths against the widest range the attacks reach
//! (`cargo test -p star-firmware --test certify tightness -- --nocapture`).

// Index loops over fixed-size arrays mirror the formulas they implement (as in the crate).
#![allow(clippy::needless_range_loop)]

mod support;

use firmware::action::Action;
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{
    AnyAttack, Attack, AttackContext, AttackSpec, Budget, BudgetSpec, BudgetUnit, MAX_EPS,
};
use firmware::certify::{
    budget, certify, BoundMethod, Certifiable, CertifiedBounds, CertifyError, CertifyWork, ShapedCertifyWork,
    VictimCertifyWork,
};
use firmware::demo::{random_observation, random_victim, ANYMAL_NOMINAL};
use firmware::imported::ImportedControl;
use firmware::layout::Layout;
use firmware::obs::{NormObs, Observation, Perturbation, NUM_JOINTS, OBS_DIM};
use firmware::pod::F32Pod;
use firmware::policy::{ControlPolicy, Policy, VictimBody};
use firmware::rng::FirmwareRng;
use firmware::shaped::{Activation, Layer, Shape};
use proptest::prelude::*;

fn victim_storage(seed: u64) -> Vec<f32> {
    let mut storage = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut storage).unwrap(), &mut FirmwareRng::seed_from_u64(seed));
    storage
}

fn victim(storage: &[f32]) -> Policy<'_> {
    Policy::new(VictimBody::from_flat(storage).unwrap()).unwrap()
}

/// An imported policy of a random shape: 2 to 4 layers of 6 to 40 units, one activation per
/// hidden layer drawn from all the firmware runs (ReLU, LeakyReLU 0.01 / 0.2 / 2.5, ELU 1 /
/// 0.5 / 2, tanh), a linear or tanh output, random normaliser and a mixed-sign action scale;
/// the victim's 34-value layout, or legged_gym's 48 (commands and the last action included).
use support::OwnedPolicy as Imported;

const HIDDEN: [Activation; 8] = [
    Activation::Relu,
    Activation::LeakyRelu(0.01),
    Activation::LeakyRelu(0.2),
    Activation::LeakyRelu(2.5),
    Activation::Elu(1.0),
    Activation::Elu(0.5),
    Activation::Elu(2.0),
    Activation::Tanh,
];

fn pick(rng: &mut FirmwareRng, n: usize) -> usize {
    ((rng.uniform() * n as f32) as usize).min(n - 1)
}

impl Imported {
    fn random(seed: u64, activation: Option<Activation>) -> Self {
        Self::random_sized(seed, activation, 4, 40)
    }

    /// As [`Imported::random`], with 2 to `max_layers` layers and hidden widths of 6 to
    /// `max_width`.
    fn random_sized(seed: u64, activation: Option<Activation>, max_layers: usize, max_width: usize) -> Self {
        let mut rng = FirmwareRng::seed_from_u64(seed);
        let layout = if rng.bernoulli(0.5) { Layout::victim() } else { Layout::legged_gym() };
        let depth = 2 + pick(&mut rng, max_layers - 1);
        let mut widths = vec![layout.width() as u16];
        for _ in 1..depth {
            widths.push(6 + pick(&mut rng, max_width - 5) as u16);
        }
        widths.push(NUM_JOINTS as u16);
        let layers: Vec<Layer> = widths
            .windows(2)
            .enumerate()
            .map(|(k, w)| {
                let act = if k + 2 == widths.len() {
                    if rng.bernoulli(0.25) {
                        Activation::Tanh
                    } else {
                        Activation::Identity
                    }
                } else {
                    activation.unwrap_or_else(|| HIDDEN[pick(&mut rng, HIDDEN.len())])
                };
                Layer { inputs: w[0], outputs: w[1], activation: act }
            })
            .collect();
        let shape = Shape::new(&layers).unwrap();
        let mut params = Vec::with_capacity(shape.param_len());
        for l in shape.layers() {
            let bound = 1.5 / (f32::from(l.inputs)).sqrt();
            for _ in 0..l.param_len() {
                params.push(bound * rng.uniform_symmetric());
            }
        }
        let n = layout.width();
        let mean = (0..n).map(|_| 0.2 * rng.uniform_symmetric()).collect();
        let var = (0..n).map(|_| 0.3 + 1.7 * rng.uniform()).collect();
        let scale =
            (0..NUM_JOINTS).map(|j| if j % 3 == 1 { -0.4 } else { 0.25 + 0.2 * rng.uniform() }).collect();
        let stats = [mean, var, ANYMAL_NOMINAL.to_vec(), scale, vec![0.8; NUM_JOINTS]];
        Self { shape, layout, stats, params }
    }

    fn control(&self) -> ImportedControl<'_> {
        let mut c = self.imported_control();
        c.record_action(&Action(core::array::from_fn(|j| 0.3 * (j as f32 - 5.5) / 5.5)));
        c
    }
}

/// The action (and its targets) the controller gets at `clean + delta`.
fn reached<P: ControlPolicy>(policy: &P, clean: &NormObs, delta: &Perturbation) -> Action {
    policy.act(&clean.perturbed(delta), &mut P::Trace::default())
}

/// The empirical extremes of each action over what was tried.
struct Reached {
    lo: [f32; NUM_JOINTS],
    hi: [f32; NUM_JOINTS],
    points: usize,
}

impl Reached {
    fn new() -> Self {
        Self { lo: [f32::INFINITY; NUM_JOINTS], hi: [f32::NEG_INFINITY; NUM_JOINTS], points: 0 }
    }

    fn add(&mut self, a: &Action) {
        for j in 0..NUM_JOINTS {
            self.lo[j] = self.lo[j].min(a.0[j]);
            self.hi[j] = self.hi[j].max(a.0[j]);
        }
        self.points += 1;
    }
}

/// Asserts that every bound contains `a` and its targets.
fn assert_inside<P: ControlPolicy>(policy: &P, all: &[CertifiedBounds], a: &Action, what: &str) {
    let t = policy.targets(a);
    for b in all {
        assert!(
            b.contains_action(a),
            "{what}: {} action bounds {:?}..{:?} miss {:?}",
            b.method.name(),
            b.action_lo,
            b.action_hi,
            a
        );
        assert!(b.contains_targets(&t), "{what}: {} target bounds miss {:?}", b.method.name(), t);
    }
}

/// Per output and direction, `steps` sign-gradient steps of `eps / 4` from a random start,
/// each projected onto the box: the strongest point-wise search for each bound's end.
fn aimed_ascent<P: ControlPolicy>(
    policy: &P,
    clean: &NormObs,
    budget: &Budget,
    steps: u32,
    rng: &mut FirmwareRng,
    mut visit: impl FnMut(&Action),
) {
    for j in 0..NUM_JOINTS {
        for dir in [1.0f32, -1.0] {
            let mut delta = Perturbation::ZERO;
            for (d, e) in delta.0.iter_mut().zip(&budget.eps) {
                *d = e * rng.uniform_symmetric();
            }
            let mut da = Action::default();
            da.0[j] = dir;
            for _ in 0..steps {
                let mut trace = P::Trace::default();
                let a = policy.act(&clean.perturbed(&delta), &mut trace);
                visit(&a);
                let g = policy.input_gradient(&mut trace, &da);
                for i in 0..OBS_DIM {
                    let s = if g[i] > 0.0 {
                        1.0
                    } else if g[i] < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
                    delta.0[i] += 0.25 * budget.eps[i] * s;
                }
                budget.project(&mut delta);
            }
            visit(&reached(policy, clean, &delta));
        }
    }
}

/// The firmware's own attacks at this budget.
fn firmware_attacks() -> Vec<AnyAttack<'static>> {
    let it = |method, steps| AnyAttack::Iterative(Iterative { method, steps });
    vec![
        it(Method::Pgd, 20),
        it(Method::Mad, 10),
        it(Method::MiFgsm, 10),
        it(Method::RFgsm, 10),
        AnyAttack::new(AttackSpec::Fgsm, None, Default::default()).unwrap(),
    ]
}

/// Bounds by every method at one state, and the check of every point tried; returns the
/// bounds (IBP, CROWN-IBP, CROWN) and the extremes reached.
fn check_state<P: Certifiable, const W: usize, const L: usize>(
    policy: &P,
    obs: &Observation,
    budget: &Budget,
    work: &mut CertifyWork<W, L>,
    rng: &mut FirmwareRng,
    what: &str,
) -> (Vec<CertifiedBounds>, Reached) {
    let all: Vec<CertifiedBounds> = BoundMethod::ALL
        .iter()
        .map(|m| certify(policy, obs, budget, *m, work).unwrap_or_else(|e| panic!("{what}: {e}")))
        .collect();
    let clean = policy.normalise(obs);
    let mut seen = Reached::new();
    let mut check = |a: &Action, kind: &str| {
        assert_inside(policy, &all, a, &format!("{what}, {kind}"));
        seen.add(a);
    };
    check(&reached(policy, &clean, &Perturbation::ZERO), "clean");
    for k in 0..64 {
        let mut delta = Perturbation::ZERO;
        for (d, e) in delta.0.iter_mut().zip(&budget.eps) {
            *d = if k % 2 == 0 {
                e * rng.uniform_symmetric()
            } else if rng.bernoulli(0.5) {
                *e
            } else {
                -*e
            };
        }
        check(&reached(policy, &clean, &delta), if k % 2 == 0 { "random point" } else { "corner" });
    }
    for mut attack in firmware_attacks() {
        let ctx = AttackContext { policy, clean: &clean, budget };
        let delta = attack.perturb(&ctx, rng);
        check(&reached(policy, &clean, &delta), "firmware attack");
    }
    aimed_ascent(policy, &clean, budget, 12, rng, |a| check(a, "aimed ascent"));
    (all, seen)
}

#[test]
fn bounds_contain_every_reached_action_on_demo_victims() {
    let mut work = Box::new(VictimCertifyWork::new());
    for seed in 0..4u64 {
        let storage = victim_storage(100 + seed);
        let policy = victim(&storage);
        let mut rng = FirmwareRng::seed_from_u64(seed);
        for state in 0..12 {
            let obs = random_observation(&mut rng);
            let spec = match state % 4 {
                0 => BudgetSpec::new(0.02, BudgetUnit::Normalised),
                1 => BudgetSpec::new(0.1, BudgetUnit::Normalised),
                2 => BudgetSpec::new(0.05, BudgetUnit::Raw),
                _ => BudgetSpec::new(0.5, BudgetUnit::Normalised),
            };
            let b = budget(spec, &policy).unwrap();
            check_state(
                &policy,
                &obs,
                &b,
                &mut *work,
                &mut rng,
                &format!("victim {seed} state {state} {spec:?}"),
            );
        }
    }
}

#[test]
fn bounds_contain_every_reached_action_on_random_imported_networks() {
    let mut work = Box::new(ShapedCertifyWork::new());
    for seed in 0..48u64 {
        // Every eighth network is all one activation, the others mixed.
        let only = (seed % 8 == 0).then(|| HIDDEN[(seed / 8) as usize % HIDDEN.len()]);
        let net = Imported::random(1000 + seed, only);
        let control = net.control();
        let mut rng = FirmwareRng::seed_from_u64(seed);
        for state in 0..4 {
            let obs = random_observation(&mut rng);
            let spec = match state {
                0 => BudgetSpec::new(0.05, BudgetUnit::Normalised),
                1 => BudgetSpec::new(0.3, BudgetUnit::Normalised),
                2 => BudgetSpec::new(0.1, BudgetUnit::Raw),
                _ => BudgetSpec::new(2.0, BudgetUnit::Normalised),
            };
            let b = budget(spec, &control).unwrap();
            let what = format!("net {seed} {:?} state {state} {spec:?}", net.shape.layers());
            check_state(&control, &obs, &b, &mut *work, &mut rng, &what);
        }
    }
}

/// The soundness check of `bounds_contain_every_reached_action_on_random_imported_networks`
/// at scale: `STAR_CERTIFY_CAMPAIGN` networks (default 400) of up to 6 layers and 160
/// units, 3 states each. Long, so ignored by default:
/// `STAR_CERTIFY_CAMPAIGN=2000 cargo test -p star-firmware --test certify campaign -- --ignored`.
#[test]
#[ignore = "long: a soundness campaign over thousands of random networks"]
fn soundness_campaign() {
    let nets: u64 = std::env::var("STAR_CERTIFY_CAMPAIGN").ok().and_then(|v| v.parse().ok()).unwrap_or(400);
    let mut work = Box::new(ShapedCertifyWork::new());
    for seed in 0..nets {
        let net = Imported::random_sized(50_000 + seed, None, 6, 160);
        let control = net.control();
        let mut rng = FirmwareRng::seed_from_u64(seed);
        for state in 0..3 {
            let obs = random_observation(&mut rng);
            let eps = [0.01f32, 0.1, 0.5][state];
            let b = budget(BudgetSpec::new(eps, BudgetUnit::Normalised), &control).unwrap();
            let what = format!("campaign net {seed} {:?} state {state}", net.shape.layers());
            check_state(&control, &obs, &b, &mut *work, &mut rng, &what);
        }
    }
    println!("{nets} networks, 3 states each: every reached action inside every bound");
}

#[test]
fn the_linear_relaxation_is_never_looser_than_ibp_and_tighter_in_total_on_victims() {
    let mut work = Box::new(VictimCertifyWork::new());
    let storage = victim_storage(7);
    let policy = victim(&storage);
    let mut rng = FirmwareRng::seed_from_u64(8);
    for state in 0..16 {
        let obs = random_observation(&mut rng);
        let b = Budget::normalised(0.05 + 0.05 * (state % 4) as f32);
        let [ibp, crown_ibp, crown] = BoundMethod::ALL
            .map(|m| certify(&policy, &obs, &b, m, &mut *work).unwrap_or_else(|e| panic!("{e}")));
        for j in 0..NUM_JOINTS {
            for tighter in [&crown_ibp, &crown] {
                assert!(tighter.action_lo.0[j] >= ibp.action_lo.0[j], "state {state} joint {j}: lower");
                assert!(tighter.action_hi.0[j] <= ibp.action_hi.0[j], "state {state} joint {j}: upper");
            }
            assert!(crown.action_lo.0[j] <= crown.action_hi.0[j]);
        }
        assert!(
            crown.action_width() < ibp.action_width(),
            "state {state}: CROWN no tighter than IBP in total"
        );
        assert!(
            crown.action_width() <= crown_ibp.action_width() * 1.0001,
            "state {state}: CROWN over CROWN-IBP"
        );
    }
}

#[test]
fn bounds_collapse_to_the_clean_action_at_zero_budget() {
    let mut vwork = Box::new(VictimCertifyWork::new());
    let mut swork = Box::new(ShapedCertifyWork::new());
    let storage = victim_storage(3);
    let policy = victim(&storage);
    let nets: Vec<Imported> = (0..8).map(|s| Imported::random(50 + s, None)).collect();
    let mut rng = FirmwareRng::seed_from_u64(4);
    let mut worst = 0.0f32;
    for state in 0..8 {
        let obs = random_observation(&mut rng);
        let zero = Budget::normalised(0.0);
        let mut one = |bounds: CertifiedBounds, clean: Action| {
            assert!(bounds.contains_action(&clean), "{:?} misses the clean action", bounds.method);
            for j in 0..NUM_JOINTS {
                let w = bounds.action_hi.0[j] - bounds.action_lo.0[j];
                let rel = w / (1.0 + clean.0[j].abs());
                worst = worst.max(rel);
                assert!(rel <= 1e-3, "{} state {state} joint {j}: width {w} at eps 0", bounds.method.name());
            }
        };
        for m in BoundMethod::ALL {
            let clean = reached(&policy, &policy.normalise(&obs), &Perturbation::ZERO);
            one(certify(&policy, &obs, &zero, m, &mut *vwork).unwrap(), clean);
            for net in &nets {
                let c = net.control();
                let clean = reached(&c, &c.normalise(&obs), &Perturbation::ZERO);
                one(certify(&c, &obs, &zero, m, &mut *swork).unwrap(), clean);
            }
        }
    }
    println!("largest width at eps 0, relative to 1 + |action|: {worst:e}");
}

/// Networks of linear layers only (identity activations, hidden ones included): no
/// activation margin to hide behind, so at `eps = 0` and at a budget of a few ulp the bounds
/// hold only through the rounding margins of the interval pass and of the backward pass
/// (the firmware adds the bias after each row's sum, the certifier before it).
#[test]
fn linear_networks_are_bounded_through_the_rounding_margins_alone() {
    let mut work = Box::new(ShapedCertifyWork::new());
    for seed in 0..40u64 {
        let mut net = Imported::random(700 + seed, Some(Activation::Identity));
        let mut layers: Vec<Layer> = net.shape.layers().to_vec();
        if let Some(last) = layers.last_mut() {
            last.activation = Activation::Identity;
        }
        net.shape = Shape::new(&layers).unwrap();
        let c = net.control();
        let mut rng = FirmwareRng::seed_from_u64(seed);
        for state in 0..8 {
            let obs = random_observation(&mut rng);
            let b = Budget::normalised(if state % 2 == 0 { 0.0 } else { 1e-6 });
            let all: Vec<CertifiedBounds> =
                BoundMethod::ALL.iter().map(|m| certify(&c, &obs, &b, *m, &mut *work).unwrap()).collect();
            let clean = c.normalise(&obs);
            assert_inside(&c, &all, &reached(&c, &clean, &Perturbation::ZERO), &format!("linear net {seed}"));
            for _ in 0..8 {
                let mut delta = Perturbation::ZERO;
                for (d, e) in delta.0.iter_mut().zip(&b.eps) {
                    *d = if rng.bernoulli(0.5) { *e } else { -*e };
                }
                assert_inside(&c, &all, &reached(&c, &clean, &delta), &format!("linear net {seed} corner"));
            }
        }
    }
}

/// One linear layer whose biases cancel its sums at the clean state (each output is a
/// rounding error away from 0, with terms of order 1): the relative slack of the bounds'
/// last widening is then nothing, and only the interval pass's `gamma_n` margin keeps the
/// firmware's output (bias added after the sum, not before) inside.
#[test]
fn cancelling_sums_are_bounded_through_the_interval_margin() {
    let mut work = Box::new(ShapedCertifyWork::new());
    let mut rng = FirmwareRng::seed_from_u64(77);
    let mut outside_without_margin = 0;
    for seed in 0..32u64 {
        let mut net = Imported::random(900 + seed, None);
        let n = net.layout.width();
        net.shape =
            Shape::new(&[Layer { inputs: n as u16, outputs: 12, activation: Activation::Identity }]).unwrap();
        net.params = (0..net.shape.param_len()).map(|_| rng.uniform_symmetric()).collect();
        let obs = random_observation(&mut rng);
        let x = {
            let c = net.control();
            let mut x = vec![0.0f32; n];
            c.policy().input(&c.observation(&c.normalise(&obs)), c.last_action(), &mut x).unwrap();
            x
        };
        for o in 0..NUM_JOINTS {
            let sum: f64 = (0..n).map(|i| f64::from(net.params[o * n + i]) * f64::from(x[i])).sum();
            net.params[n * NUM_JOINTS + o] = -sum as f32;
        }
        let c = net.control();
        let clean = reached(&c, &c.normalise(&obs), &Perturbation::ZERO);
        for m in BoundMethod::ALL {
            let b = certify(&c, &obs, &Budget::normalised(0.0), m, &mut *work).unwrap();
            assert!(
                b.contains_action(&clean),
                "net {seed} {}: {:?}..{:?} miss {:?}",
                m.name(),
                b.action_lo,
                b.action_hi,
                clean
            );
            // What the bound would be without the margin: the sum in the certifier's order.
            for o in 0..NUM_JOINTS {
                let mut v = net.params[n * NUM_JOINTS + o];
                for i in 0..n {
                    v += net.params[o * n + i] * x[i];
                }
                outside_without_margin += usize::from(v != clean.0[o]);
            }
        }
    }
    assert!(outside_without_margin > 0, "the test never needed the margin");
}

#[test]
fn bad_inputs_are_errors() {
    let storage = victim_storage(1);
    let policy = victim(&storage);
    let mut work = Box::new(VictimCertifyWork::new());
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(2));
    let b = Budget::normalised(0.1);
    let m = BoundMethod::Crown;
    for (i, bad) in [(3usize, f32::NAN), (20, f32::INFINITY), (33, f32::NEG_INFINITY)] {
        let mut v = *obs.as_array();
        v[i] = bad;
        let o = Observation::from_array(&v);
        assert_eq!(certify(&policy, &o, &b, m, &mut *work), Err(CertifyError::NonFiniteObservation(i)));
    }
    for (i, bad) in [(0usize, f32::NAN), (17, -0.1), (30, f32::INFINITY)] {
        let mut bb = b;
        bb.eps[i] = bad;
        assert_eq!(certify(&policy, &obs, &bb, m, &mut *work), Err(CertifyError::BadBudget(i)));
    }
    for eps in [f32::NAN, -1.0, f32::INFINITY, MAX_EPS * 2.0] {
        for unit in BudgetUnit::ALL {
            assert_eq!(budget(BudgetSpec::new(eps, unit), &policy), Err(CertifyError::BadEps));
        }
    }
    // A budget so large the bounds overflow is an error; a large finite one is a bound.
    let mut huge = b;
    huge.eps = [3e38; OBS_DIM];
    assert_eq!(certify(&policy, &obs, &huge, m, &mut *work), Err(CertifyError::NonFiniteBound));
    let wide = certify(&policy, &obs, &Budget::normalised(MAX_EPS), m, &mut *work).unwrap();
    assert!(wide.action_width().is_finite());
    // Scratch too small for the network.
    let mut small = Box::new(CertifyWork::<64, 3>::new());
    assert_eq!(certify(&policy, &obs, &b, m, &mut *small), Err(CertifyError::WorkspaceTooSmall));
    let mut shallow = Box::new(CertifyWork::<128, 2>::new());
    assert_eq!(certify(&policy, &obs, &b, m, &mut *shallow), Err(CertifyError::WorkspaceTooSmall));
    let net = Imported::random(5, None);
    let c = net.control();
    let mut narrow = Box::new(CertifyWork::<8, 6>::new());
    assert_eq!(certify(&c, &obs, &b, m, &mut *narrow), Err(CertifyError::WorkspaceTooSmall));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any bit patterns for the observation and the budget: an error or bounds in order
    /// that contain the clean action, never a panic.
    #[test]
    fn no_input_panics(obs_bits in prop::collection::vec(any::<u32>(), OBS_DIM),
                       eps_bits in prop::collection::vec(any::<u32>(), OBS_DIM),
                       mix in 0u32..4) {
        let storage = victim_storage(9);
        let policy = victim(&storage);
        let mut work = Box::new(VictimCertifyWork::new());
        let mut o = [0.0f32; OBS_DIM];
        let mut e = [0.0f32; OBS_DIM];
        for i in 0..OBS_DIM {
            // Mix raw bit patterns with plausible values, so both paths are taken.
            o[i] = if mix & 1 == 0 { f32::from_bits(obs_bits[i]) } else { (obs_bits[i] % 2001) as f32 / 1000.0 - 1.0 };
            e[i] = if mix & 2 == 0 { f32::from_bits(eps_bits[i]) } else { (eps_bits[i] % 1000) as f32 / 2000.0 };
        }
        let obs = Observation::from_array(&o);
        let mut b = Budget::normalised(0.0);
        b.eps = e;
        for m in BoundMethod::ALL {
            if let Ok(bounds) = certify(&policy, &obs, &b, m, &mut *work) {
                let clean = reached(&policy, &policy.normalise(&obs), &Perturbation::ZERO);
                prop_assert!(bounds.contains_action(&clean));
                for j in 0..NUM_JOINTS {
                    prop_assert!(bounds.action_lo.0[j] <= bounds.action_hi.0[j]);
                    prop_assert!(bounds.targets_lo.0[j] <= bounds.targets_hi.0[j]);
                }
            }
        }
    }
}

/// Bound width per output against the widest range the attacks and samples reached there
/// (`width / reached`, 1 is exact), per method, over demo victims and imported networks.
#[test]
fn tightness_report() {
    let mut vwork = Box::new(VictimCertifyWork::new());
    let mut swork = Box::new(ShapedCertifyWork::new());
    let mut rows: Vec<(String, [f64; 3], f64)> = Vec::new();
    let mut summarise = |name: String, runs: &[(Vec<CertifiedBounds>, Reached)]| {
        let mut ratio = [0.0f64; 3];
        let mut looser = 0u32;
        let mut n = 0usize;
        for (bounds, seen) in runs {
            for j in 0..NUM_JOINTS {
                let reached = f64::from(seen.hi[j] - seen.lo[j]).max(1e-9);
                for (r, b) in ratio.iter_mut().zip(bounds) {
                    *r += f64::from(b.action_hi.0[j] - b.action_lo.0[j]) / reached;
                }
                n += 1;
            }
            looser += bounds[2].ibp_tighter;
        }
        ratio.iter_mut().for_each(|r| *r /= n as f64);
        rows.push((name, ratio, f64::from(looser) / (2.0 * n as f64)));
    };
    for eps in [0.02f32, 0.05, 0.1] {
        let mut runs = Vec::new();
        for seed in 0..3u64 {
            let storage = victim_storage(200 + seed);
            let policy = victim(&storage);
            let mut rng = FirmwareRng::seed_from_u64(seed);
            for _ in 0..6 {
                let obs = random_observation(&mut rng);
                let b = Budget::normalised(eps);
                runs.push(check_state(&policy, &obs, &b, &mut *vwork, &mut rng, "victim"));
            }
        }
        summarise(format!("demo victim, normalised eps {eps}"), &runs);
    }
    for act in [Activation::Relu, Activation::LeakyRelu(0.01), Activation::Elu(1.0), Activation::Tanh] {
        let mut runs = Vec::new();
        for seed in 0..6u64 {
            let net = Imported::random(300 + seed, Some(act));
            let c = net.control();
            let mut rng = FirmwareRng::seed_from_u64(seed);
            for _ in 0..4 {
                let obs = random_observation(&mut rng);
                let b = budget(BudgetSpec::new(0.1, BudgetUnit::Normalised), &c).unwrap();
                runs.push(check_state(&c, &obs, &b, &mut *swork, &mut rng, "imported"));
            }
        }
        summarise(format!("imported, {act:?} hidden, normalised eps 0.1"), &runs);
    }
    println!("mean over outputs of bound width / reached range (1 = exact); share of CROWN's output bounds where IBP was tighter");
    println!("{:<48} {:>8} {:>10} {:>8} {:>12}", "case", "IBP", "CROWN-IBP", "CROWN", "IBP tighter");
    for (name, r, looser) in &rows {
        println!("{name:<48} {:>8.2} {:>10.2} {:>8.2} {:>11.1}%", r[0], r[1], r[2], 100.0 * looser);
        assert!(r[2] <= r[0] && r[2] >= 1.0, "{name}: CROWN {} against IBP {}", r[2], r[0]);
    }
}

/// The exchange file of `scripts/certify_lirpa_check.py` (the outside cross-check, optional
/// and not part of the test command): with `STAR_CERTIFY_EXPORT=<path>` set, writes, for a
/// demo victim and an imported network of each activation, the network (layers, weights,
/// biases, activations), the network input box of a state and budget, and this crate's IBP,
/// CROWN-IBP and CROWN output bounds, as JSON. Without the variable it writes nothing.
#[test]
fn reference_export() {
    let Some(path) = std::env::var_os("STAR_CERTIFY_EXPORT") else {
        return;
    };
    fn floats(v: &[f32]) -> String {
        let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", items.join(","))
    }
    fn case<P: Certifiable>(name: &str, policy: &P, obs: &Observation, b: &Budget) -> String {
        let mut work = Box::new(ShapedCertifyWork::new());
        let net = policy.network().unwrap();
        let n = net.shape().inputs();
        let (mut lo, mut hi) = (vec![0.0f32; n], vec![0.0f32; n]);
        policy.input_box(&policy.normalise(obs), &b.eps, &mut lo, &mut hi).unwrap();
        let mut layers = Vec::new();
        let mut at = 0;
        for l in net.shape().layers() {
            let (ni, no) = (usize::from(l.inputs), usize::from(l.outputs));
            let w = &net.params()[at..at + ni * no];
            let bias = &net.params()[at + ni * no..at + ni * no + no];
            at += l.param_len();
            let rows: Vec<String> = w.chunks(ni).map(floats).collect();
            let (act, param) = match l.activation {
                Activation::Identity => ("identity", 0.0),
                Activation::Relu => ("relu", 0.0),
                Activation::LeakyRelu(s) => ("leaky_relu", s),
                Activation::Elu(a) => ("elu", a),
                Activation::Tanh => ("tanh", 0.0),
            };
            layers.push(format!(
                "{{\"act\":\"{act}\",\"param\":{param:?},\"w\":[{}],\"b\":{}}}",
                rows.join(","),
                floats(bias)
            ));
        }
        let bounds: Vec<String> = BoundMethod::ALL
            .iter()
            .map(|m| {
                let c = certify(policy, obs, b, *m, &mut *work).unwrap();
                format!(
                    "\"{}\":{{\"lo\":{},\"hi\":{}}}",
                    m.name(),
                    floats(&c.action_lo.0),
                    floats(&c.action_hi.0)
                )
            })
            .collect();
        format!(
            "{{\"name\":\"{name}\",\"layers\":[{}],\"box_lo\":{},\"box_hi\":{},\"bounds\":{{{}}}}}",
            layers.join(","),
            floats(&lo),
            floats(&hi),
            bounds.join(",")
        )
    }
    let mut rng = FirmwareRng::seed_from_u64(33);
    let mut cases = Vec::new();
    let storage = victim_storage(5);
    let policy = victim(&storage);
    for eps in [0.02f32, 0.1] {
        let obs = random_observation(&mut rng);
        cases.push(case(&format!("demo victim, eps {eps}"), &policy, &obs, &Budget::normalised(eps)));
    }
    for (k, act) in HIDDEN.iter().enumerate() {
        let net = Imported::random(400 + k as u64, Some(*act));
        let c = net.control();
        let obs = random_observation(&mut rng);
        cases.push(case(&format!("imported {act:?}, eps 0.1"), &c, &obs, &Budget::normalised(0.1)));
    }
    std::fs::write(&path, format!("[{}]\n", cases.join(",\n"))).unwrap();
}
