//! Whole-trainer tests on the synthetic task: learning improves the reward (fails with a
//! wrong gradient sign), an interrupted-then-resumed run equals an uninterrupted one bit for
//! bit, and 1 vs 2 threads give identical weights.

use super::checkpoint;
use super::config::PpoConfig;
use super::synthetic::TrackingTask;
use super::trainer::{run_iteration, IterationStats, TrainState};
use crate::onpolicy::PpoHyper;

fn tiny(envs: usize, steps: usize) -> PpoConfig {
    PpoConfig {
        ppo: PpoHyper { envs, steps, minibatches: 2, ..PpoConfig::default().ppo },
        seed: 7,
        ..PpoConfig::default()
    }
}

fn run(state: &mut TrainState, iterations: u64) -> Vec<IterationStats> {
    let mut tasks = vec![TrackingTask::default(); state.cfg.ppo.envs];
    (0..iterations).map(|_| run_iteration(state, &mut tasks).unwrap()).collect()
}

/// The deterministic part of a state as one list of bits (timings and wall time excluded):
/// weights, Adam moments and step, lr, normaliser, counters, RNG states, learning curve.
fn fingerprint(s: &TrainState) -> Vec<u64> {
    let f = |v: &[f32]| v.iter().map(|x| x.to_bits() as u64).collect::<Vec<_>>();
    let curve: Vec<f32> =
        s.history.iter().flat_map(|h| [h.mean_reward, h.fall_rate, h.lr, h.mean_std, h.update.kl]).collect();
    let mut out = f(s.model.flat());
    out.extend(f(&s.adam.m));
    out.extend(f(&s.adam.v));
    out.extend([s.adam.t, s.lr.to_bits() as u64, s.iteration, s.env_steps, s.norm.count.to_bits()]);
    out.extend(s.norm.mean.iter().chain(&s.norm.var).map(|v| v.to_bits()));
    out.extend(s.rngs.iter().flat_map(|r| r.state()).map(u64::from));
    out.extend(s.episodes.iter().copied());
    out.extend(f(&curve));
    out
}

#[test]
fn training_improves_the_reward_of_the_tracking_task() {
    // A bandit: each step's reward depends only on that step's action, so gamma 0 keeps the
    // advantages free of the noise of future (independent) rewards.
    let mut s = TrainState::new(PpoConfig { ppo: PpoHyper { gamma: 0.0, ..tiny(8, 32).ppo }, ..tiny(8, 32) })
        .unwrap();
    let h = run(&mut s, 20);
    let first = h[0].mean_reward;
    let last = (h[18].mean_reward + h[19].mean_reward) / 2.0;
    assert!(
        last > first + 0.5,
        "reward {first} -> {last}: {:?}",
        h.iter().map(|x| x.mean_reward).collect::<Vec<_>>()
    );
    assert!(s.model.std().iter().all(|v| *v >= 0.2));
}

#[test]
fn resumed_run_equals_uninterrupted_run() {
    let mut whole = TrainState::new(tiny(4, 16)).unwrap();
    run(&mut whole, 4);
    let mut part = TrainState::new(tiny(4, 16)).unwrap();
    run(&mut part, 2);
    let dir = std::env::temp_dir().join(format!("ppo-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ckpt.bin");
    checkpoint::save(&path, &part).unwrap();
    drop(part);
    let mut resumed = checkpoint::load(&path).unwrap();
    run(&mut resumed, 2);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(fingerprint(&resumed), fingerprint(&whole));
}

#[test]
fn one_and_two_threads_give_identical_weights() {
    // 1024 samples per minibatch: three gradient chunks, 16 envs stepped in parallel.
    let cfg = tiny(16, 128);
    let train = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut s = TrainState::new(cfg.clone()).unwrap();
            run(&mut s, 2);
            fingerprint(&s)
        })
    };
    assert_eq!(train(1), train(2));
}

#[test]
fn one_iteration_on_the_real_robot_runs() {
    let robot = plant::robots::load_named("anymal").unwrap();
    let cfg = tiny(2, 8);
    let mut tasks: Vec<_> =
        (0..2).map(|_| super::robot_task::RobotTask::new(&robot, cfg.seed).unwrap()).collect();
    let mut s = TrainState::new(cfg).unwrap();
    let st = run_iteration(&mut s, &mut tasks).unwrap();
    assert_eq!(s.env_steps, 16);
    assert!(st.mean_reward.is_finite() && s.model.flat().iter().all(|v| v.is_finite()));
    let body = super::export::victim_body(&s, &robot.nominal_joint_angles, robot.action_scale);
    assert!(firmware::policy::Policy::new(body.get()).is_ok());
    assert_eq!(body.get().net, *s.model.actor());
}
