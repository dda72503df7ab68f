//! The mask trainer's tests: the loss gradient through the mask network and the value
//! function against finite differences; updates on a fixed synthetic advantage raise the
//! log-probability of positively-advantaged masks and lower it for negative ones (fails if
//! the gradient sign is wrong); the entropy term alone makes masks more decisive; real
//! rollouts: resume equals uninterrupted and 1 vs 2 threads give the same bits.

use firmware::attack::star::Star;
use firmware::obs::{NormObs, OBS_DIM};
use firmware::rng::FirmwareRng;

use super::bernoulli::{entropy, log_prob};
use super::checkpoint::{decode, encode};
use super::config::StarConfig;
use super::model::{AdvModel, MASK_LEN};
use super::rollout::{Setup, StarRollout};
use super::trainer::{run_iteration, victim_digest, StarTrainState};
use super::update::{chunk_grad, update};
use crate::onpolicy::PpoHyper;
use crate::onpolicy::Targets;
use crate::ppo::adam::Adam;
use plant::robot_config::RobotConfig;

/// Log-probs and entropy of every sample's mask under `m`.
fn dist(cfg: &StarConfig, m: &AdvModel, ro: &StarRollout) -> Vec<(f32, f32)> {
    let body = m.mask_body();
    let star = Star::new(body.get(), cfg.star_params()).unwrap();
    let mut tr = Default::default();
    ro.states
        .iter()
        .zip(&ro.actions)
        .map(|(s, mask)| {
            let (z, p) = star.mask_probs(&NormObs(*s), &mut tr);
            (log_prob(&z, *mask, cfg.temperature), entropy(&z, &p, cfg.temperature))
        })
        .collect()
}

/// A synthetic rollout: random states, masks drawn from the current network, a few
/// inactive (prior) samples, random advantages and returns.
fn synthetic(cfg: &StarConfig, m: &AdvModel, n: usize, seed: u64) -> (StarRollout, Vec<f32>, Vec<f32>) {
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut ro = StarRollout::empty(2);
    for i in 0..n {
        ro.states.push(core::array::from_fn(|_| rng.gaussian()));
        ro.actions.push((0..OBS_DIM).fold(0u64, |acc, k| acc | (u64::from(rng.bernoulli(0.5)) << k)));
        ro.active.push(i % 5 != 0);
        ro.values.push(rng.gaussian());
    }
    ro.log_probs = dist(cfg, m, &ro).iter().map(|d| d.0 + 0.1 * rng.gaussian()).collect();
    let adv = (0..n).map(|_| rng.gaussian()).collect();
    let ret = (0..n).map(|_| 2.0 * rng.gaussian()).collect();
    (ro, adv, ret)
}

/// The minibatch loss of the module docs, in f64 from f32 forward passes.
fn loss(cfg: &StarConfig, m: &AdvModel, ro: &StarRollout, adv: &[f32], ret: &[f32]) -> f64 {
    let d = dist(cfg, m, ro);
    let c = cfg.ppo.clip as f64;
    let mut total = 0.0f64;
    for i in 0..ro.states.len() {
        if ro.active[i] {
            let r = (d[i].0 as f64 - ro.log_probs[i] as f64).exp();
            let a = adv[i] as f64;
            total += (-a * r).max(-a * r.clamp(1.0 - c, 1.0 + c)) + cfg.alpha as f64 * 2.0 * d[i].1 as f64;
        }
        let e = m.value_of(&ro.states[i], cfg.value_scale) as f64 - ret[i] as f64;
        total += cfg.value_coef as f64 * e * e;
    }
    total / ro.states.len() as f64
}

