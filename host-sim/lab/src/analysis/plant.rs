//! `host-sim plant`: what a victim asks of the motors, and how it holds up when the plant
//! moves (issue 14). Clean episodes (no attack) on the robot's plant as `robot.toml` gives
//! it, then with ground friction and trunk mass each moved by -20% and +20% (a cheap proxy
//! for another physics engine). Per variation: reward, velocity, falls, safe-mode entries,
//! torque cost and mechanical power; on the nominal plant, per joint, the 99.9th percentile
//! of |qd| at the control ticks against the motor's velocity limit. Writes plant.md and
//! plant.json.

use std::fmt::Write as _;

use anyhow::{Context, Result};
use firmware::attack::star::StarParams;
use firmware::attack::AttackSpec;
use serde_json::json;

use super::{display_name, out_dir, write_json};
use crate::batch::{run_batch, EvalError, EvalSetup};
use crate::env::TORQUE_PENALTY;
use crate::episode::{EpisodeConfig, EpisodeResult};
use crate::eval::inputs::{resolve_victim, VICTIM_FILE};
use crate::options::PairedRuns;
use crate::robot_config::{RobotConfig, NUM_JOINTS};
use crate::sim::actuator::ActuatorModel;
use crate::stats::MeanSd;

/// The options of `host-sim plant`.
#[derive(Clone, Debug)]
pub struct PlantOptions {
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Victim weights image, or `nominal` (default: robots/<robot>/victim.img).
    pub policy: Option<String>,
    /// Motor model instead of robot.toml's: ideal or dc-motor (the latter needs the
    /// file's [actuator.dc_motor] table).
    pub actuator: Option<ActuatorModel>,
    /// Sensor model instead of robot.toml's: a TOML file with a [sensors] table.
    pub sensors: Option<std::path::PathBuf>,
    /// Episodes per variation, their length, seed and threads (as `host-sim eval`).
    pub runs: PairedRuns,
    /// Output folder and progress bar.
    pub report: crate::options::OutputOptions,
}

/// The files written into the output folder.
pub const OUTPUTS: [&str; 2] = ["plant.md", "plant.json"];

/// The percentile of |qd| held against the velocity limits.
pub const SPEED_PERCENTILE: f64 = 99.9;

/// A change to the plant: factors on the ground friction and on the trunk's mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variation {
    /// Its name in the report.
    pub name: &'static str,
    /// Factor on `ground.friction`.
    pub friction_scale: f32,
    /// Factor on the trunk's mass and inertia.
    pub trunk_mass_scale: f32,
}

const fn variation(name: &'static str, friction_scale: f32, trunk_mass_scale: f32) -> Variation {
    Variation { name, friction_scale, trunk_mass_scale }
}

/// The plant as `robot.toml` gives it.
pub const NOMINAL: Variation = variation("nominal", 1.0, 1.0);

/// The variations of the report, nominal first.
pub const VARIATIONS: [Variation; 5] = [
    NOMINAL,
    variation("friction -20%", 0.8, 1.0),
    variation("friction +20%", 1.2, 1.0),
    variation("trunk mass -20%", 1.0, 0.8),
    variation("trunk mass +20%", 1.0, 1.2),
];

impl Variation {
    /// `robot` with this variation applied.
    pub fn apply(&self, robot: &RobotConfig) -> RobotConfig {
        let mut varied = robot.clone();
        varied.ground_friction *= self.friction_scale;
        varied.trunk_mass_scale *= self.trunk_mass_scale;
        varied
    }
}

/// Runs `runs` clean episodes of `victim` on `robot` changed by `variation` (on the current
/// rayon pool, calling `progress` after each) and measures them.
pub fn measure(
    robot: &RobotConfig,
    victim: crate::victim::PolicyRef<'_>,
    runs: &PairedRuns,
    variation: Variation,
    progress: &(dyn Fn() + Sync),
) -> Result<VariationRow, EvalError> {
    let varied = variation.apply(robot);
    let setup = EvalSetup {
        robot: &varied,
        victim,
        nets: firmware::attack::AttackNets::mask(None),
        attack: AttackSpec::None,
        star: StarParams::default(),
        adaptive: None,
        budget: victim.budget(&robot.attack_budget),
        seed: runs.seed,
        episode: EpisodeConfig { control_steps: runs.control_steps, end_on_fall: false, record: true },
    };
    let episodes = run_batch(&setup, runs.episodes, progress)?;
    Ok(variation_row(variation.name, &varied, &episodes))
}

/// One joint's speeds at the control ticks.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct JointSpeeds {
    /// Joint name.
    pub joint: String,
    /// The motor's velocity limit (rad/s; `[actuator.dc_motor] velocity_limit`), if the
    /// file has one.
    pub limit: Option<f32>,
    /// [`SPEED_PERCENTILE`] of |qd| (rad/s).
    pub p999: f32,
    /// Largest |qd| (rad/s).
    pub max: f32,
    /// Share of the samples above the limit (0 when there is none).
    pub share_over_limit: f64,
}

