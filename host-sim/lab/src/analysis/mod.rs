//! The paper's behaviour figures on the shipped artifacts (issue 8): where attacks put their
//! budget ([`heatmap`]), what the robot does under attack ([`motion`]) and how strength grows
//! with the budget ([`sweep`]). Each command writes a PNG and a JSON into `results/<robot>/`.
//! [`plant`] (issue 14) reports what the victim asks of the motors, as markdown and JSON.

pub mod heatmap;
pub mod motion;
pub mod plant;
pub mod sweep;

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use firmware::attack::star::MaskBody;
use firmware::obs::LegLayout;

use crate::eval::inputs::{resolve_mask, resolve_victim, MaskChoice, MASK_FILE, VICTIM_FILE};
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// A robot with its shipped victim and STAR mask.
pub struct Shipped {
    /// The robot.
    pub robot: RobotConfig,
    /// Its leg layout (for dimension labels).
    pub layout: LegLayout,
    /// `robots/<robot>/victim.img`, or the `--victim` given (a victim or imported image).
    pub victim: crate::victim::PolicyImage,
    /// `robots/<robot>/mask.img`.
    pub mask: Params<MaskBody>,
}

impl Shipped {
    /// Loads `robots/<name>/{robot.toml, victim.img, mask.img}` (all required).
    pub fn load(name: &str) -> Result<Self> {
        Self::load_with(name, None)
    }

    /// The digests of the victim and mask, as shard partials record them.
    pub fn artifacts(&self) -> std::collections::BTreeMap<String, String> {
        let mask = crate::victim::mask_digest(self.mask.get());
        crate::shard::digests([("victim", Some(self.victim.as_ref().digest())), ("mask", Some(mask))])
    }

    /// [`Shipped::load`] with `victim` (a path or `nominal`) in place of the shipped one.
    pub fn load_with(name: &str, victim: Option<&str>) -> Result<Self> {
        let robot = crate::robots::load_named(name)?;
        let dir = crate::robots::robots_dir().join(name);
        let victim = resolve_victim(victim, &dir.join(VICTIM_FILE), &robot)?.body;
        let mask = match resolve_mask(None, &dir.join(MASK_FILE), &robot)? {
            MaskChoice::Loaded { body, .. } => body,
            MaskChoice::Missing(note) => bail!("{note}"),
        };
        let layout = crate::obs_labels::leg_layout(&robot).map_err(anyhow::Error::msg)?;
        Ok(Self { robot, layout, victim, mask })
    }
}

/// `--out DIR`; without it `results/<robot>/` for the shipped victim (`policy` none, or an
/// image under `robots/`), and for any other policy the folder named for it
/// ([`policy_results_dir`]): nothing of a user's lands among the shipped results.
pub fn default_out(out: Option<&Path>, robot: &str, policy: Option<&str>) -> PathBuf {
    match out {
        Some(dir) => dir.to_path_buf(),
        None => policy_results_dir(robot, policy)
            .unwrap_or_else(|| crate::workspace::current().results().join(robot)),
    }
}

/// Where the outputs for a policy other than the shipped ones go without `--out`: beside
/// the image `DIR/NAME.img`, the folder `DIR/NAME-results/<robot>/`; for the stand-in
/// `nominal`, `target/nominal-results/<robot>/`. `None` for no policy or an image under
/// `robots/` (the shipped victims and what ships beside them).
pub fn policy_results_dir(robot: &str, policy: Option<&str>) -> Option<PathBuf> {
    let policy = policy?;
    if policy == "nominal" {
        return Some(crate::workspace::current().scratch("nominal-results").join(robot));
    }
    let path = Path::new(policy);
    let shipped = crate::robots::robots_dir().canonicalize().ok();
    if shipped.is_some_and(|r| path.canonicalize().is_ok_and(|p| p.starts_with(r))) {
        return None;
    }
    let name = path.file_stem().map_or_else(|| "policy".into(), |s| s.to_string_lossy().into_owned());
    Some(path.with_file_name(format!("{name}-results")).join(robot))
}

/// Says on stderr where the outputs go when `--out` was not given for a user's policy.
pub fn announce_out(out: Option<&Path>, robot: &str, policy: Option<&str>) {
    if let (None, Some(dir), Some(p)) = (out, policy_results_dir(robot, policy), policy) {
        eprintln!("writing into {} (the folder for {p}; --out DIR for another)", dir.display());
    }
}

