//! The shipped victims walk: the 20-episode evaluation (no attack, mean action, the seeded
//! episode starts of the attack tables) meets the quality bar of issue 6. Deterministic, so
//! the figures in the manifest are what this test sees.

use host_sim::run_cmd::{run, RunOptions};
use host_sim::wcet::workspace_root;

fn evaluate(robot: &str) -> host_sim::run_cmd::RunReport {
    let mut opts = RunOptions::new(robot);
    opts.policy = workspace_root().join(format!("robots/{robot}/victim.img")).display().to_string();
    opts.episodes = 20;
    run(&opts).expect("evaluation runs")
}

#[test]
fn shipped_anymal_victim_meets_the_quality_bar() {
    let r = evaluate("anymal");
    let (v, falls, reward) = (r.velocity.mean, r.fall_rate_pct.mean, r.reward.mean);
    assert!(v >= 1.0, "forward velocity {v:.3} m/s < 1.0");
    assert!(falls <= 0.1, "fall rate {falls:.3}% of control steps > 0.1%");
    assert!(reward > 0.0, "mean reward per step {reward:.4} <= 0");
}

#[test]
fn shipped_aliengo_victim_meets_the_quality_bar() {
    let r = evaluate("aliengo");
    let (v, falls, reward) = (r.velocity.mean, r.fall_rate_pct.mean, r.reward.mean);
    assert!(v >= 1.0, "forward velocity {v:.3} m/s < 1.0");
    assert!(falls <= 0.1, "fall rate {falls:.3}% of control steps > 0.1%");
    assert!(reward > 0.0, "mean reward per step {reward:.4} <= 0");
}
