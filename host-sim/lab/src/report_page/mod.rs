//! `host-sim report`: one self-contained HTML page for a policy (issue 35, item 7).
//!
//! The page holds an animated 3D replay of one episode, clean and under the strongest
//! attack side by side ([`replay`]: the rigid bodies' poses from the physics world, the
//! URDF's collision shapes, drawn by three.js inlined into the page), then what the other
//! commands wrote into the policy's results folder ([`sections`]): the attack tables (with
//! the paper's, and the shipped victim's beside a user's policy), the STAR study, the
//! figures, the MCU timing (`wcet --json`) and the `check` verdict (`check --json`). What
//! is missing is said, with the command that makes it. Nothing is fetched when the page is
//! viewed; figures are base64 data URIs.
//!
//! The strongest attack is the row of the policy's attack table (robot's default unit)
//! with the lowest mean reward; without a table, or when that row's network is not at
//! hand, PGD-10, and the page says so. The page is the same bytes on every run of the same
//! options and inputs (no time stamps, no wall times).

pub mod html;
pub mod replay;
pub mod sections;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AttackSpec, BudgetUnit};
use serde_json::Value;

use crate::analysis::{default_out, display_name, policy_results_dir};
use crate::eval::rows::{row_setup, runnable_rows, Plan};
use crate::eval::EvalOptions;
use crate::options::{BudgetOptions, PairedRuns};

/// The page's file name in the output folder.
pub const OUTPUT: &str = "report.html";

/// The fallback attack when no table names a runnable strongest row.
pub const FALLBACK: AttackSpec = AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 });

/// The options of `host-sim report`.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportOptions {
    /// Robot: a folder under robots/.
    pub robot: String,
    /// The policy: an image path or `nominal`; `None`: the shipped victim.
    pub victim: Option<String>,
    /// The folder the other commands wrote this policy's results into (default: the
    /// policy's own, [`default_out`]).
    pub results: Option<PathBuf>,
    /// Where the page goes (default: the results folder).
    pub out: Option<PathBuf>,
    /// `wcet --json` report (default: `wcet.json` in the results folder).
    pub wcet: Option<PathBuf>,
    /// `check --json` report (default: `check.json` in the results folder).
    pub check: Option<PathBuf>,
    /// Budget unit of the replay's attack (default: robot.toml's).
    pub eps_unit: Option<BudgetUnit>,
    /// Which seeded episode start to replay.
    pub episode: u64,
    /// Run seed, as `eval`'s.
    pub seed: u64,
    /// Control steps (10 ms) of the replayed episode.
    pub control_steps: u32,
}

impl ReportOptions {
    /// The defaults for `robot`: the shipped victim, episode 0 of seed 1, 400 steps.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.into(),
            victim: None,
            results: None,
            out: None,
            wcet: None,
            check: None,
            eps_unit: None,
            episode: 0,
            seed: 1,
            control_steps: 400,
        }
    }

    /// The results folder the page reads.
    pub fn results_dir(&self) -> PathBuf {
        default_out(self.results.as_deref(), &self.robot, self.victim.as_deref())
    }

    /// The page's path.
    pub fn output(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| self.results_dir()).join(OUTPUT)
    }

    /// The shipped victim's results folder, beside a user's policy; `None` for the shipped one.
    fn shipped_dir(&self) -> Option<PathBuf> {
        policy_results_dir(&self.robot, self.victim.as_deref())
            .map(|_| crate::workspace::current().results().join(&self.robot))
    }

    /// Every file the page reads besides the robot folder's (for the path check).
    pub fn inputs(&self) -> Vec<PathBuf> {
        let dir = self.results_dir();
        let mut files: Vec<PathBuf> = sections::READ.iter().map(|n| dir.join(n)).collect();
        files.push(self.wcet.clone().unwrap_or_else(|| dir.join(sections::WCET_FILE)));
        files.push(self.check.clone().unwrap_or_else(|| dir.join(sections::CHECK_FILE)));
        if let Some(shipped) = self.shipped_dir() {
            files.extend(["attacks_raw.json", "attacks_normalised.json"].map(|n| shipped.join(n)));
        }
        files
    }

    /// The command that makes this page (paths as shown in reports).
    pub fn command(&self) -> String {
        let path = |flag: &str, p: &Option<PathBuf>| {
            p.as_ref().map(|p| format!(" {flag} {}", crate::workspace::shown(p))).unwrap_or_default()
        };
        format!(
            "host-sim report --robot {}{}{}{}{}{}{} --episode {} --seed {} --control-steps {}",
            self.robot,
            self.victim
                .as_ref()
                .map(|v| format!(" --victim {}", crate::workspace::shown(Path::new(v))))
                .unwrap_or_default(),
            path("--results", &self.results),
            path("--out", &self.out),
            path("--wcet", &self.wcet),
            path("--check", &self.check),
            self.eps_unit.map(|u| format!(" --eps-unit {}", u.name())).unwrap_or_default(),
            self.episode,
            self.seed,
            self.control_steps
        )
    }
}

