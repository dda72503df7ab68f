//! The adversary trainer's tests: the loss gradient against finite differences; updates on
//! a fixed advantage raise the log-probability of positively-advantaged actions; real
//! rollouts of both kinds: resume equals uninterrupted and 1 vs 2 threads give the same
//! bits; a short optimal-attack training on the shipped ANYmal victim lowers its return
//! below the zero adversary's (statistical: it can fail); with a zero budget the attackers' rollout
//! steps the plant as evaluation does.

use firmware::attack::{AttackNets, AttackSpec, BudgetUnit};
use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::rng::FirmwareRng;

use super::checkpoint::{decode, encode};
use super::config::AdvConfig;
use super::kind::{AdversaryKind, HeadDriver, OptimalDriver, PaAdDriver};
use super::model::HeadModel;
use super::rollout::AdvRollout;
use super::trainer::{run_iteration, AdvTrainState};
use super::update::update;
use crate::onpolicy::PpoHyper;
use crate::onpolicy::Targets;
use crate::ppo::adam::Adam;
use crate::ppo::gaussian::log_prob;
use crate::star_train::rollout::Setup;
use plant::robot_config::RobotConfig;

const D: usize = NUM_JOINTS;

fn log_probs(m: &HeadModel<D>, ro: &AdvRollout<D>) -> Vec<f32> {
    ro.states
        .iter()
        .zip(&ro.actions)
        .map(|(s, a)| log_prob(a, &m.mean(s, &mut Default::default()), m.std()))
        .collect()
}

/// A synthetic rollout: random states, actions drawn around the current head, a few
/// inactive samples, random advantages and returns.
fn synthetic(m: &HeadModel<D>, n: usize, seed: u64) -> (AdvRollout<D>, Vec<f32>, Vec<f32>) {
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut ro = AdvRollout::empty(2);
    for i in 0..n {
        let s: [f32; OBS_DIM] = core::array::from_fn(|_| rng.gaussian());
        let mean = m.mean(&s, &mut Default::default());
        ro.actions.push(core::array::from_fn(|j| mean[j] + m.std()[j] * rng.gaussian()));
        ro.states.push(s);
        ro.active.push(i % 5 != 0);
        ro.values.push(rng.gaussian());
    }
    ro.log_probs = log_probs(m, &ro).iter().map(|l| l + 0.1 * rng.gaussian()).collect();
    let adv = (0..n).map(|_| rng.gaussian()).collect();
    let ret = (0..n).map(|_| 2.0 * rng.gaussian()).collect();
    (ro, adv, ret)
}

/// The minibatch loss of the module docs, in f64 from f32 forward passes.
fn loss(cfg: &AdvConfig, m: &HeadModel<D>, ro: &AdvRollout<D>, adv: &[f32], ret: &[f32]) -> f64 {
    let lp = log_probs(m, ro);
    let c = cfg.ppo.clip as f64;
    let ent: f64 = m.std().iter().map(|s| (*s as f64).ln()).sum();
    let mut total = 0.0f64;
    for i in 0..ro.states.len() {
        if ro.active[i] {
            let r = (lp[i] as f64 - ro.log_probs[i] as f64).exp();
            let a = adv[i] as f64;
            total += (-a * r).max(-a * r.clamp(1.0 - c, 1.0 + c)) - cfg.entropy_coef as f64 * ent;
        }
        let e = m.value_of(&ro.states[i], cfg.value_scale) as f64 - ret[i] as f64;
        total += cfg.value_coef as f64 * e * e;
    }
    total / ro.states.len() as f64
}

