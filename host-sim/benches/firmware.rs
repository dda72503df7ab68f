//! Host cost of the firmware's control-tick pieces: the victim forward pass and the forward
//! pass plus input gradient (what every gradient attack repeats per step).
//! Run: `cargo bench -p host-sim --bench firmware`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, Attack, AttackContext, AttackSpec, Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_observation, random_victim};
use firmware::policy::{Policy, VictimBody, VictimTrace};
use firmware::rng::FirmwareRng;
use host_sim::params::Params;

fn victim() -> Params<VictimBody> {
    let mut body = Params::<VictimBody>::zeroed();
    random_victim(body.get_mut(), &mut FirmwareRng::seed_from_u64(1));
    body
}

fn bench(c: &mut Criterion) {
    let body = victim();
    let policy = Policy::new(body.get()).unwrap();
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(2));
    let s = policy.normalise(&obs);
    let mut trace = VictimTrace::default();

    c.bench_function("victim forward (normalised obs -> action)", |b| {
        b.iter(|| policy.act(black_box(&s), &mut trace))
    });
    c.bench_function("victim forward + input gradient", |b| {
        b.iter(|| {
            let a = policy.act(black_box(&s), &mut trace);
            policy.input_gradient(&trace, &a)
        })
    });
    // No stale-target watchdog: the servo bench runs far more ticks than control ticks.
    let config = ControllerConfig { max_target_age: u32::MAX, ..ControllerConfig::paper(80.0) };
    let mut ctl = Controller::new(policy.clone(), config).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(3);
    let budget = Budget::normalised(0.0);
    let mut t = 0u64;
    c.bench_function("control tick (checks, normalise, policy, targets, PD)", |b| {
        b.iter(|| {
            t += 4;
            ctl.step(Tick(t), black_box(&obs), &mut NoAttack, &budget, &mut rng)
        })
    });
    c.bench_function("servo tick (PD on latest targets)", |b| {
        b.iter(|| {
            t += 1;
            ctl.servo_tick(Tick(t), black_box(&obs.joint_state()))
        })
    });
}

/// One control tick of each attack, the victim's forward pass on the perturbed state
/// included; the group's throughput is the attack's gradient-evaluation count.
fn bench_attacks(c: &mut Criterion) {
    let body = victim();
    let policy = Policy::new(body.get()).unwrap();
    let mut mask = Params::<MaskBody>::zeroed();
    let mut rng = FirmwareRng::seed_from_u64(4);
    mask.flat_mut().iter_mut().for_each(|v| *v = 0.2 * rng.uniform_symmetric());
    mask.get_mut().obs_var = [1.0; 34];
    mask.get_mut().out_std = [0.0; 34];
    let s = policy.normalise(&random_observation(&mut rng));
    let budget = Budget::normalised(0.1);
    let mut group = c.benchmark_group("attack tick");
    for spec in AttackSpec::TABLE {
        let mut attack = AnyAttack::new(spec, Some(mask.get()), StarParams::default()).unwrap();
        let name = match spec.steps() {
            Some(n) => format!("{}-{n}", spec.name()),
            None => spec.name().to_string(),
        };
        let mut trace = VictimTrace::default();
        group.bench_function(name, |b| {
            b.iter(|| {
                let ctx = AttackContext { policy: &policy, clean: black_box(&s), budget: &budget };
                let eta = attack.perturb(&ctx, &mut rng);
                policy.act(&s.perturbed(&eta), &mut trace)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench, bench_attacks);
criterion_main!(benches);