/// What `report` wrote.
#[derive(Clone, Debug)]
pub struct PageReport {
    /// The page.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: usize,
    /// The replay's attack (row name) and why it was chosen.
    pub attack: String,
    /// Sections or figures the results folder lacked.
    pub missing: usize,
}

impl PageReport {
    /// What the command prints.
    pub fn text(&self) -> String {
        format!(
            "wrote {} ({} bytes): the replay under {}; {} item(s) missing (the page names the commands that make them)\n",
            self.path.display(),
            self.bytes,
            self.attack,
            self.missing
        )
    }
}

/// The strongest attack of `table` (lowest mean reward, first on ties) if `runnable`, with
/// the sentence that says why it was chosen.
pub fn strongest(table: Option<&Value>, file: &str, runnable: &[AttackSpec]) -> (AttackSpec, String) {
    let fallback = |why: String| (FALLBACK, format!("{why}; the replay falls back to PGD-10"));
    let Some(rows) = table.and_then(|t| t["rows"].as_array()) else {
        return fallback(format!("no attack table ({file}) to pick the strongest attack from"));
    };
    let parsed = rows.iter().filter_map(|r| {
        let name = r["attack"].as_str()?;
        let steps = r["steps"].as_u64().map_or(Ok(10), u32::try_from).ok()?;
        let spec = AttackSpec::parse_checked(name, steps).ok()?;
        Some((spec, r["reward_mean"].as_f64()?))
    });
    let best = parsed.filter(|(s, _)| *s != AttackSpec::None).fold(
        None,
        |best: Option<(AttackSpec, f64)>, (s, r)| match best {
            Some((_, b)) if b <= r => best,
            _ => Some((s, r)),
        },
    );
    match best {
        Some((spec, reward)) if runnable.contains(&spec) => {
            let name = crate::eval::significance::row_name(spec);
            (spec, format!("{name}, the attack with the lowest mean reward in {file} ({reward:.4} per step)"))
        }
        Some((spec, _)) => fallback(format!(
            "the strongest row of {file}, {}, cannot run here (its network is not at hand)",
            crate::eval::significance::row_name(spec)
        )),
        None => fallback(format!("{file} has no attack rows")),
    }
}

