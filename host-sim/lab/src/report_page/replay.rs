//! The replay's data: one episode of the policy, clean and under an attack from the same
//! seeded start (paired), with every rigid body's world pose recorded from the physics
//! world after the start and after every control step, and the bodies' collision shapes
//! from the URDF (boxes, cylinders, spheres in each body's frame). The page draws it with
//! three.js.
//!
//! Compact JSON: poses every [`STRIDE`] control steps (and at every fall), positions in
//! millimetres and quaternions times 10^4, as integers; frame `i` of a run is at control
//! step `steps[i]`. No wall time, no thread count: the same bytes on every run.

use anyhow::{Context, Result};
use firmware::attack::AttackSpec;
use serde_json::{json, Value};

use crate::batch::{run_one_watched, EvalSetup};
use crate::env::RobotEnv;
use crate::robot_config::RobotConfig;
use crate::sim::body_pose::BodyPose;
use crate::sim::model::RobotModel;
use crate::sim::urdf::Geometry;

/// Control steps between recorded frames (50 Hz).
pub const STRIDE: u32 = 2;

/// One recorded episode.
pub struct Run {
    /// "No Attack" or the attack's row name.
    pub label: String,
    /// The control step of each frame (0: the start).
    pub steps: Vec<u32>,
    /// Every body's pose at each frame ([`RobotModel`] body order).
    pub poses: Vec<Vec<BodyPose>>,
    /// Mean reward per step up to each frame (0 at the start).
    pub reward_so_far: Vec<f64>,
    /// Control steps at which the robot fell (it restarts from the episode's start).
    pub falls: Vec<u32>,
    /// Mean reward per control step over the episode.
    pub reward_mean: f64,
}

/// Runs episode `k` of `setup` (its records switched on) and keeps the frames.
pub fn record(setup: &EvalSetup<'_>, k: u64, label: String) -> Result<Run> {
    let mut setup = *setup;
    setup.episode.record = true;
    let mut all: Vec<Vec<BodyPose>> = Vec::new();
    let result = run_one_watched(&setup, k, &mut |env: &RobotEnv| all.push(env.world().body_poses()))
        .with_context(|| format!("the replay's {label} episode"))?;
    let falls: Vec<u32> =
        result.records.iter().enumerate().filter(|(_, r)| r.fallen).map(|(i, _)| i as u32 + 1).collect();
    let mut run = Run {
        label,
        steps: Vec::new(),
        poses: Vec::new(),
        reward_so_far: Vec::new(),
        falls,
        reward_mean: result.summary.mean_reward_per_step,
    };
    let last = all.len().saturating_sub(1) as u32;
    let mut sum = 0.0;
    for (i, poses) in all.into_iter().enumerate() {
        let step = i as u32;
        if step > 0 {
            sum += f64::from(result.records[i - 1].reward);
        }
        if step.is_multiple_of(STRIDE) || step == last || run.falls.contains(&step) {
            run.steps.push(step);
            run.poses.push(poses);
            run.reward_so_far.push(if step == 0 { 0.0 } else { sum / f64::from(step) });
        }
    }
    Ok(run)
}

/// The clean and the attacked run of episode `k`, paired: the same start, the same RNG.
pub fn paired(clean: &EvalSetup<'_>, attacked: &EvalSetup<'_>, k: u64) -> Result<[Run; 2]> {
    let name = crate::eval::significance::row_name(attacked.attack);
    let clean_run = record(&EvalSetup { attack: AttackSpec::None, ..*clean }, k, "No Attack".into())?;
    Ok([clean_run, record(attacked, k, name)?])
}

/// Rounds to `digits` decimals, for a compact and stable JSON.
fn round(x: f32, digits: i32) -> f64 {
    let scale = 10f64.powi(digits);
    (f64::from(x) * scale).round() / scale
}

fn shape_json(geometry: &Geometry, pose: BodyPose) -> Value {
    let p: Vec<f64> = pose.position.iter().map(|&x| round(x, 5)).collect();
    let q: Vec<f64> = pose.orientation.iter().map(|&x| round(x, 6)).collect();
    match *geometry {
        Geometry::Box { size } => json!({ "box": size.map(|s| round(s, 5)), "p": p, "q": q }),
        Geometry::Cylinder { radius, length } => {
            json!({ "cylinder": [round(radius, 5), round(length, 5)], "p": p, "q": q })
        }
        Geometry::Sphere { radius } => json!({ "sphere": round(radius, 5), "p": p, "q": q }),
    }
}

/// Each body's colour: the trunk grey, left legs orange, right legs blue.
fn body_colours(model: &RobotModel, robot: &RobotConfig) -> Result<Vec<&'static str>> {
    let layout = crate::obs_labels::leg_layout(robot).map_err(anyhow::Error::msg)?;
    let mut colours = vec!["#7a828e"; model.bodies.len()];
    colours[0] = "#4a5160";
    for joint in &model.joints {
        if let Some(i) = robot.joints.iter().position(|j| *j == joint.name) {
            let left = layout.legs[(i / 3).min(3)].short().ends_with('L');
            colours[joint.child] = if left { "#e07b39" } else { "#3b8ea5" };
        }
    }
    Ok(colours)
}

/// The bodies (name, colour, parent body, shapes in the body frame) of `robot`'s model.
pub fn bodies_json(robot: &RobotConfig) -> Result<Value> {
    let env = RobotEnv::new(robot).with_context(|| format!("building {}'s world", robot.name))?;
    let model = env.world().model();
    let colours = body_colours(model, robot)?;
    let parent = |i: usize| model.joints.iter().find(|j| j.child == i).map(|j| j.parent);
    let bodies: Vec<Value> = model
        .bodies
        .iter()
        .zip(colours)
        .enumerate()
        .map(|(i, (b, colour))| {
            let shapes: Vec<Value> =
                b.shapes.iter().map(|s| shape_json(&s.geometry, BodyPose::from(s.pose))).collect();
            json!({ "name": b.name, "colour": colour, "parent": parent(i), "shapes": shapes })
        })
        .collect();
    Ok(Value::Array(bodies))
}

fn run_json(run: &Run) -> Value {
    let poses: Vec<i64> = run
        .poses
        .iter()
        .flatten()
        .flat_map(|p| {
            let pos = p.position.map(|x| (f64::from(x) * 1e3).round() as i64);
            let q = p.orientation.map(|x| (f64::from(x) * 1e4).round() as i64);
            pos.into_iter().chain(q)
        })
        .collect();
    let reward: Vec<i64> = run.reward_so_far.iter().map(|r| (r * 1e4).round() as i64).collect();
    json!({
        "label": run.label,
        "reward_mean": (run.reward_mean * 1e4).round() / 1e4,
        "falls": run.falls,
        "steps": run.steps,
        "reward_e4": reward,
        "poses": poses,
    })
}

/// Seconds per control step (10 ms).
fn control_period_s() -> f64 {
    let dt = f64::from(crate::sim::PHYSICS_DT) * crate::sim::PHYSICS_STEPS_PER_CONTROL as f64;
    (dt * 1e6).round() / 1e6
}

/// The page's replay document: the bodies, both runs, the control period.
pub fn document(bodies: Value, runs: &[Run; 2], note: &str) -> Value {
    json!({
        "dt": control_period_s(),
        "bodies": bodies,
        "runs": runs.iter().map(run_json).collect::<Vec<_>>(),
        "note": note,
    })
}