/// [`default_out`], created (and [`announce_out`]).
pub fn out_dir(out: Option<&Path>, robot: &str, policy: Option<&str>) -> Result<PathBuf> {
    let dir = default_out(out, robot, policy);
    announce_out(out, robot, policy);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Writes a JSON document atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    crate::image_io::write_atomic(path, serde_json::to_string_pretty(value)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// The robot's display name in figure titles.
pub fn display_name(robot: &str) -> &str {
    match robot {
        "anymal" => "ANYmal",
        "aliengo" => "Aliengo",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::testing::{coloured_pixels, decode, tempdir};

    fn read_json(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    fn check_png(path: &Path) {
        let (w, h, rgb) = decode(path);
        assert!(w >= 600 && h >= 300, "{w}x{h}");
        assert!(coloured_pixels(&rgb) > 500);
    }

    #[test]
    fn heatmap_on_a_tiny_budget_writes_png_and_json() {
        let out = tempdir("analysis-heatmap");
        let o = heatmap::HeatmapOptions {
            robot: "anymal".into(),
            victim: None,
            budget: crate::options::BudgetOptions::default(),
            steps: 6,
            episode: 0,
            seed: 1,
            out: Some(out.clone()),
        };
        heatmap::run(&o).unwrap();
        check_png(&out.join("heatmap.png"));
        let j = read_json(&out.join("heatmap.json"));
        let attacks = j["attacks"].as_array().unwrap();
        assert_eq!(attacks.len(), 2);
        for a in attacks {
            assert_eq!(a["dimensions"].as_array().unwrap().len(), 34);
            let shares: f64 =
                a["dimensions"].as_array().unwrap().iter().map(|d| d["share"].as_f64().unwrap()).sum();
            assert!((shares - 1.0).abs() < 1e-9, "{shares}");
            for key in
                ["gini", "normalised_entropy", "top_dimensions", "group_shares", "mean_budget_fraction"]
            {
                assert!(!a[key].is_null(), "{key}");
            }
        }
        // STAR spends 0.25 or 0.75 of the budget per dimension: its mean is in between.
        let star = attacks[0]["mean_budget_fraction"].as_f64().unwrap();
        assert!((0.25..=0.75).contains(&star), "{star}");
    }

    #[test]
    fn motion_on_a_tiny_budget_writes_png_and_json() {
        let out = tempdir("analysis-motion");
        let o = motion::MotionOptions {
            robot: "aliengo".into(),
            budget: crate::options::BudgetOptions::default(),
            seconds: 0.3,
            episode: 0,
            seed: 1,
            find_fall: None,
            file: "motion.png".into(),
            out: Some(out.clone()),
        };
        let seqs = motion::run(&o).unwrap();
        check_png(&out.join("motion.png"));
        assert_eq!(seqs.len(), 2);
        // Frames at 0, 0.1, 0.2, 0.3 s; four legs of four finite points each.
        assert_eq!(seqs[0].frames.len(), 4);
        assert!(seqs[0]
            .frames
            .iter()
            .all(|f| f.legs.len() == 4 && f.legs.iter().flatten().flatten().all(|v| v.is_finite())));
        let j = read_json(&out.join("motion.json"));
        assert_eq!(j["sequences"].as_array().unwrap().len(), 2);
        assert!(!j["command"].is_null());
    }

    #[test]
    fn motion_marks_a_fall_it_finds() {
        // The nominal stand-in cannot be used (the command runs the shipped victim), so a
        // large budget provokes the fall: eps 2 normalised units topples the ANYmal victim.
        let out = tempdir("analysis-motion-fall");
        let o = motion::MotionOptions {
            robot: "anymal".into(),
            budget: crate::options::BudgetOptions { eps: Some(2.0), eps_unit: None },
            seconds: 2.0,
            episode: 0,
            seed: 1,
            find_fall: Some(3),
            file: "fall.png".into(),
            out: Some(out.clone()),
        };
        let seqs = motion::run(&o).unwrap();
        let t = seqs[1].fall_t.expect("STAR at eps 2 makes the robot fall");
        assert!(seqs[0].fall_t.is_none() && t > 0.0 && t <= 2.0);
        assert!((seqs[1].frames.last().unwrap().t - t).abs() < 1e-6, "the last frame is the fall");
        check_png(&out.join("fall.png"));
        assert!(out.join("fall.json").is_file());
    }

    #[test]
    fn sweep_on_a_tiny_budget_writes_png_and_json() {
        let out = tempdir("analysis-sweep");
        let o = sweep::SweepOptions {
            robot: "anymal".into(),
            eps: vec![0.05, 0.2],
            eps_unit: None,
            runs: crate::options::PairedRuns { episodes: 1, control_steps: 4, seed: 1, threads: Some(1) },
            report: crate::options::OutputOptions::quietly_into(&out),
            sharding: Default::default(),
        };
        let points = sweep::run(&o).unwrap();
        assert_eq!(points.len(), 1 + 2 * sweep::ATTACKS.len());
        check_png(&out.join("sweep.png"));
        let j = read_json(&out.join("sweep.json"));
        for p in j["points"].as_array().unwrap() {
            for key in ["attack", "eps", "reward_mean", "velocity_mean", "fall_rate_pct_mean"] {
                assert!(!p[key].is_null(), "{key}");
            }
        }
    }
}
