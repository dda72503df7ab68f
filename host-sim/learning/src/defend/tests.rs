//! The defense's tests: the STAR hook perturbs the rollout's observations after the warm-up
//! and not before (and freezes the normaliser); checkpoints round-trip; a tiny `defend` run
//! writes a checkpoint, and interrupted-then-resumed equals uninterrupted.

use std::path::{Path, PathBuf};

use firmware::attack::{AnyAttack, Budget};
use firmware::obs::OBS_DIM;
use firmware::rng::FirmwareRng;

use super::checkpoint;
use super::command::{run, DefendOptions};
use super::hook::StarPerturbation;
use super::state::{DefendParams, DefendState};
use super::trainer::current_victim;
use crate::ppo::config::PpoConfig;
use crate::ppo::robot_task::RobotTask;
use crate::ppo::rollout::{collect, Clean, EnvSlot, ObsPerturbation, Rollout, NO_BUDGET};
use plant::robot_config::RobotConfig;
use plant::victim::load_mask;

fn anymal() -> RobotConfig {
    plant::robots::load_named("anymal").unwrap()
}

fn shipped_state(robot: &RobotConfig, envs: usize, steps: usize) -> DefendState {
    let dir = robot.robot_dir();
    let ppo = crate::ppo::checkpoint::load(&dir.join("training/checkpoint.bin")).unwrap();
    let mask = load_mask(&dir.join("mask.img")).unwrap().body;
    let params = DefendParams {
        eps: 0.1,
        eps_unit: firmware::attack::BudgetUnit::Normalised,
        victim_digest: 0,
        warmup: 1,
        seed: 3,
        start_iteration: 0,
        eval_episodes: 0,
        eval_steps: 10,
        method: super::state::DefendMethod::Star,
    };
    let mut s = DefendState::start(ppo, mask, params);
    s.resize(Some(envs), Some(steps));
    s
}

/// One rollout of `state`'s victim through `hook`, and the normaliser after it.
fn rollout<P: ObsPerturbation>(state: &DefendState, robot: &RobotConfig, hook: &P) -> (Rollout, f64) {
    let cfg: &PpoConfig = &state.ppo.cfg;
    let mut tasks: Vec<RobotTask> =
        (0..cfg.ppo.envs).map(|_| RobotTask::new(robot, cfg.seed).unwrap()).collect();
    let mut slots: Vec<EnvSlot<'_, RobotTask>> = tasks
        .iter_mut()
        .zip(&state.ppo.rngs)
        .map(|(task, rng)| EnvSlot { task, rng: rng.clone(), episodes: 0, raw: [0.0; OBS_DIM] })
        .collect();
    let mut norm = state.ppo.norm.clone();
    let ro = collect(cfg, &state.ppo.model, &mut norm, &mut slots, hook).unwrap();
    (ro, norm.count)
}

/// No perturbation and a frozen normaliser: the reference the STAR hook is compared with.
struct FrozenClean;

impl ObsPerturbation for FrozenClean {
    fn attack(&self, i: usize) -> (AnyAttack<'_>, FirmwareRng) {
        Clean.attack(i)
    }
    fn budget(&self) -> &Budget {
        &NO_BUDGET
    }
    fn updates_normaliser(&self) -> bool {
        false
    }
}