/// The figures of one plant variation.
#[derive(Clone, Debug, serde::Serialize)]
pub struct VariationRow {
    /// The variation's name.
    pub variation: String,
    /// Ground friction coefficient.
    pub ground_friction: f32,
    /// Factor on the trunk's mass and inertia.
    pub trunk_mass_scale: f32,
    /// Reward per control step.
    pub reward: MeanSd,
    /// Forward velocity (m/s).
    pub velocity: MeanSd,
    /// Fall rate (% of control steps).
    pub fall_rate_pct: MeanSd,
    /// Safe-mode entries, all episodes together.
    pub safe_mode_entries: u32,
    /// Mean over control steps of `sum_j tau_j^2` of the commanded torques (N^2 m^2).
    pub torque_sq_per_step: f64,
    /// The reward's torque cost per step, `TORQUE_PENALTY * torque_sq_per_step`.
    pub torque_cost_per_step: f64,
    /// Mean mechanical power of the motors (W).
    pub mechanical_power_w: f64,
    /// Per joint, |qd| against its limit.
    pub joints: Vec<JointSpeeds>,
}

impl VariationRow {
    /// The joint with the largest percentile-to-limit ratio, and that ratio.
    pub fn worst_joint(&self) -> Option<(&JointSpeeds, f32)> {
        self.joints.iter().filter_map(|j| j.limit.map(|l| (j, j.p999 / l))).max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// The `q`-th percentile (0-100) of `sorted` (ascending) by the nearest-rank rule (0 when
/// empty).
pub fn percentile(sorted: &[f32], q: f64) -> f32 {
    if sorted.is_empty() {
        return 0.0;
    }
    // Less a hair: 0.999 * 1000 is 999.0000000000001 in f64, and rank 999 is meant.
    let rank = ((q / 100.0) * sorted.len() as f64 - 1e-9).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The figures of a variation from its recorded episodes.
pub fn variation_row(name: &str, robot: &RobotConfig, episodes: &[EpisodeResult]) -> VariationRow {
    let steps: Vec<_> = episodes.iter().flat_map(|e| &e.records).collect();
    let n = steps.len().max(1) as f64;
    let torque_sq = steps.iter().map(|r| f64::from(r.torques.sum_sq())).sum::<f64>() / n;
    let power = steps.iter().map(|r| f64::from(r.mechanical_power)).sum::<f64>() / n;
    let limits = robot.actuators.dc_motor.map(|m| m.velocity_limit);
    let joints = (0..NUM_JOINTS)
        .map(|j| {
            let mut speeds: Vec<f32> = steps.iter().map(|r| r.obs.joint_vel[j].abs()).collect();
            speeds.sort_unstable_by(f32::total_cmp);
            let limit = limits.map(|l| l[j]);
            let over = limit.map_or(0, |l| speeds.len() - speeds.partition_point(|&s| s <= l));
            JointSpeeds {
                joint: robot.joints[j].clone(),
                limit,
                max: speeds.last().copied().unwrap_or(0.0),
                p999: percentile(&speeds, SPEED_PERCENTILE),
                share_over_limit: over as f64 / speeds.len().max(1) as f64,
            }
        })
        .collect();
    let summaries = || episodes.iter().map(|e| &e.summary);
    VariationRow {
        variation: name.to_string(),
        ground_friction: robot.ground_friction,
        trunk_mass_scale: robot.trunk_mass_scale,
        reward: MeanSd::of(summaries().map(|s| s.mean_reward_per_step)),
        velocity: MeanSd::of(summaries().map(|s| s.mean_forward_velocity)),
        fall_rate_pct: MeanSd::of(summaries().map(|s| s.fall_rate_pct())),
        safe_mode_entries: summaries().map(|s| s.safe_mode_entries).sum(),
        torque_sq_per_step: torque_sq,
        torque_cost_per_step: f64::from(TORQUE_PENALTY) * torque_sq,
        mechanical_power_w: power,
        joints,
    }
}

/// What `host-sim plant` measured.
#[derive(Clone, Debug)]
pub struct PlantReport {
    /// The robot.
    pub robot: String,
    /// The victim (`nominal` or the image path).
    pub policy: String,
    /// The motor model in use.
    pub actuator: ActuatorModel,
    /// The sensor model in use (`describe()`); with noise or latency, the joint speeds
    /// below are the sensors' readings.
    pub sensors: String,
    /// The runs.
    pub runs: PairedRuns,
    /// One row per [`VARIATIONS`] entry, nominal first.
    pub rows: Vec<VariationRow>,
}

/// Runs the variations, writes plant.md and plant.json, returns the report.
pub fn run(o: &PlantOptions) -> Result<PlantReport> {
    o.runs.check().map_err(anyhow::Error::msg)?;
    let robot = crate::robots::load_named(&o.robot)?;
    let robot = crate::options::plant_overrides(robot, o.actuator, o.sensors.as_deref())?;
    let dir = crate::robots::robots_dir().join(&robot.name);
    let victim = resolve_victim(o.policy.as_deref(), &dir.join(VICTIM_FILE), &robot)?;
    let pool = crate::batch::worker_pool(o.runs.threads)?;
    let total = VARIATIONS.len() as u64 * u64::from(o.runs.episodes);
    let bar = o.report.progress_bar(total);
    let mut rows = Vec::new();
    for v in VARIATIONS {
        bar.set_message(v.name);
        let row = pool.install(|| measure(&robot, victim.body.as_ref(), &o.runs, v, &|| bar.inc(1)));
        rows.push(row.context(v.name)?);
    }
    bar.finish_and_clear();
    let report = PlantReport {
        robot: robot.name.clone(),
        policy: victim.source,
        actuator: robot.actuators.model,
        sensors: robot.sensors.describe(),
        runs: o.runs,
        rows,
    };
    let out = out_dir(o.report.out.as_deref(), &robot.name, o.policy.as_deref())?;
    write_json(&out.join("plant.json"), &report.to_json())?;
    crate::image_io::write_atomic(&out.join("plant.md"), report.markdown().as_bytes())
        .with_context(|| format!("writing {}", out.join("plant.md").display()))?;
    Ok(report)
}

impl PlantReport {
    /// The command that reproduces this report.
    pub fn command(&self) -> String {
        format!(
            "host-sim plant --robot {} --policy {} --actuator {} --episodes {} --control-steps {} --seed {}",
            self.robot,
            self.policy,
            self.actuator.name(),
            self.runs.episodes,
            self.runs.control_steps,
            self.runs.seed
        )
    }

    /// The nominal row.
    pub fn nominal(&self) -> &VariationRow {
        &self.rows[0]
    }

    /// The JSON report.
    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "robot": self.robot,
            "policy": self.policy,
            "actuator": self.actuator.name(),
            "sensors": self.sensors,
            "episodes": self.runs.episodes,
            "control_steps": self.runs.control_steps,
            "seed": self.runs.seed,
            "speed_percentile": SPEED_PERCENTILE,
            "command": self.command(),
            "variations": self.rows,
        })
    }

