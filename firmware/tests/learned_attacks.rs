//! The attacks that carry a network of their own (critic, optimal, PA-AD): their budgets,
//! agreement with f64 references written here from each definition, each one raising its
//! own objective over random noise, determinism, and finite output on any input.

use firmware::attack::critic::{CriticAttack, CriticBody};
use firmware::attack::learned::{Head, HeadBody, HeadSampling};
use firmware::attack::optimal::{AdversaryBody, OptimalAttack};
use firmware::attack::paad::{DirectorBody, PaAd};
use firmware::attack::single_step::RandomNoise;
use firmware::attack::{AnyAttack, Attack, AttackContext, AttackError, AttackNets, AttackSpec, Budget};
use firmware::demo::{random_net, random_observation, random_victim};
use firmware::image::ImageKind;
use firmware::mlp::Mlp;
use firmware::obs::{NormObs, Perturbation, NUM_JOINTS, OBS_DIM};
use firmware::pod::F32Pod;
use firmware::policy::{NetBody, Policy, VictimBody};
use firmware::rng::FirmwareRng;

fn boxed<B: F32Pod>(fill: impl FnOnce(&mut B)) -> Vec<f32> {
    let mut flat = vec![0.0f32; B::LEN];
    fill(B::from_flat_mut(&mut flat).unwrap());
    flat
}

fn victim(seed: u64) -> Vec<f32> {
    boxed::<VictimBody>(|b| random_victim(b, &mut FirmwareRng::seed_from_u64(seed)))
}

fn net<const I: usize, const H: usize, const O: usize, const M: usize>(seed: u64, std: f32) -> Vec<f32> {
    boxed::<NetBody<I, H, O, M>>(|b| random_net(b, std, &mut FirmwareRng::seed_from_u64(seed)))
}

/// A random adversary whose weights are scaled by 3 (a random head's outputs are small; this
/// gives tanh a spread of values), with the identity normaliser.
fn adversary(seed: u64) -> Vec<f32> {
    let mut flat = net::<34, 64, 34, 2>(seed, 0.5);
    let body = AdversaryBody::from_flat_mut(&mut flat).unwrap();
    body.net.as_flat_mut().iter_mut().for_each(|v| *v *= 3.0);
    flat
}

struct Nets {
    victim: Vec<f32>,
    critic: Vec<f32>,
    adversary: Vec<f32>,
    director: Vec<f32>,
}

impl Nets {
    fn new(seed: u64) -> Self {
        Self {
            victim: victim(seed),
            critic: net::<34, 128, 1, 1>(seed + 1, 0.0),
            adversary: adversary(seed + 2),
            director: net::<34, 64, 12, 2>(seed + 3, 0.5),
        }
    }
    fn policy(&self) -> Policy<'_> {
        Policy::new(VictimBody::from_flat(&self.victim).unwrap()).unwrap()
    }
    fn critic(&self) -> &CriticBody {
        CriticBody::from_flat(&self.critic).unwrap()
    }
    fn adversary(&self) -> &AdversaryBody {
        AdversaryBody::from_flat(&self.adversary).unwrap()
    }
    fn director(&self) -> &DirectorBody {
        DirectorBody::from_flat(&self.director).unwrap()
    }
    fn attack_nets(&self) -> AttackNets<'_> {
        AttackNets {
            mask: None,
            critic: Some(self.critic()),
            adversary: Some(self.adversary()),
            director: Some(self.director()),
        }
    }
}

fn perturb(spec: AttackSpec, nets: &Nets, s: &NormObs, budget: &Budget, seed: u64) -> Perturbation {
    let policy = nets.policy();
    let mut attack = AnyAttack::with_nets(spec, &nets.attack_nets(), Default::default()).unwrap();
    let ctx = AttackContext { policy: &policy, clean: s, budget };
    attack.perturb(&ctx, &mut FirmwareRng::seed_from_u64(seed))
}

// ---------------------------------------------------------------------------------------
// f64 references: any MLP in f64 (same weights, LeakyReLU 0.01), and each attack written out
// from its definition.

