//! `host-sim motion`: side views of the robot every 0.1 s over the first 2 s of an episode,
//! without attack and under STAR (the paper's Fig. 8), drawn from the simulated link poses:
//! the trunk as the line between its front and hind hip joints, each leg as the chain hip
//! joint -> thigh joint -> knee -> foot (left legs dark, right legs light), coloured by time.
//! The episode stops at a fall, which is marked. Writes motion.png and motion.json.

use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};
use firmware::attack::star::StarParams;
use firmware::attack::{AnyAttack, AttackSpec, Budget};
use firmware::controller::Controller;
use firmware::policy::Policy;
use plotters::prelude::*;
use serde_json::json;

use super::{display_name, out_dir, write_json, Shipped};
use crate::batch::episode_rng;
use crate::env::{controller_config, episode_start, RobotEnv};
use crate::options::BudgetOptions;
use crate::plot::heatmap::viridis;
use crate::plot::{text, tick, titled, write_png, Area};
use crate::robot_config::RobotConfig;
use crate::sim::urdf::{JointKind, Urdf};

/// The options of `host-sim motion`.
#[derive(Clone, Debug)]
pub struct MotionOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// The attack budget and its unit.
    pub budget: BudgetOptions,
    /// Seconds to show, in [0.1, 60] (a frame every 0.1 s).
    pub seconds: f32,
    /// Which seeded episode start (as in `host-sim eval`); any u64.
    pub episode: u64,
    /// Run seed, as `host-sim eval`; any u64.
    pub seed: u64,
    /// Instead of `--episode` (not both): the first of episodes 0..N, N in 1..=1000, in
    /// which STAR makes the robot fall within the window (episode 0 if none does; the
    /// caption says so).
    pub find_fall: Option<u64>,
    /// Output file name in the output folder (and the JSON's, with .json): a plain NAME.png,
    /// no folder part.
    pub file: String,
    /// Output folder (default: results/<robot>/): motion.png, motion.json.
    pub out: Option<PathBuf>,
}

impl MotionOptions {
    /// The files written into the output folder: `--file` and its JSON.
    pub fn outputs(&self) -> [String; 2] {
        let png = std::path::Path::new(&self.file);
        [self.file.clone(), png.with_extension("json").display().to_string()]
    }
}

/// Control steps between drawn frames (0.1 s).
const FRAME_EVERY: u32 = 10;

/// Points of one drawn pose, world frame (x forward, z up), m.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Frame {
    /// Time since the episode start, s.
    pub t: f32,
    /// Trunk: front and hind hip-joint midpoints.
    pub trunk: [[f32; 3]; 2],
    /// Per leg (robot.toml order): hip joint, thigh joint, knee, foot.
    pub legs: Vec<[[f32; 3]; 4]>,
}

/// One run: frames and the fall time, if any.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Sequence {
    /// "No Attack" or "STAR".
    pub attack: String,
    /// Frames every 0.1 s (and the fall moment).
    pub frames: Vec<Frame>,
    /// Time of the fall, s.
    pub fall_t: Option<f32>,
    /// Distance walked, m (trunk x at the end minus at the start).
    pub distance_m: f32,
}

/// The link names drawn per leg: the children of its three joints, then its foot (the last
/// link reached from the knee's child through fixed joints).
fn leg_links(robot: &RobotConfig) -> Result<Vec<[String; 4]>> {
    let path = robot.robot_dir().join(&robot.urdf);
    let urdf = Urdf::load(&path).with_context(|| format!("reading {}", path.display()))?;
    let child = |joint: &str| {
        urdf.joint(joint)
            .map(|j| j.child.clone())
            .ok_or_else(|| anyhow!("{}: no joint {joint}", path.display()))
    };
    robot
        .joints
        .chunks(3)
        .map(|j| {
            let (hip, thigh, calf) = (child(&j[0])?, child(&j[1])?, child(&j[2])?);
            let mut foot = calf.clone();
            while let Some(next) =
                urdf.joints.iter().find(|x| x.parent == foot && matches!(x.kind, JointKind::Fixed))
            {
                foot = next.child.clone();
            }
            Ok([hip, thigh, calf, foot])
        })
        .collect()
}

fn frame(env: &RobotEnv, t: f32, legs: &[[String; 4]], front: &[usize], hind: &[usize]) -> Frame {
    let poses = env.world().link_poses();
    let at =
        |name: &str| poses.iter().find(|(n, _)| *n == name).map(|(_, p)| p.position).unwrap_or([f32::NAN; 3]);
    let legs: Vec<[[f32; 3]; 4]> =
        legs.iter().map(|l| [at(&l[0]), at(&l[1]), at(&l[2]), at(&l[3])]).collect();
    let mid = |ids: &[usize]| {
        let n = ids.len().max(1) as f32;
        std::array::from_fn(|a| ids.iter().map(|&i| legs[i][0][a]).sum::<f32>() / n)
    };
    Frame { t, trunk: [mid(front), mid(hind)], legs }
}