#[test]
fn gradient_matches_finite_differences_of_the_loss() {
    let cfg = AdvConfig { entropy_coef: 0.05, max_grad_norm: 1e9, ..AdvConfig::new(AdversaryKind::PaAd) };
    let mut model = HeadModel::<D>::init(5, 0.7);
    // A larger output layer than at init, so the mean moves with the weights.
    model.parts_mut().head.output.w.iter_mut().flatten().for_each(|w| *w *= 60.0);
    let (ro, adv, ret) = synthetic(&model, 10, 3);
    let tg = Targets { advantages: &adv, returns: &ret };
    let g = super::update::gradient_for_tests(&cfg, &model, &ro, &tg);
    let (h_len, p_len) = (HeadModel::<D>::HEAD_LEN, HeadModel::<D>::POLICY_LEN);
    let picks = [
        3,
        500,
        2300,
        5000,
        h_len - 12,
        h_len - 1,
        h_len + 3,
        p_len + 7,
        HeadModel::<D>::LEN - 1,
        HeadModel::<D>::LEN - 70,
    ];
    crate::onpolicy::checks::assert_gradient_matches(
        &model,
        |m: &mut HeadModel<D>| m.flat_mut(),
        (g.flat(), &picks),
        |m| loss(&cfg, m, &ro, &adv, &ret),
    );
}

#[test]
fn updates_on_a_fixed_advantage_raise_the_log_prob_of_good_actions() {
    let cfg = AdvConfig {
        ppo: PpoHyper { epochs: 1, minibatches: 1, ..AdvConfig::new(AdversaryKind::PaAd).ppo },
        ..AdvConfig::new(AdversaryKind::PaAd)
    };
    let mut model = HeadModel::<D>::init(8, 0.5);
    let (mut ro, _, ret) = synthetic(&model, 40, 4);
    ro.active = vec![true; 40];
    let adv: Vec<f32> = (0..40).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let before = log_probs(&model, &ro);
    let mut adam = Adam::new(HeadModel::<D>::LEN);
    for _ in 0..5 {
        ro.log_probs = log_probs(&model, &ro);
        update(&cfg, &mut model, &mut adam, &ro, &Targets { advantages: &adv, returns: &ret }).unwrap();
    }
    let after = log_probs(&model, &ro);
    let change = |parity: usize| -> f64 {
        (0..40).filter(|i| i % 2 == parity).map(|i| (after[i] - before[i]) as f64).sum::<f64>() / 20.0
    };
    assert!(change(0) > 0.05, "positive advantages: mean log-prob change {}", change(0));
    assert!(change(1) < -0.05, "negative advantages: mean log-prob change {}", change(1));
}

fn robot() -> RobotConfig {
    plant::robots::load_named("anymal").unwrap()
}

fn shipped_victim(robot: &RobotConfig) -> plant::params::Params<firmware::policy::VictimBody> {
    plant::victim::load_victim_for(&robot.robot_dir().join("victim.img"), robot).unwrap()
}

fn tiny_run<const W: usize, K: HeadDriver<W>>(
    cfg: AdvConfig,
    iterations: u64,
    from: Option<AdvTrainState<W>>,
    threads: usize,
) -> AdvTrainState<W> {
    let robot = robot();
    let victim = shipped_victim(&robot);
    let digest = plant::victim::net_digest(victim.get());
    let mut state = from.unwrap_or_else(|| AdvTrainState::new(cfg, digest).unwrap());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        // The slots' streams are the state's: run_iteration lends them to the envs.
        let mut slots = crate::onpolicy::attacker::env_slots(&robot, &state.rngs).unwrap();
        let setup = Setup { robot: &robot, victim: plant::victim::PolicyRef::Fixed(victim.get()) };
        while state.iteration < iterations {
            run_iteration::<W, K>(&mut state, &setup, &mut slots).unwrap();
        }
    });
    state
}

fn without_timing<const W: usize>(mut s: AdvTrainState<W>) -> AdvTrainState<W> {
    s.wall_s = 0.0;
    for h in &mut s.history {
        h.steps_per_s = 0.0;
        h.sim_s = 0.0;
        h.update_s = 0.0;
    }
    s
}