#[test]
fn star_hook_perturbs_observations_after_the_warmup_only() {
    let robot = anymal();
    let state = shipped_state(&robot, 2, 3);
    let victim = current_victim(&state, &robot);
    let eps = state.params.eps;
    let hook = |active| {
        StarPerturbation::new(victim.get(), state.mask.get(), state.params.budget(), active, 11).unwrap()
    };
    let (_, plain_count) = rollout(&state, &robot, &Clean);
    let (clean, _) = rollout(&state, &robot, &FrozenClean);
    let (warm, warm_count) = rollout(&state, &robot, &hook(false));
    let (star, star_count) = rollout(&state, &robot, &hook(true));
    // Warm-up: bit-identical observations, nothing applied; the normaliser frozen.
    let bits = |ro: &Rollout| ro.obs.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&warm), bits(&clean));
    assert_eq!(warm.perturbation_linf_sum, 0.0);
    assert_eq!(clean.perturbation_linf_sum, 0.0);
    assert!(plain_count > state.ppo.norm.count, "plain PPO merges observations");
    assert_eq!((warm_count, star_count), (state.ppo.norm.count, state.ppo.norm.count));
    // Under STAR: the first step of each env (same reset, same raw observation) is moved by
    // eps * (0.75 or 0.25) in every dimension with a nonzero gradient.
    for e in 0..state.ppo.cfg.ppo.envs {
        let d: Vec<f32> = star.obs[e].iter().zip(&clean.obs[e]).map(|(a, b)| (a - b).abs()).collect();
        let moved = d.iter().filter(|v| **v > 0.2 * eps).count();
        assert!(moved >= OBS_DIM - 2, "env {e}: only {moved} dimensions moved: {d:?}");
        assert!(d.iter().all(|v| *v <= 0.75 * eps + 1e-5), "env {e}: beyond the budget: {d:?}");
        assert!(d.iter().any(|v| (*v - 0.75 * eps).abs() < 1e-5), "env {e}: no selected dimension: {d:?}");
    }
    let n = star.obs.len() as f64;
    assert!(
        (star.perturbation_linf_sum / n - 0.75 * eps as f64).abs() < 1e-4,
        "{}",
        star.perturbation_linf_sum / n
    );
}

#[test]
fn checkpoint_round_trip_is_exact_and_corruption_is_an_error() {
    let robot = anymal();
    let mut s = shipped_state(&robot, 2, 4);
    s.wall_s = 1.5;
    s.history.push(super::state::DefendStats { iteration: 1, attacked: true, ..Default::default() });
    s.ppo.iteration += 1;
    s.ppo.history.push(s.history[0].ppo);
    let bytes = checkpoint::encode(&s);
    assert_eq!(checkpoint::decode(&bytes, Path::new("x")).unwrap(), s);
    for i in [0, 20, bytes.len() / 2, bytes.len() - 1] {
        let mut b = bytes.clone();
        b[i] ^= 0x04;
        assert!(checkpoint::decode(&b, Path::new("x")).is_err(), "flip at {i}");
    }
}

fn tiny(out: &Path, iterations: u64, resume: Option<PathBuf>) -> DefendOptions {
    DefendOptions {
        iterations,
        warmup: 1,
        seed: 5,
        eval_episodes: 1,
        eval_steps: 10,
        envs: Some(2),
        steps: Some(8),
        run: crate::trainer_run::TrainerRun { checkpoint_every: 1, ..Default::default() },
        resume,
        ..DefendOptions::new(plant::robots::robots_dir(), "anymal", out.to_path_buf())
    }
}

/// The curve's deterministic columns (timings left out).
fn curve(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("curve.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let timing = ["env_steps_per_s", "sim_s", "update_s"];
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !timing.contains(h))
                .map(|(v, _)| v.to_string())
                .collect()
        })
        .collect()
}