    /// The markdown report: the variations table, then the nominal plant's joints.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# {}: the plant under the victim\n\n`{}`\n\n{} clean episodes x {} control steps per row, seed {}, \
             motor model `{}`. Speeds are read at the control ticks (100 Hz); power is \
             `sum_j |tau_j qd_j|` of the delivered torques, averaged over the 400 Hz physics steps; \
             torque cost is the reward's `{:e} * sum_j tau_j^2` of the commanded torques.\n\n",
            display_name(&self.robot),
            self.command(),
            self.runs.episodes,
            self.runs.control_steps,
            self.runs.seed,
            self.actuator.name(),
            TORQUE_PENALTY
        );
        if self.sensors != "ideal" {
            let _ = writeln!(s, "Sensors: {} (speeds are their readings).\n", self.sensors);
        }
        s.push_str(
            "| plant | reward/step | velocity (m/s) | fall rate (%) | safe-mode entries | torque cost/step | \
             power (W) | worst p99.9 \\|qd\\| / limit |\n|---|---|---|---|---|---|---|---|\n",
        );
        if let Some(p) = crate::eval::paper::find(&self.robot, AttackSpec::None) {
            let _ = writeln!(
                s,
                "| the paper's clean row (RaiSim) | {:.3} | {:.2} | {:.3} | - | - | - | - |",
                p.reward, p.velocity, p.fall_rate_pct
            );
        }
        for r in &self.rows {
            let worst = r.worst_joint().map_or("-".into(), |(j, ratio)| format!("{ratio:.2} ({})", j.joint));
            let _ = writeln!(
                s,
                "| {} | {:.3} +- {:.3} | {:.2} +- {:.2} | {:.3} | {} | {:.4} | {:.0} | {worst} |",
                r.variation,
                r.reward.mean,
                r.reward.sd,
                r.velocity.mean,
                r.velocity.sd,
                r.fall_rate_pct.mean,
                r.safe_mode_entries,
                r.torque_cost_per_step,
                r.mechanical_power_w
            );
        }
        let _ = write!(
            s,
            "\nNominal plant, per joint (|qd| in rad/s):\n\n| joint | limit | p{SPEED_PERCENTILE} | max | \
             share of samples over the limit |\n|---|---|---|---|---|\n"
        );
        for j in &self.nominal().joints {
            let limit = j.limit.map_or("-".into(), |l| format!("{l}"));
            let _ = writeln!(
                s,
                "| {} | {limit} | {:.2} | {:.2} | {:.4}% |",
                j.joint,
                j.p999,
                j.max,
                100.0 * j.share_over_limit
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_takes_the_nearest_rank() {
        let v: Vec<f32> = (1..=1000).map(|i| i as f32).collect();
        assert_eq!(percentile(&v, 99.9), 999.0);
        assert_eq!(percentile(&v, 100.0), 1000.0);
        assert_eq!(percentile(&[1.0, 2.0, 3.0], 50.0), 2.0);
        assert_eq!(percentile(&[], 99.9), 0.0);
    }
}