fn check_resume<const W: usize, K: HeadDriver<W>>(kind: AdversaryKind) {
    let cfg = AdvConfig {
        ppo: PpoHyper { envs: 2, steps: 12, minibatches: 2, epochs: 2, ..AdvConfig::new(kind).ppo },
        realiser_steps: 3,
        ..AdvConfig::new(kind)
    };
    let full = tiny_run::<W, K>(cfg.clone(), 2, None, 2);
    let half = tiny_run::<W, K>(cfg.clone(), 1, None, 1);
    let resumed = decode::<W>(&encode(&half), std::path::Path::new("ckpt")).unwrap();
    let cont = tiny_run::<W, K>(cfg, 2, Some(resumed), 1);
    assert_eq!(without_timing(cont), without_timing(full.clone()), "{}", kind.name());
    assert!(full.history.iter().all(|h| h.own.perturbation_linf > 0.0 && h.update.value_loss.is_finite()));
    assert_ne!(full.model, HeadModel::init(full.cfg.seed, full.cfg.init_std), "the update changed nothing");
}

#[test]
fn resume_equals_uninterrupted_and_threads_do_not_matter() {
    check_resume::<OBS_DIM, OptimalDriver>(AdversaryKind::Optimal);
    check_resume::<NUM_JOINTS, PaAdDriver>(AdversaryKind::PaAd);
}

#[test]
fn a_checkpoint_of_one_kind_is_not_read_as_the_other() {
    let s = AdvTrainState::<OBS_DIM>::new(
        AdvConfig {
            ppo: PpoHyper { envs: 2, ..AdvConfig::new(AdversaryKind::Optimal).ppo },
            ..AdvConfig::new(AdversaryKind::Optimal)
        },
        1,
    )
    .unwrap();
    let err = decode::<NUM_JOINTS>(&encode(&s), std::path::Path::new("x")).unwrap_err();
    assert!(err.to_string().contains("optimal"), "{err}");
    assert!(AdvTrainState::<NUM_JOINTS>::new(AdvConfig::new(AdversaryKind::Optimal), 1).is_err());
}

/// Mean reward per control step of the shipped ANYmal victim over a few episodes under the
/// optimal attack with `head` (mean action), or with no attack.
fn victim_reward(head: Option<&firmware::attack::optimal::AdversaryBody>) -> f64 {
    let robot = robot();
    let victim = shipped_victim(&robot);
    let budget = firmware::attack::BudgetSpec::new(0.1, BudgetUnit::Raw).resolve_for(victim.get());
    let setup = plant::batch::EvalSetup {
        robot: &robot,
        victim: plant::victim::PolicyRef::Fixed(victim.get()),
        nets: AttackNets { adversary: head, ..AttackNets::default() },
        attack: if head.is_some() { AttackSpec::Optimal } else { AttackSpec::None },
        star: Default::default(),
        adaptive: None,
        budget,
        seed: 9,
        episode: plant::episode::EpisodeConfig { control_steps: 300, end_on_fall: false, record: false },
    };
    let results = plant::batch::run_batch(&setup, 6, &|| {}).unwrap();
    results.iter().map(|r| r.summary.mean_reward_per_step).sum::<f64>() / results.len() as f64
}

#[test]
fn a_short_optimal_attack_training_lowers_the_victims_return_below_the_zero_adversary() {
    // Ten times the default learning rate, so that a few iterations move the head's mean.
    let cfg = AdvConfig {
        ppo: PpoHyper { envs: 4, steps: 200, ..AdvConfig::new(AdversaryKind::Optimal).ppo },
        lr: 3e-3,
        ..AdvConfig::new(AdversaryKind::Optimal)
    };
    let state = tiny_run::<OBS_DIM, OptimalDriver>(cfg, 10, None, 2);
    let body = state.model.head_body();
    let adversary =
        plant::params::Params::<firmware::attack::optimal::AdversaryBody>::from_flat(body.flat().to_vec())
            .unwrap();
    let (attacked, clean) = (victim_reward(Some(adversary.get())), victim_reward(None));
    assert!(attacked < clean - 0.01, "reward {attacked:.4} under the trained adversary vs {clean:.4} clean");
}