fn simulate(
    s: &Shipped,
    o: &MotionOptions,
    episode: u64,
    attack: AttackSpec,
    budget: &Budget,
) -> Result<Sequence> {
    let legs = leg_links(&s.robot)?;
    let front: Vec<usize> = (0..4).filter(|&i| s.layout.legs[i].short().starts_with('F')).collect();
    let hind: Vec<usize> = (0..4).filter(|&i| !front.contains(&i)).collect();
    let mut env = RobotEnv::new(&s.robot)?;
    let body = s.victim.fixed().ok_or_else(|| anyhow!("motion draws the shipped victim (a victim image)"))?;
    let policy = Policy::new(body).map_err(|e| anyhow!("victim rejected: {e:?}"))?;
    let mut controller =
        Controller::new(policy, controller_config(&s.robot)).map_err(|e| anyhow!("gains rejected: {e:?}"))?;
    let mut atk = AnyAttack::new(attack, Some(s.mask.get()), StarParams::default())
        .map_err(|e| anyhow!("attack rejected: {e:?}"))?;
    let mut rng = episode_rng(o.seed, episode);
    controller.reset();
    atk.begin_episode();
    env.reset(&episode_start(&s.robot, o.seed, episode))?;
    let mut frames = vec![frame(&env, 0.0, &legs, &front, &hind)];
    let mut fall_t = None;
    let steps = (o.seconds.max(0.1) * 100.0).round() as u32;
    for step in 1..=steps {
        let out = env.step_controller(&mut controller, &mut atk, budget, &mut rng).outcome;
        let t = step as f32 * 0.01;
        if step % FRAME_EVERY == 0 || out.fallen {
            frames.push(frame(&env, t, &legs, &front, &hind));
        }
        if out.fallen {
            fall_t = Some(t);
            break;
        }
    }
    let distance_m = frames.last().map_or(0.0, |f| f.trunk[0][0]) - frames[0].trunk[0][0];
    let name = if attack == AttackSpec::None {
        "No Attack".into()
    } else {
        crate::eval::significance::row_name(attack)
    };
    Ok(Sequence { attack: name, frames, fall_t, distance_m })
}

/// Runs both episodes, writes motion.png and motion.json, returns the sequences.
pub fn run(o: &MotionOptions) -> Result<Vec<Sequence>> {
    crate::paths::png_file_name(&o.file).map_err(|e| anyhow!("--file: {e}"))?;
    crate::options::check_in("--seconds", o.seconds, &crate::options::MOTION_SECONDS)
        .map_err(anyhow::Error::msg)?;
    if let Some(n) = o.find_fall {
        crate::options::check_in("--find-fall", n, &crate::options::FIND_FALL).map_err(anyhow::Error::msg)?;
    }
    let s = Shipped::load(&o.robot)?;
    let spec = o.budget.spec(&s.robot).map_err(anyhow::Error::msg)?;
    let budget = s.victim.as_ref().budget(&spec);
    let dir = out_dir(o.out.as_deref(), &s.robot.name, None)?;
    // The search's STAR run is the figure's: it is not simulated again.
    let (episode, star) = match o.find_fall.map(|n| first_fall(&s, o, n, &budget)).transpose()?.flatten() {
        Some((k, star)) => (k, star),
        None => {
            let k = if o.find_fall.is_some() { 0 } else { o.episode };
            (k, simulate(&s, o, k, AttackSpec::Star, &budget)?)
        }
    };
    let seqs = vec![simulate(&s, o, episode, AttackSpec::None, &budget)?, star];
    let title = format!(
        "{}: side view every 0.1 s, no attack vs STAR (eps = {}), episode {episode}",
        display_name(&s.robot.name),
        crate::budget::short(&budget),
    );
    let png = dir.join(&o.file);
    draw(&png, &title, &seqs, &s.layout)?;
    let mut doc = json!({
        "robot": s.robot.name, "episode": episode,
        "seed": o.seed, "seconds": o.seconds,
        "command": format!(
            "host-sim motion --robot {}{} --seconds {} {} --seed {} --file {}",
            s.robot.name,
            crate::options::budget_tail(&spec),
            o.seconds,
            o.find_fall.map_or_else(|| format!("--episode {}", o.episode), |n| format!("--find-fall {n}")),
            o.seed,
            o.file
        ),
        "units": "m, world frame (x forward, z up), t in s",
        "sequences": seqs,
    });
    crate::budget::insert_json(&mut doc, &budget);
    write_json(&png.with_extension("json"), &doc)?;
    Ok(seqs)
}