#[test]
fn gradient_matches_finite_differences_of_the_loss() {
    // alpha raised so the entropy term's gradient is visible next to the surrogate's.
    let cfg = StarConfig { alpha: 0.05, ..StarConfig::default() };
    let mut model = AdvModel::init(5);
    // A larger output layer than at init, so that p is away from 0.5 and ratios move.
    model.parts_mut().mask.output.w.iter_mut().flatten().for_each(|w| *w *= 60.0);
    let (ro, adv, ret) = synthetic(&cfg, &model, 10, 3);
    let tg = Targets { advantages: &adv, returns: &ret };
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params()).unwrap();
    let g = chunk_grad(&cfg, &model, &star, &ro, &tg, 0..10, 10).grad;
    let picks = [
        3,
        500,
        2300,
        5000,
        7000,
        MASK_LEN - 34,
        MASK_LEN - 1,
        MASK_LEN + 7,
        AdvModel::LEN - 1,
        AdvModel::LEN - 70,
    ];
    crate::onpolicy::checks::assert_gradient_matches(
        &model,
        |m: &mut AdvModel| m.flat_mut(),
        (g.flat(), &picks),
        |m| loss(&cfg, m, &ro, &adv, &ret),
    );
}

#[test]
fn updates_on_a_fixed_advantage_raise_the_log_prob_of_good_masks() {
    let cfg = StarConfig {
        ppo: PpoHyper { epochs: 1, minibatches: 1, ..StarConfig::default().ppo },
        alpha: 0.0,
        ..StarConfig::default()
    };
    let mut model = AdvModel::init(8);
    let (mut ro, _, ret) = synthetic(&cfg, &model, 40, 4);
    ro.active = vec![true; 40];
    let adv: Vec<f32> = (0..40).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let before = dist(&cfg, &model, &ro);
    let mut adam = Adam::new(AdvModel::LEN);
    for _ in 0..5 {
        ro.log_probs = dist(&cfg, &model, &ro).iter().map(|d| d.0).collect();
        let tg = Targets { advantages: &adv, returns: &ret };
        update(&cfg, &mut model, &mut adam, &ro, &tg).unwrap();
    }
    let after = dist(&cfg, &model, &ro);
    let change = |parity: usize| -> f64 {
        (0..40).filter(|i| i % 2 == parity).map(|i| (after[i].0 - before[i].0) as f64).sum::<f64>() / 20.0
    };
    assert!(change(0) > 0.05, "positive advantages: mean log-prob change {}", change(0));
    assert!(change(1) < -0.05, "negative advantages: mean log-prob change {}", change(1));
}

#[test]
fn the_entropy_term_alone_makes_masks_more_decisive() {
    let cfg = StarConfig {
        ppo: PpoHyper { epochs: 1, minibatches: 1, ..StarConfig::default().ppo },
        alpha: 1.0,
        ..StarConfig::default()
    };
    let mut model = AdvModel::init(9);
    model.parts_mut().mask.output.w.iter_mut().flatten().for_each(|w| *w *= 30.0);
    let (mut ro, _, ret) = synthetic(&cfg, &model, 30, 6);
    ro.active = vec![true; 30];
    let adv = vec![0.0f32; 30];
    let mean_h = |m: &AdvModel| dist(&cfg, m, &ro).iter().map(|d| d.1 as f64).sum::<f64>() / 30.0;
    let h0 = mean_h(&model);
    let mut adam = Adam::new(AdvModel::LEN);
    for _ in 0..5 {
        let tg = Targets { advantages: &adv, returns: &ret };
        update(&cfg, &mut model, &mut adam, &ro, &tg).unwrap();
    }
    assert!(mean_h(&model) < h0 - 0.01, "entropy {} -> {}", h0, mean_h(&model));
}

fn robot() -> RobotConfig {
    plant::robots::load_named("anymal").unwrap()
}

/// A random victim (deterministic from a seed) so that the perturbation is not zero.
fn random_victim(robot: &RobotConfig) -> plant::params::Params<firmware::policy::VictimBody> {
    let mut v = plant::victim::nominal_victim(robot);
    let mut rng = FirmwareRng::seed_from_u64(77);
    let b = v.get_mut();
    use firmware::pod::F32Pod;
    b.net.as_flat_mut().iter_mut().for_each(|w| *w = 0.1 * rng.gaussian());
    v
}