struct Mlp64 {
    layers: Vec<(Vec<f64>, Vec<f64>, usize, usize)>, // (w row-major, b, in, out)
}

impl Mlp64 {
    fn new<const I: usize, const H: usize, const O: usize, const M: usize>(n: &Mlp<I, H, O, M>) -> Self {
        let conv = |w: &[f32]| w.iter().map(|v| *v as f64).collect::<Vec<_>>();
        let mut layers = vec![(conv(n.input.w.as_flattened()), conv(&n.input.b), I, H)];
        for h in &n.hidden {
            layers.push((conv(h.w.as_flattened()), conv(&h.b), H, H));
        }
        layers.push((conv(n.output.w.as_flattened()), conv(&n.output.b), H, O));
        Self { layers }
    }

    fn forward(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let mut hs = vec![x.to_vec()];
        for (k, (w, b, i, o)) in self.layers.iter().enumerate() {
            let h = hs.last().unwrap();
            let mut y: Vec<f64> =
                (0..*o).map(|r| b[r] + (0..*i).map(|c| w[r * i + c] * h[c]).sum::<f64>()).collect();
            if k + 1 < self.layers.len() {
                y.iter_mut().for_each(|v| *v = if *v > 0.0 { *v } else { 0.01 * *v });
            }
            hs.push(y);
        }
        hs
    }

    fn out(&self, x: &[f64]) -> Vec<f64> {
        self.forward(x).pop().unwrap()
    }

    /// `(d out / d x)^T dy`.
    fn vjp(&self, x: &[f64], dy: &[f64]) -> Vec<f64> {
        let hs = self.forward(x);
        let mut d = dy.to_vec();
        for k in (0..self.layers.len()).rev() {
            let (w, _, i, o) = &self.layers[k];
            if k + 1 < self.layers.len() {
                d.iter_mut().zip(&hs[k + 1]).filter(|(_, h)| **h <= 0.0).for_each(|(v, _)| *v *= 0.01);
            }
            d = (0..*i).map(|c| (0..*o).map(|r| w[r * i + c] * d[r]).sum()).collect();
        }
        d
    }
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|x| *x as f64).collect()
}

/// Sign steps of `eps / steps` from 0 along `+- sign(grad(s + delta))`, clipped to the box.
fn sign_steps(
    s: &[f64],
    eps: &[f64],
    steps: u32,
    ascend: f64,
    grad: impl Fn(&[f64]) -> Vec<f64>,
) -> Vec<f64> {
    let mut d = vec![0.0; OBS_DIM];
    for _ in 0..steps {
        let at: Vec<f64> = s.iter().zip(&d).map(|(a, b)| a + b).collect();
        let g = grad(&at);
        for i in 0..OBS_DIM {
            d[i] = (d[i] + ascend * eps[i] / steps as f64 * sign(g[i])).clamp(-eps[i], eps[i]);
        }
    }
    d
}

/// The share of values within 1e-6 of the reference (sign steps amplify f32-vs-f64 rounding
/// only where a gradient component is about 0).
fn agreement(pairs: &[(Perturbation, Vec<f64>)]) -> f64 {
    let (mut agree, mut total) = (0usize, 0usize);
    for (eta, want) in pairs {
        for (a, b) in eta.0.iter().zip(want) {
            total += 1;
            agree += usize::from(((*a as f64) - b).abs() <= 1e-6);
        }
    }
    agree as f64 / total as f64
}