/// The first of episodes `0..n` in which STAR makes the robot fall within the window, with
/// its STAR run.
fn first_fall(s: &Shipped, o: &MotionOptions, n: u64, budget: &Budget) -> Result<Option<(u64, Sequence)>> {
    for k in 0..n {
        let star = simulate(s, o, k, AttackSpec::Star, budget)?;
        if star.fall_t.is_some() {
            return Ok(Some((k, star)));
        }
    }
    Ok(None)
}

fn draw(
    path: &std::path::Path,
    title: &str,
    seqs: &[Sequence],
    layout: &firmware::obs::LegLayout,
) -> Result<()> {
    let xs = || {
        seqs.iter()
            .flat_map(|s| s.frames.iter().flat_map(|f| f.legs.iter().flatten().map(|p| f64::from(p[0]))))
    };
    let (x0, x1) = crate::plot::range(xs()).unwrap_or((0.0, 1.0));
    let z1 = seqs
        .iter()
        .flat_map(|s| s.frames.iter().flat_map(|f| f.legs.iter().flatten().map(|p| f64::from(p[2]))))
        .filter(|z| z.is_finite())
        .fold(0.5, f64::max)
        + 0.15;
    let (x0, x1) = (x0 - 0.2, x1 + 0.2);
    // Equal scale on both axes: width follows the distance walked.
    let px_per_m = 190.0;
    let panel_h = (z1 * px_per_m) as u32 + 90;
    let width = (((x1 - x0) * px_per_m) as u32 + 110).clamp(600, 4000);
    let left: Vec<bool> = layout.legs.iter().map(|l| l.short().ends_with('L')).collect();
    write_png(path, (width, panel_h * seqs.len() as u32 + 40), |root| {
        let body = titled(root, title)?;
        // One colour scale for all rows: the same colour is the same time.
        let t_end = seqs.iter().filter_map(|s| s.frames.last()).map(|f| f.t).fold(0.1, f32::max);
        for (seq, area) in seqs.iter().zip(body.split_evenly((seqs.len(), 1))) {
            draw_sequence(&area, seq, (x0, x1, z1, t_end), &left)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn draw_sequence(
    area: &Area,
    seq: &Sequence,
    (x0, x1, z1, t_end): (f64, f64, f64, f32),
    left: &[bool],
) -> Result<(), String> {
    let caption = match seq.fall_t {
        Some(t) => format!("{}: fell at t = {t:.2} s after {:.2} m", seq.attack, seq.distance_m),
        None => format!(
            "{}: no fall, {:.2} m in {:.1} s",
            seq.attack,
            seq.distance_m,
            seq.frames.last().map_or(0.0, |f| f.t)
        ),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, text(17))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..z1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("z (m)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(text(12))
        .axis_desc_style(text(13))
        .draw()
        .map_err(|e| e.to_string())?;
    let p = |v: [f32; 3]| (f64::from(v[0]), f64::from(v[2]));
    for f in &seq.frames {
        let c = viridis(0.9 * f64::from(f.t / t_end));
        for (leg, &is_left) in f.legs.iter().zip(left) {
            let style = if is_left { c.stroke_width(2) } else { c.mix(0.45).stroke_width(2) };
            chart
                .draw_series([PathElement::new(leg.iter().map(|&v| p(v)).collect::<Vec<_>>(), style)])
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series([PathElement::new(vec![p(f.trunk[0]), p(f.trunk[1])], c.stroke_width(5))])
            .map_err(|e| e.to_string())?;
        if (f.t * 10.0).round() as i32 % 5 == 0 {
            let top = p(f.trunk[0]);
            chart
                .draw_series([Text::new(format!("{:.1} s", f.t), (top.0 - 0.1, top.1 + 0.12), text(12))])
                .map_err(|e| e.to_string())?;
        }
    }
    if let (Some(t), Some(f)) = (seq.fall_t, seq.frames.last()) {
        let at = p(f.trunk[0]);
        chart.draw_series([Cross::new(at, 9, RED.stroke_width(3))]).map_err(|e| e.to_string())?;
        chart
            .draw_series([Text::new(
                format!("fall, t = {t:.2} s"),
                (at.0 + 0.05, at.1 + 0.05),
                text(14).color(&RED),
            )])
            .map_err(|e| e.to_string())?;
    }
    chart
        .draw_series([PathElement::new(vec![(x0, 0.0), (x1, 0.0)], BLACK.stroke_width(1))])
        .map_err(|e| e.to_string())?;
    Ok(())
}