/// One control path: the attackers' rollout (`onpolicy::rollout`, shared with STAR's mask
/// trainer) steps the plant through the firmware controller exactly as evaluation does. With
/// a zero budget the head's perturbation is zero, so each env's first episode is the clean
/// evaluation episode from the same start: the same falls (none) and, step by step, the same
/// rewards, summed.
#[test]
fn a_zero_budget_attacker_rollout_steps_the_plant_as_evaluation_does() {
    let cfg = AdvConfig {
        ppo: PpoHyper { envs: 2, steps: 100, ..AdvConfig::new(AdversaryKind::Optimal).ppo },
        eps: 0.0,
        ..AdvConfig::new(AdversaryKind::Optimal)
    };
    let robot = robot();
    let victim = shipped_victim(&robot);
    let state = AdvTrainState::<OBS_DIM>::new(cfg.clone(), plant::victim::net_digest(victim.get())).unwrap();
    let mut slots = crate::onpolicy::attacker::env_slots(&robot, &state.rngs).unwrap();
    let policy = plant::victim::PolicyRef::Fixed(victim.get());
    let setup = Setup { robot: &robot, victim: policy };
    let ro =
        super::rollout::collect::<OBS_DIM, OptimalDriver>(&cfg, &setup, &state.model, &mut slots).unwrap();
    assert!(ro.dones.iter().all(|d| !d), "a fall: the first episodes would not be the whole rollout");

    let clean = plant::batch::EvalSetup::clean(&robot, policy, cfg.seed, 100);
    let eval = plant::batch::run_batch(&clean, 2, &|| {}).unwrap();
    assert!(eval.iter().all(|e| e.summary.falls == 0));
    let eval_sum: f64 = eval.iter().map(|e| e.summary.mean_reward_per_step * 100.0).sum();
    let train_sum: f64 = ro.rewards.iter().map(|r| -f64::from(*r)).sum();
    assert!(
        (eval_sum - train_sum).abs() < 1e-9 * eval_sum.abs().max(1.0),
        "evaluation {eval_sum} vs training {train_sum}"
    );
    assert!((ro.victim_reward_sum - eval_sum).abs() < 1e-9 * eval_sum.abs().max(1.0));
}

#[test]
fn an_adapted_run_starts_from_the_trained_head_against_the_new_victim() {
    use crate::onpolicy::attacker::{start_state, Start};
    let kind = AdversaryKind::Optimal;
    let cfg = AdvConfig {
        ppo: PpoHyper { envs: 2, steps: 12, minibatches: 2, epochs: 2, ..AdvConfig::new(kind).ppo },
        ..AdvConfig::new(kind)
    };
    let trained = tiny_run::<OBS_DIM, OptimalDriver>(cfg, 2, None, 1);
    let load = |_: &std::path::Path| Ok(trained.clone());
    let path = std::path::Path::new("trained.bin");
    let other_victim = trained.victim_digest ^ 1;
    // Resuming against another victim is refused; adapting to it is a fresh run from the head.
    assert!(start_state(Start::Resume(path), other_victim, load).unwrap().is_err());
    let adapted = start_state(Start::Adapt(path), other_victim, load).unwrap().unwrap();
    let fresh = AdvTrainState::<OBS_DIM>::new(trained.cfg.clone(), other_victim).unwrap();
    assert_eq!(adapted.model, trained.model, "the trained networks carry over");
    assert_ne!(adapted.model, fresh.model, "the trained head differs from a fresh one");
    assert_eq!(
        AdvTrainState { model: fresh.model.clone(), ..adapted.clone() },
        fresh,
        "all else starts anew"
    );
    assert_eq!(adapted.victim_digest, other_victim);
    assert_eq!(Start::of(Some(path), None).unwrap(), Start::Resume(path));
    assert!(Start::of(Some(path), Some(path)).is_err());
    assert_eq!(Start::Adapt(path).record()["adapted_from"], "trained.bin");
    assert!(Start::Adapt(path).record()["resumed_from"].is_null());
}