#[test]
fn tiny_defend_run_checkpoints_and_resumes_exactly() {
    let root = std::env::temp_dir().join(format!("defend-resume-{}", std::process::id()));
    let (whole, part) = (root.join("whole"), root.join("part"));
    run(&tiny(&whole, 3, None)).unwrap();
    run(&tiny(&part, 2, None)).unwrap();
    let ckpt = part.join("checkpoint.bin");
    assert_eq!(checkpoint::load(&ckpt).unwrap().iteration(), 2);
    run(&tiny(&part, 3, Some(ckpt))).unwrap();
    let read = |d: &Path| std::fs::read(d.join("defended.img")).unwrap();
    assert_eq!(read(&whole), read(&part), "resumed weights differ");
    let (a, b) = (curve(&whole), curve(&part));
    assert_eq!(a, b);
    // Row 1 is the warm-up (clean, nothing applied); rows 2 and 3 run under STAR.
    assert_eq!(a.iter().map(|r| r[1].as_str()).collect::<Vec<_>>(), ["0", "1", "1"]);
    assert_eq!(a[0][2], "0");
    assert!(a[1][2].parse::<f32>().unwrap() > 0.05, "{:?}", a[1]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["defense_iterations"], 3);
    assert_eq!(m["warmup_iterations"], 1);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn tiny_sa_ppo_run_regularises_after_the_warmup_and_resumes_exactly() {
    let root = std::env::temp_dir().join(format!("defend-sappo-{}", std::process::id()));
    let (whole, part) = (root.join("whole"), root.join("part"));
    let sa = |out: &Path, iterations, resume| DefendOptions {
        method: super::command::MethodArg::SaPpo,
        smooth_steps: 3,
        ..tiny(out, iterations, resume)
    };
    run(&sa(&whole, 3, None)).unwrap();
    run(&sa(&part, 2, None)).unwrap();
    let ckpt = part.join("checkpoint.bin");
    let state = checkpoint::load(&ckpt).unwrap();
    assert_eq!(state.params.method, super::state::DefendMethod::SaPpo { kappa: 0.1, steps: 3 });
    run(&DefendOptions { method: super::command::MethodArg::Star, ..tiny(&part, 3, Some(ckpt)) }).unwrap();
    let read = |d: &Path| std::fs::read(d.join("defended.img")).unwrap();
    assert_eq!(read(&whole), read(&part), "resumed weights differ");
    let (a, b) = (curve(&whole), curve(&part));
    assert_eq!(a, b);
    // Row 1 is the warm-up; rows 2 and 3 carry the regulariser (a KL > 0) and no rollout
    // perturbation.
    let kl = |r: &Vec<String>| r.last().unwrap().parse::<f32>().unwrap();
    assert_eq!(kl(&a[0]), 0.0);
    assert!(kl(&a[1]) > 0.0 && kl(&a[2]) > 0.0, "{a:?}");
    assert!(a.iter().all(|r| r[2] == "0"), "SA-PPO rollouts are clean: {a:?}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["method"], "sa-ppo");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn defense_curve_figure_draws_from_a_tiny_run() {
    let dir = std::env::temp_dir().join(format!("defend-curve-{}", std::process::id()));
    run(&tiny(&dir, 2, None)).unwrap();
    let png = std::fs::read(dir.join("curve.png")).unwrap();
    assert!(png.len() > 1000 && png.starts_with(b"\x89PNG"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shipped_defense_checkpoints_export_to_the_shipped_defended_images() {
    for name in plant::robots::ALL_ROBOTS {
        let robot = plant::robots::load_named(name).unwrap();
        let img = robot.robot_dir().join(super::DEFENDED_FILE);
        if !img.is_file() {
            continue;
        }
        let state = checkpoint::load(&robot.robot_dir().join("training/defended_checkpoint.bin")).unwrap();
        let shipped = plant::victim::load_victim(&img).unwrap();
        assert!(plant::victim::fits_robot(shipped.robot, name));
        assert_eq!(shipped.body.flat(), current_victim(&state, &robot).flat(), "{name}");
        let original = plant::victim::load_victim(&robot.robot_dir().join("victim.img")).unwrap();
        assert_ne!(shipped.body.flat(), original.body.flat(), "{name}: the defense changed nothing");
        assert!(state.iteration() > state.params.warmup, "{name}: never attacked");
    }
}

/// A control (warm-up over every iteration) never runs the attack, so its weights do not
/// depend on the mask: the shipped controls stay valid when the mask is retrained. The
/// attacked run beside it shows that the two masks do differ where they are used.
#[test]
fn a_controls_weights_do_not_depend_on_the_mask() {
    let root = std::env::temp_dir().join(format!("defend-control-mask-{}", std::process::id()));
    let dir = plant::robots::robots_dir().join("anymal");
    let image = |name: &str, warmup: u64, mask: &str| {
        let out = root.join(name);
        let o = DefendOptions { warmup, mask: Some(dir.join(mask)), ..tiny(&out, 2, None) };
        run(&o).unwrap();
        std::fs::read(out.join("defended.img")).unwrap()
    };
    let control = image("control-raw", 2, "mask.img");
    assert_eq!(control, image("control-normalised", 2, "mask_normalised.img"));
    assert_ne!(image("star-raw", 1, "mask.img"), image("star-normalised", 1, "mask_normalised.img"));
    let _ = std::fs::remove_dir_all(&root);
}