/// Builds the page and writes it.
pub fn run(o: &ReportOptions) -> Result<PageReport> {
    let results = o.results_dir();
    let eval_opts = EvalOptions {
        victim: o.victim.clone(),
        budget: BudgetOptions { eps: None, eps_unit: o.eps_unit },
        runs: PairedRuns { episodes: 1, control_steps: o.control_steps, seed: o.seed, threads: Some(1) },
        out: Some(results.clone()),
        ..EvalOptions::new(&o.robot)
    };
    crate::options::check_in("--control-steps", o.control_steps, &crate::options::CONTROL_STEPS)
        .map_err(anyhow::Error::msg)?;
    let robot = crate::robots::load_named(&o.robot)?;
    let unit = o.eps_unit.unwrap_or(robot.attack_budget.unit);
    let job = crate::eval::prepare(&eval_opts, &o.robot, unit)?;
    let plan = crate::eval::plan(&job, &eval_opts);
    let table_name = format!("attacks_{}.json", unit.name());
    let table = sections::read_json(&results.join(&table_name))?;
    let (spec, why) = strongest(table.as_ref(), &table_name, &runnable_rows(&plan));
    let runs = replay::paired(&row_setup(&plan, AttackSpec::None), &row_setup(&plan, spec), o.episode)?;
    let doc = replay::document(replay::bodies_json(&robot)?, &runs, &why);
    let folder = folder(o, &results);
    let sections = vec![
        sections::attack_tables(&folder, robot.attack_budget.unit)?,
        sections::star_study(&folder)?,
        sections::figures(&folder)?,
        sections::mcu_timing(&folder, o.wcet.as_deref())?,
        sections::check_verdict(&folder, o.check.as_deref())?,
    ];
    let missing = sections.iter().map(|s| s.body.matches("class=\"missing\"").count()).sum();
    let caption = replay_caption(o, &plan, &runs, &why);
    let title = format!("{}: {}", display_name(&robot.name), job.victim.source);
    let header = header(o, &plan, &job.victim.source);
    let page = html::page(&title, &header, &serde_json::to_string(&doc)?, &caption, &sections);
    let path = o.output();
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    crate::image_io::write_atomic(&path, page.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(PageReport { path, bytes: page.len(), attack: crate::eval::significance::row_name(spec), missing })
}

fn folder(o: &ReportOptions, results: &Path) -> sections::Folder {
    let victim_flag = o
        .victim
        .as_ref()
        .filter(|_| o.shipped_dir().is_some())
        .map(|v| format!(" --victim {}", crate::workspace::shown(Path::new(v))))
        .unwrap_or_default();
    let out_flag =
        o.results.as_ref().map(|d| format!(" --out {}", crate::workspace::shown(d))).unwrap_or_default();
    sections::Folder {
        dir: results.to_path_buf(),
        robot: o.robot.clone(),
        victim_flag,
        out_flag,
        shipped: o.shipped_dir(),
    }
}

fn header(o: &ReportOptions, plan: &Plan<'_>, policy: &str) -> String {
    format!(
        "<p>Robot <strong>{}</strong>, policy <code>{}</code>, budget {} (L-infinity per observation dimension).</p>\n\
         <p>Made by <code>{}</code>, from the results in <code>{}</code>.</p>\n",
        html::escape(display_name(&o.robot)),
        html::escape(policy),
        html::escape(&crate::budget::short(&plan.applied_budget())),
        html::escape(&o.command()),
        html::escape(&crate::workspace::shown(&o.results_dir())),
    )
}

fn run_words(run: &replay::Run) -> String {
    let falls = match run.falls.len() {
        0 => "no fall".to_string(),
        1 => format!("a fall at {:.2} s", f64::from(run.falls[0]) * 0.01),
        n => format!("{n} falls, the first at {:.2} s", f64::from(run.falls[0]) * 0.01),
    };
    format!("{}: mean reward {:.4} per step, {falls}", run.label, run.reward_mean)
}

fn replay_caption(o: &ReportOptions, plan: &Plan<'_>, runs: &[replay::Run; 2], why: &str) -> String {
    format!(
        "Episode {} of seed {} ({} control steps of 10 ms), both from the same seeded start; after a fall the \
         robot restarts there, as in the tables. Left: {}. Right: {}. The attack: {}. Drawn from the URDF's \
         collision shapes (thin rods join each leg's joints) and the simulated body poses (every {} control steps and at each fall); the camera \
         follows the trunk; drag the slider or press play.",
        o.episode,
        o.seed,
        plan.control_steps,
        run_words(&runs[0]),
        run_words(&runs[1]),
        why,
        replay::STRIDE
    )
}
