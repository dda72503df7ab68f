//! Every artifact a command reads for a robot (victim, defended victim and mask images,
//! PPO and defense checkpoints) goes through one check, `host_sim::victim::load_for`: the
//! other robot's artifact is refused by every command, `run` and `pil` included; the
//! shipped checkpoints name their robot.

use std::path::PathBuf;

use firmware::image::RobotId;
use host_sim::workspace::root as workspace_root;

fn shipped(robot: &str, file: &str) -> PathBuf {
    workspace_root().join("robots").join(robot).join(file)
}

fn err<T>(r: anyhow::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn run_refuses_the_other_robots_mask() {
    let mut o = host_sim::run_cmd::RunOptions::new("anymal");
    o.policy = shipped("anymal", "victim.img").display().to_string();
    o.attack = "star".into();
    o.mask = Some(shipped("aliengo", "mask.img"));
    (o.episodes, o.control_steps) = (1, 1);
    let e = err(host_sim::run_cmd::run(&o));
    assert!(e.contains("STAR mask image") && e.contains("aliengo") && e.contains("not anymal"), "{e}");
}

#[test]
fn pil_refuses_the_other_robots_mask_before_starting_qemu() {
    let mut o = host_sim::pil::PilOptions::new("anymal");
    o.attack = "star".into();
    o.mask = Some(shipped("aliengo", "mask.img"));
    o.elf = Some(PathBuf::from("/nonexistent/pil.elf"));
    let e = err(host_sim::pil::run(&o));
    assert!(e.contains("STAR mask image") && e.contains("not anymal"), "{e}");
    o.mask = None;
    o.policy = Some(shipped("aliengo", "victim.img").display().to_string());
    let e = err(host_sim::pil::run(&o));
    assert!(e.contains("victim image") && e.contains("not anymal"), "{e}");
}

#[test]
fn eval_and_defend_eval_refuse_the_other_robots_images() {
    let robot = host_sim::robots::load_named("anymal").unwrap();
    let e = err(host_sim::eval::inputs::resolve_mask(
        Some(&shipped("aliengo", "mask.img")),
        &shipped("anymal", "mask.img"),
        &robot,
    )
    .map(|_| ()));
    assert!(e.contains("not anymal"), "{e}");
    let mut o = host_sim::defend::eval::DefendEvalOptions::new("anymal");
    // Any victim image of the other robot stands in for its defended victim.
    o.defended = Some(shipped("aliengo", "victim.img").display().to_string());
    let e = err(host_sim::defend::eval::run(&o));
    assert!(e.contains("victim image") && e.contains("victim.img") && e.contains("not anymal"), "{e}");
}

#[test]
fn train_victim_refuses_to_resume_the_other_robots_checkpoint() {
    let out = std::env::temp_dir().join(format!("host-sim-artifacts-tv-{}", std::process::id()));
    let o = host_sim::ppo::command::TrainVictimOptions {
        robots: host_sim::robots::robots_dir(),
        robot: "anymal".into(),
        iterations: 200,
        envs: 2,
        steps: 4,
        seed: 1,
        gamma: 0.996,
        resume: Some(shipped("aliengo", "training/checkpoint.bin")),
        out: out.clone(),
        run: host_sim::cli_args::TrainerRun::default(),
        command_line: String::new(),
    };
    let e = err(host_sim::ppo::command::run(&o));
    assert!(e.contains("PPO checkpoint") && e.contains("aliengo") && e.contains("not anymal"), "{e}");
    assert!(!out.exists(), "nothing written");
}

/// A one-iteration defense of the shipped `robot` victim (2 envs x 8 steps) in `out`; its
/// checkpoint. None ships at present (the defense follows the victims it was trained from).
fn tiny_defense(robot: &str, out: &std::path::Path) -> std::path::PathBuf {
    let mut o = host_sim::defend::command::DefendOptions::new(
        host_sim::robots::robots_dir(),
        robot,
        out.to_path_buf(),
    );
    (o.iterations, o.warmup, o.eval_episodes, o.eval_steps) = (1, 1, 1, 10);
    (o.envs, o.steps) = (Some(2), Some(8));
    host_sim::defend::command::run(&o).unwrap_or_else(|e| panic!("{e:#}"));
    out.join("checkpoint.bin")
}

#[test]
fn defend_refuses_the_other_robots_checkpoints() {
    let aliengo =
        std::env::temp_dir().join(format!("host-sim-artifacts-defend-aliengo-{}", std::process::id()));
    let aliengo_defense = tiny_defense("aliengo", &aliengo);
    let out = std::env::temp_dir().join(format!("host-sim-artifacts-defend-{}", std::process::id()));
    let mut o =
        host_sim::defend::command::DefendOptions::new(host_sim::robots::robots_dir(), "anymal", out.clone());
    o.victim_checkpoint = Some(shipped("aliengo", "training/checkpoint.bin"));
    let e = err(host_sim::defend::command::run(&o));
    assert!(e.contains("PPO checkpoint") && e.contains("not anymal"), "{e}");
    o.victim_checkpoint = None;
    o.resume = Some(aliengo_defense);
    let e = err(host_sim::defend::command::run(&o));
    assert!(e.contains("defense checkpoint") && e.contains("not anymal"), "{e}");
    o.resume = None;
    o.mask = Some(shipped("aliengo", "mask.img"));
    let e = err(host_sim::defend::command::run(&o));
    assert!(e.contains("STAR mask image") && e.contains("not anymal"), "{e}");
    assert!(!out.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&aliengo);
}

#[test]
fn train_star_refuses_the_other_robots_victim() {
    let mut o = host_sim::star_train::command::TrainStarOptions {
        robots: host_sim::robots::robots_dir(),
        robot: "anymal".into(),
        victim: Some(shipped("aliengo", "victim.img").display().to_string()),
        budget: host_sim::bounds::BudgetOptions::default(),
        iterations: 1,
        envs: 1,
        steps: 1,
        seed: 1,
        resume: None,
        adapt_from: None,
        out: std::env::temp_dir().join(format!("host-sim-artifacts-ts-{}", std::process::id())),
        hyper: host_sim::star_train::command::StarHyperArgs::default(),
        run: host_sim::cli_args::TrainerRun::default(),
        command_line: String::new(),
    };
    let e = err(host_sim::star_train::command::run(&o));
    assert!(e.contains("victim image") && e.contains("not anymal"), "{e}");
    o.robot = "aliengo".into();
    o.victim = Some(shipped("anymal", "victim.img").display().to_string());
    let e = err(host_sim::star_train::command::run(&o));
    assert!(e.contains("not aliengo"), "{e}");
}

#[test]
fn shipped_checkpoints_name_their_robot_and_are_in_the_current_format() {
    for (name, id) in [("anymal", RobotId::Anymal), ("aliengo", RobotId::Aliengo)] {
        let path = shipped(name, "training/checkpoint.bin");
        let bytes = std::fs::read(&path).unwrap();
        let state = host_sim::ppo::checkpoint::decode(&bytes, &path).unwrap();
        assert_eq!(state.robot, id, "{}", path.display());
        assert_eq!(
            host_sim::ppo::checkpoint::encode(&state),
            bytes,
            "{} re-encodes differently",
            path.display()
        );
        // A defense checkpoint of the current format, as `defend` writes it for this robot.
        let dir =
            std::env::temp_dir().join(format!("host-sim-artifacts-format-{name}-{}", std::process::id()));
        let path = tiny_defense(name, &dir);
        let bytes = std::fs::read(&path).unwrap();
        let state = host_sim::defend::checkpoint::decode(&bytes, &path).unwrap();
        assert_eq!(state.ppo.robot, id, "{}", path.display());
        assert_eq!(
            host_sim::defend::checkpoint::encode(&state),
            bytes,
            "{} re-encodes differently",
            path.display()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
