//! The shipped victims walk: the 20-episode evaluation (no attack, mean action, the seeded
//! episode starts of the attack tables) gives exactly the figures and trajectory digest
//! their manifests (robots/<robot>/victim.manifest.json, `evaluation`) record, and those
//! meet the quality bar of issue 6. Deterministic, so any change to the physics, the
//! firmware or the weights that moves a trajectory shows here by name.

use host_sim::run_cmd::{run, RunOptions};
use host_sim::workspace::root as workspace_root;

fn evaluate(robot: &str) -> host_sim::run_cmd::RunReport {
    let mut opts = RunOptions::new(robot);
    opts.policy = workspace_root().join(format!("robots/{robot}/victim.img")).display().to_string();
    opts.episodes = 20;
    run(&opts).expect("evaluation runs")
}

/// The manifest's `evaluation` block.
fn recorded(robot: &str) -> serde_json::Value {
    let path = workspace_root().join(format!("robots/{robot}/victim.manifest.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    doc["evaluation"].clone()
}

/// `[mean, sd]` as the manifest records them.
fn pair(eval: &serde_json::Value, key: &str) -> (f64, f64) {
    let v = eval[key].as_array().unwrap_or_else(|| panic!("manifest evaluation lacks {key}"));
    (v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

/// Equal up to the last bits of a decimal round trip through JSON.
fn same(what: &str, got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{what}: this run {got}, manifest {want}");
}

fn check(robot: &str) {
    let r = evaluate(robot);
    let eval = recorded(robot);
    assert!(eval["protocol"].as_str().unwrap_or_default().starts_with("20 episodes x 400 control steps"));
    assert_eq!((r.episodes.len(), r.control_steps_per_episode, r.seed), (20, 400, 1));
    assert_eq!(
        format!("{:#018x}", r.trace_digest),
        eval["trace_digest"].as_str().unwrap_or_default(),
        "{robot}: the trajectories differ from the manifest's"
    );
    for (key, got) in [
        ("reward_per_step", r.reward),
        ("forward_velocity_mps", r.velocity),
        ("fall_rate_pct", r.fall_rate_pct),
    ] {
        let (mean, sd) = pair(&eval, key);
        same(&format!("{robot} {key} mean"), got.mean, mean);
        same(&format!("{robot} {key} sd"), got.sd, sd);
    }
    let (v, falls, reward) = (r.velocity.mean, r.fall_rate_pct.mean, r.reward.mean);
    assert!(v >= 1.0, "forward velocity {v:.3} m/s < 1.0");
    assert!(falls <= 0.1, "fall rate {falls:.3}% of control steps > 0.1%");
    assert!(reward > 0.0, "mean reward per step {reward:.4} <= 0");
}

#[test]
fn shipped_anymal_victim_gives_its_manifest_figures() {
    check("anymal");
}

#[test]
fn shipped_aliengo_victim_gives_its_manifest_figures() {
    check("aliengo");
}

/// How far past its motor's velocity limit a joint's 99.9th-percentile speed may go. The
/// dc-motor line only brakes in proportion to the overspeed, so a leg's own dynamics can
/// carry a joint past the no-load speed: the shipped victims reach 1.11x (ANYmal) and 1.13x
/// (Aliengo), short of issue 14's goal of 1.0x (results/<robot>/plant.md). The old plants
/// reached 2.4x (ANYmal) and 5.4x (Aliengo) under the ideal motors, 1.8x with coasting
/// motors; a quarter over the limit is the line this guards.
const OVERSPEED_TOLERANCE: f32 = 1.25;

/// Issue 14's goals on the shipped plant (the dc-motor model), from the same 20 clean
/// episodes: no safe-mode entry, and every joint's 99.9th percentile of |qd| at the control
/// ticks near its motor's velocity limit ([`OVERSPEED_TOLERANCE`]).
fn check_plant(robot: &str) {
    use host_sim::analysis::plant::{measure, NOMINAL, SPEED_PERCENTILE};
    let config = host_sim::robots::load_named(robot).unwrap_or_else(|e| panic!("{e}"));
    let path = workspace_root().join(format!("robots/{robot}/victim.img"));
    let victim: host_sim::params::Params<firmware::policy::VictimBody> =
        host_sim::victim::load_for(&path, &config).unwrap_or_else(|e| panic!("{e:#}"));
    let runs = host_sim::options::PairedRuns::default();
    let row = measure(&config, host_sim::victim::PolicyRef::Fixed(victim.get()), &runs, NOMINAL, &|| {})
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(row.safe_mode_entries, 0, "{robot}: safe-mode entries in 20 clean episodes");
    for j in &row.joints {
        let limit = j.limit.unwrap_or_else(|| panic!("{robot}: {} has no velocity limit", j.joint));
        assert!(
            j.p999 <= OVERSPEED_TOLERANCE * limit,
            "{robot} {}: p{SPEED_PERCENTILE} |qd| {:.2} rad/s, more than {OVERSPEED_TOLERANCE} x the limit {limit}",
            j.joint,
            j.p999
        );
    }
}

#[test]
fn shipped_anymal_victim_keeps_its_joints_near_the_motor_limits() {
    check_plant("anymal");
}

#[test]
fn shipped_aliengo_victim_keeps_its_joints_near_the_motor_limits() {
    check_plant("aliengo");
}