#[test]
fn learned_attacks_agree_with_f64_references() {
    let nets = Nets::new(10);
    let policy = nets.policy();
    let victim = Mlp64::new(&VictimBody::from_flat(&nets.victim).unwrap().net);
    let critic = Mlp64::new(&nets.critic().net);
    let adversary = Mlp64::new(&nets.adversary().net);
    let director = Mlp64::new(&nets.director().net);
    let mut rng = FirmwareRng::seed_from_u64(11);
    let budget = Budget::raw(0.1, &policy);
    let eps = to64(&budget.eps);
    let (mut c, mut o, mut p) = (vec![], vec![], vec![]);
    for k in 0..10 {
        let s = policy.normalise(&random_observation(&mut rng));
        let s64 = to64(&s.0);
        let want_c = sign_steps(&s64, &eps, 10, -1.0, |x| critic.vjp(x, &[1.0]));
        c.push((perturb(AttackSpec::Critic { steps: 10 }, &nets, &s, &budget, k), want_c));
        let u = adversary.out(&s64);
        let want_o = (0..OBS_DIM).map(|i| eps[i] * u[i].tanh()).collect();
        o.push((perturb(AttackSpec::Optimal, &nets, &s, &budget, k), want_o));
        let d = director.out(&s64);
        let want_p = sign_steps(&s64, &eps, 10, 1.0, |x| victim.vjp(x, &d));
        p.push((perturb(AttackSpec::PaAd { steps: 10 }, &nets, &s, &budget, k), want_p));
    }
    for (name, pairs) in [("critic", &c), ("optimal", &o), ("pa-ad", &p)] {
        let share = agreement(pairs);
        assert!(share >= 0.97, "{name}: {:.1}% of values agree", 100.0 * share);
    }
}

#[test]
fn every_learned_attack_respects_its_budget_and_repeats_its_bits() {
    let nets = Nets::new(20);
    let policy = nets.policy();
    let mut rng = FirmwareRng::seed_from_u64(21);
    for budget in [Budget::normalised(0.1), Budget::raw(0.05, &policy)] {
        for k in 0..20 {
            let s = policy.normalise(&random_observation(&mut rng));
            for spec in AttackSpec::LEARNED {
                let eta = perturb(spec, &nets, &s, &budget, k);
                for (v, e) in eta.0.iter().zip(&budget.eps) {
                    assert!(v.abs() <= *e, "{}: {v} over {e}", spec.name());
                }
                let again = perturb(spec, &nets, &s, &budget, k);
                assert_eq!(eta.0.map(f32::to_bits), again.0.map(f32::to_bits), "{}", spec.name());
            }
        }
    }
}

/// Mean over random states of `objective(s, eta)` for the attack and for uniform noise in
/// the same box (statistical: each attack must beat noise on its own objective).
fn versus_noise(
    spec: AttackSpec,
    nets: &Nets,
    seed: u64,
    objective: impl Fn(&NormObs, &Perturbation) -> f64,
) -> (f64, f64) {
    let policy = nets.policy();
    let budget = Budget::normalised(0.1);
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let n = 100;
    let (mut attack, mut noise) = (0.0, 0.0);
    for k in 0..n {
        let s = policy.normalise(&random_observation(&mut rng));
        let ctx = AttackContext { policy: &policy, clean: &s, budget: &budget };
        let eta = perturb(spec, nets, &s, &budget, k);
        let rnd = RandomNoise.perturb(&ctx, &mut FirmwareRng::seed_from_u64(k));
        attack += objective(&s, &eta) / n as f64;
        noise += objective(&s, &rnd) / n as f64;
    }
    (attack, noise)
}

#[test]
fn each_learned_attack_raises_its_own_objective_over_random_noise() {
    for seed in [30, 31, 32] {
        let nets = Nets::new(seed);
        let policy = nets.policy();
        let critic = CriticAttack::new(nets.critic(), 10).unwrap();
        // Critic: lowers V (objective -V).
        let (a, n) = versus_noise(AttackSpec::Critic { steps: 10 }, &nets, seed, |s, eta| {
            -critic.value_and_gradient(&s.perturbed(eta)).0 as f64
        });
        assert!(a > n, "critic, seed {seed}: -V {a} <= noise {n}");
        // PA-AD: moves the action along the director's direction (objective d . mu(s')).
        let head = Head::new(nets.director(), HeadSampling::Mean).unwrap();
        let (a, n) = versus_noise(AttackSpec::PaAd { steps: 10 }, &nets, seed, |s, eta| {
            let d = head.mean(s);
            let mu = policy.act(&s.perturbed(eta), &mut Default::default());
            (0..NUM_JOINTS).map(|j| (d[j] * mu.0[j]) as f64).sum()
        });
        assert!(a > n, "pa-ad, seed {seed}: d.mu {a} <= noise {n}");
        // Optimal: its objective is the victim's return, learned in closed loop (the
        // trainer's test); in the tick it must realise its network's perturbation, which
        // the f64 reference checks.
    }
}

