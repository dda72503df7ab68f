//! An imported policy in the controller (`firmware::imported::ImportedControl`): every
//! attack of the tables runs on it within its budget with finite, limited torques; its
//! gradient in normalised sensor units matches finite differences; it reads its own last
//! action, which `reset` forgets; and a seeded run repeats bit for bit.

use firmware::action::Action;
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, AttackSpec, Budget};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_mask, random_observation, ANYMAL_NOMINAL};
use firmware::digest::Digest;
use firmware::layout::Layout;
use firmware::obs::NormObs;
use firmware::pod::F32Pod;
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;
use firmware::shaped::{Activation, Layer, Shape, Workspace};

mod support;
/// A legged_gym-style policy: 48 inputs (velocities, up axis, a command, relative joint
/// angles, joint velocities, last action) -> 32 -> 32 -> 12, ELU and tanh.
use support::OwnedPolicy as Owned;

impl Owned {
    fn new(seed: u64) -> Self {
        let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
        let shape = Shape::new(&[
            l(48, 32, Activation::Elu(1.0)),
            l(32, 32, Activation::Tanh),
            l(32, 12, Activation::Identity),
        ])
        .unwrap();
        let layout = Layout::legged_gym();
        let mut rng = FirmwareRng::seed_from_u64(seed);
        let params = (0..shape.param_len()).map(|_| 0.3 * rng.uniform_symmetric()).collect();
        let stats = [vec![0.0; 48], vec![1.0; 48], ANYMAL_NOMINAL.to_vec(), vec![0.5; 12], vec![0.8; 12]];
        Self { shape, layout, stats, params }
    }
}

fn mask() -> Vec<f32> {
    let mut flat = vec![0.0f32; MaskBody::LEN];
    random_mask(MaskBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(9));
    flat
}

#[test]
fn every_attack_runs_on_an_imported_policy_within_its_budget() {
    let owned = Owned::new(3);
    let mask_flat = mask();
    let mask = MaskBody::from_flat(&mask_flat).unwrap();
    let control = owned.imported_control();
    let budget = Budget::raw(0.2, &control);
    assert_eq!(budget.eps[16], 0.2 / 0.5, "lin_vel: 0.5 m/s per normalised unit");
    for spec in AttackSpec::TABLE.into_iter().chain(AttackSpec::BEYOND) {
        let mut attack = AnyAttack::new(spec, Some(mask), StarParams::default()).unwrap();
        let mut c = Controller::new(owned.imported_control(), ControllerConfig::paper(80.0)).unwrap();
        let mut rng = FirmwareRng::seed_from_u64(4);
        let mut moved = false;
        for t in 0..40u64 {
            let obs = random_observation(&mut rng);
            let out = c.step(Tick(t), &obs, &mut attack, &budget, &mut rng);
            assert!(
                out.torques.0.iter().all(|v| v.is_finite() && v.abs() <= 80.0),
                "{}: torques",
                spec.name()
            );
            if let Some(ctl) = out.control {
                for (j, (e, b)) in ctl.perturbation.0.iter().zip(&budget.eps).enumerate() {
                    assert!(e.abs() <= *b * (1.0 + 1e-6), "{}: dim {j}: |{e}| over {b}", spec.name());
                }
                assert!(ctl.action.0.iter().all(|a| a.is_finite()));
                moved |= ctl.perturbation.linf() > 0.0;
            }
        }
        assert_eq!(moved, spec != AttackSpec::None, "{}: perturbed or not", spec.name());
        assert_eq!(c.status().control_ticks, 10, "{}: never in safe mode", spec.name());
    }
}

#[test]
fn gradient_in_normalised_sensor_units_matches_finite_differences() {
    let owned = Owned::new(5);
    let control = owned.imported_control();
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(6));
    let s = control.normalise(&obs);
    let da = Action(core::array::from_fn(|i| (i as f32 - 5.5) / 6.0));
    let mut work = Workspace::new();
    control.act(&s, &mut work);
    let g = control.input_gradient(&mut work, &da);
    let objective = |x: &NormObs| -> f64 {
        let a = control.act(x, &mut Workspace::new());
        a.0.iter().zip(&da.0).map(|(v, d)| f64::from(*v) * f64::from(*d)).sum()
    };
    for (j, gj) in g.iter().enumerate() {
        let h = 1e-2f32;
        let (mut up, mut down) = (s, s);
        up.0[j] += h;
        down.0[j] -= h;
        let fd = (objective(&up) - objective(&down)) / (2.0 * f64::from(h));
        let tol = 2e-3 + 2e-2 * fd.abs();
        assert!((f64::from(*gj) - fd).abs() <= tol, "d/ds[{j}]: {gj} against {fd}");
    }
    assert_eq!(g[0], 0.0, "the layout reads no height");
}

#[test]
fn the_last_action_is_an_input_and_reset_forgets_it() {
    let owned = Owned::new(7);
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(8));
    let mut control = owned.imported_control();
    let s = control.normalise(&obs);
    let first = control.act(&s, &mut Workspace::new());
    control.record_action(&Action([0.9; 12]));
    assert_ne!(control.act(&s, &mut Workspace::new()), first, "the last action changes the output");
    control.reset();
    assert_eq!(control.act(&s, &mut Workspace::new()), first);
}

fn digest_of_run(seed: u64) -> u64 {
    let owned = Owned::new(3);
    let mask_flat = mask();
    let mask = MaskBody::from_flat(&mask_flat).unwrap();
    let control = owned.imported_control();
    let budget = Budget::normalised(0.1);
    let spec = AttackSpec::parse("star", 1).unwrap();
    let mut attack = AnyAttack::new(spec, Some(mask), StarParams::default()).unwrap();
    let mut c = Controller::new(control, ControllerConfig::paper(80.0)).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut d = Digest::new();
    for t in 0..80u64 {
        let obs = random_observation(&mut rng);
        let out = c.step(Tick(t), &obs, &mut attack, &budget, &mut rng);
        d.f32s(&out.torques.0);
    }
    d.value()
}

#[test]
fn same_seed_same_bits() {
    assert_eq!(digest_of_run(1), digest_of_run(1));
    assert_ne!(digest_of_run(1), digest_of_run(2));
}