fn tiny_run(iterations: u64, from: Option<StarTrainState>, threads: usize) -> StarTrainState {
    let robot = robot();
    let victim = random_victim(&robot);
    let cfg = StarConfig {
        ppo: PpoHyper { envs: 2, steps: 12, minibatches: 2, epochs: 2, ..StarConfig::default().ppo },
        ..StarConfig::default()
    };
    let mut state = from.unwrap_or_else(|| StarTrainState::new(cfg, victim_digest(victim.get())).unwrap());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        // The slots' streams are the state's: run_iteration lends them to the envs.
        let mut slots = crate::onpolicy::attacker::env_slots(&robot, &state.rngs).unwrap();
        let setup = Setup { robot: &robot, victim: plant::victim::PolicyRef::Fixed(victim.get()) };
        while state.iteration < iterations {
            run_iteration(&mut state, &setup, &mut slots).unwrap();
        }
    });
    state
}

fn without_timing(mut s: StarTrainState) -> StarTrainState {
    s.wall_s = 0.0;
    for h in &mut s.history {
        h.steps_per_s = 0.0;
        h.sim_s = 0.0;
        h.update_s = 0.0;
    }
    s
}

#[test]
fn resume_equals_uninterrupted_and_threads_do_not_matter() {
    let full = tiny_run(2, None, 2);
    let half = tiny_run(1, None, 1);
    let resumed = decode(&encode(&half), std::path::Path::new("ckpt")).unwrap();
    let cont = tiny_run(2, Some(resumed), 1);
    assert_eq!(without_timing(cont), without_timing(full.clone()));
    assert!(full.history.iter().all(|h| h.own.mask_entropy > 0.0 && h.own.mask_entropy.is_finite()));
    assert!(full.history[0].update.value_loss.is_finite());
    assert_ne!(full.model, AdvModel::init(full.cfg.seed), "the update changed nothing");
}

/// The best mask of [`bandit`]: the first 12 dimensions help the attack, the rest hurt it.
const BEST: u64 = (1 << 12) - 1;

/// One iteration of a synthetic task with a known best mask: one-step episodes from random
/// states, masks drawn from the current network (Bernoulli(p), as the rollout draws them),
/// adversary reward `sum_i w_i M_i + noise` with `w_i = +effect` on [`BEST`] and `-effect`
/// elsewhere (every sample ends its episode, so the return is the reward).
fn bandit(cfg: &StarConfig, model: &AdvModel, n: usize, effect: f32, rng: &mut FirmwareRng) -> StarRollout {
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params()).unwrap();
    let mut tr = Default::default();
    let mut ro = StarRollout::empty(8);
    for _ in 0..n {
        let s: [f32; OBS_DIM] = core::array::from_fn(|_| rng.gaussian());
        let (z, p) = star.mask_probs(&NormObs(s), &mut tr);
        let mask = (0..OBS_DIM).fold(0u64, |m, k| m | (u64::from(rng.bernoulli(p[k])) << k));
        let reward: f32 = (0..OBS_DIM)
            .map(|k| {
                if mask >> k & 1 == 1 {
                    if BEST >> k & 1 == 1 {
                        effect
                    } else {
                        -effect
                    }
                } else {
                    0.0
                }
            })
            .sum::<f32>()
            + rng.gaussian();
        ro.states.push(s);
        ro.actions.push(mask);
        ro.log_probs.push(log_prob(&z, mask, cfg.temperature));
        ro.active.push(true);
        ro.values.push(model.value_of(&s, cfg.value_scale));
        ro.rewards.push(reward);
        ro.dones.push(true);
    }
    ro.last_values = vec![0.0; ro.envs];
    ro
}