#[test]
fn a_learned_attack_without_its_network_is_refused_in_words() {
    let nets = Nets::new(40);
    let none = AttackNets::default();
    let cases = [
        (AttackSpec::Critic { steps: 10 }, ImageKind::VictimCritic),
        (AttackSpec::Optimal, ImageKind::OptimalAdversary),
        (AttackSpec::PaAd { steps: 10 }, ImageKind::PaAdDirector),
    ];
    for (spec, kind) in cases {
        let err = AnyAttack::with_nets(spec, &none, Default::default()).unwrap_err();
        assert_eq!(err, AttackError::MissingNetwork(kind));
    }
    let mut bad = nets.director.clone();
    bad[5] = f32::NAN;
    let nets_bad =
        AttackNets { director: Some(DirectorBody::from_flat(&bad).unwrap()), ..AttackNets::default() };
    let err = AnyAttack::with_nets(AttackSpec::PaAd { steps: 3 }, &nets_bad, Default::default()).unwrap_err();
    assert!(matches!(err, AttackError::BadNetwork(ImageKind::PaAdDirector, _)), "{err:?}");
    assert!(OptimalAttack::new(&nets.adversary().0, HeadSampling::Sample).is_ok());
    assert!(PaAd::new(nets.director(), 0, HeadSampling::Mean).is_ok(), "0 steps count as 1");
}

#[test]
fn sampled_heads_draw_from_their_gaussian_and_the_mean_draws_nothing() {
    let nets = Nets::new(50);
    let policy = nets.policy();
    let s = policy.normalise(&random_observation(&mut FirmwareRng::seed_from_u64(51)));
    let mut head = Head::new(nets.director(), HeadSampling::Sample).unwrap();
    let mean = head.mean(&s);
    let n = 4000;
    let mut rng = FirmwareRng::seed_from_u64(52);
    let mut sum = [0.0f64; NUM_JOINTS];
    let mut sq = [0.0f64; NUM_JOINTS];
    for _ in 0..n {
        let a = head.act(&s, &mut rng);
        for j in 0..NUM_JOINTS {
            let d = (a[j] - mean[j]) as f64;
            sum[j] += d;
            sq[j] += d * d;
        }
    }
    for j in 0..NUM_JOINTS {
        let (m, v) = (sum[j] / n as f64, sq[j] / n as f64);
        assert!(m.abs() < 0.05, "joint {j}: mean offset {m}");
        assert!((v.sqrt() - 0.5).abs() < 0.05, "joint {j}: std {}", v.sqrt());
    }
    let mut mean_head = Head::new(nets.director(), HeadSampling::Mean).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(53);
    let before = rng.clone();
    assert_eq!(mean_head.act(&s, &mut rng), mean);
    assert_eq!(rng, before, "the mean draws no random numbers");
    let _: &HeadBody<NUM_JOINTS> = mean_head.body();
}

#[test]
fn non_finite_states_give_finite_perturbations_within_the_budget() {
    let nets = Nets::new(60);
    let budget = Budget::normalised(0.1);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30] {
        let mut s = NormObs([0.2; OBS_DIM]);
        s.0[3] = bad;
        for spec in AttackSpec::LEARNED {
            let eta = perturb(spec, &nets, &s, &budget, 1);
            assert!(
                eta.0.iter().all(|v| v.is_finite() && v.abs() <= 0.1),
                "{} on {bad}: {eta:?}",
                spec.name()
            );
        }
    }
}