/// Trains on [`bandit`] with the trainer's own targets and update; returns the mean
/// selection probability per dimension on fresh states.
fn train_bandit(cfg: &StarConfig, iterations: usize, effect: f32) -> [f64; OBS_DIM] {
    let mut model = AdvModel::init(cfg.seed);
    let mut adam = Adam::new(AdvModel::LEN);
    let mut rng = FirmwareRng::seed_from_u64(cfg.seed ^ 0xBAD);
    for _ in 0..iterations {
        let ro = bandit(cfg, &model, 1024, effect, &mut rng);
        let input = crate::ppo::gae::GaeInput {
            envs: ro.envs,
            rewards: &ro.rewards,
            values: &ro.values,
            dones: &ro.dones,
            last_values: &ro.last_values,
        };
        let (adv, ret) = crate::ppo::gae::targets(cfg.gae(), &input).unwrap();
        update(cfg, &mut model, &mut adam, &ro, &Targets { advantages: &adv, returns: &ret }).unwrap();
    }
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params()).unwrap();
    let mut tr = Default::default();
    let mut mean = [0.0f64; OBS_DIM];
    for _ in 0..200 {
        let s: [f32; OBS_DIM] = core::array::from_fn(|_| rng.gaussian());
        let p = star.mask_probs(&NormObs(s), &mut tr).1;
        mean.iter_mut().zip(p).for_each(|(m, p)| *m += f64::from(p) / 200.0);
    }
    mean
}

#[test]
fn training_finds_the_known_best_mask_of_a_synthetic_task() {
    // The paper's optimiser settings (lr, clip, alpha, epochs, minibatches, gamma, lambda);
    // an effect per dimension of 0.3 against unit noise (and the other dimensions' draws).
    let cfg =
        StarConfig { ppo: PpoHyper { minibatches: 4, ..StarConfig::default().ppo }, ..StarConfig::default() };
    let p = train_bandit(&cfg, 40, 0.3);
    for (k, pk) in p.iter().enumerate() {
        if BEST >> k & 1 == 1 {
            assert!(*pk > 0.9, "dimension {k} helps the attack but is selected with p {pk:.3}: {p:?}");
        } else {
            assert!(*pk < 0.1, "dimension {k} hurts the attack but is selected with p {pk:.3}: {p:?}");
        }
    }
}

#[test]
fn each_dimension_gets_its_own_credit_from_the_shared_advantage() {
    // E[A (M_i - p_i)] = w_i p_i (1 - p_i) / sd(A) for a reward linear in the mask: the
    // shared advantage credits each dimension with its own effect (in expectation). At the
    // initial network (p ~ 0.5), with 40k samples: +0.3 dims positive, -0.3 dims negative.
    let cfg = StarConfig::default();
    let model = AdvModel::init(cfg.seed);
    let mut rng = FirmwareRng::seed_from_u64(17);
    let ro = bandit(&cfg, &model, 40_960, 0.3, &mut rng);
    let zero = vec![0.0f32; ro.values.len()];
    let input = crate::ppo::gae::GaeInput {
        envs: ro.envs,
        rewards: &ro.rewards,
        values: &zero,
        dones: &ro.dones,
        last_values: &ro.last_values,
    };
    let (adv, _) = crate::ppo::gae::targets(cfg.gae(), &input).unwrap();
    let body = model.mask_body();
    let star = Star::new(body.get(), cfg.star_params()).unwrap();
    let mut tr = Default::default();
    let mut g = [0.0f64; OBS_DIM];
    for (t, s) in ro.states.iter().enumerate() {
        let p = star.mask_probs(&NormObs(*s), &mut tr).1;
        for (k, gk) in g.iter_mut().enumerate() {
            let m = f32::from(u8::from(ro.actions[t] >> k & 1 == 1));
            *gk += f64::from(adv[t] * (m - p[k])) / ro.states.len() as f64;
        }
    }
    // sd(A) ~ sqrt(1 + 34 * 0.09 * 0.25) ~ 1.3: expected |g| ~ 0.3 * 0.25 / 1.3 ~ 0.058,
    // standard error ~ 0.5 / sqrt(40960) ~ 0.0025.
    for (k, gk) in g.iter().enumerate() {
        let want = if BEST >> k & 1 == 1 { 0.058 } else { -0.058 };
        assert!((gk - want).abs() < 0.015, "dimension {k}: credit {gk:.4}, expected about {want}");
    }
}
