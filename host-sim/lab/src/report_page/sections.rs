//! The page's sections from what the other commands wrote into the policy's results folder:
//! the attack tables (with the shipped victim's beside a user's policy; the paper's are in
//! the tables' own markdown), the STAR study, the figures, the MCU timing (`wcet --json`)
//! and the `check` verdict (`check --json`). What is missing is said, with the command that
//! makes it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use firmware::attack::BudgetUnit;
use serde_json::Value;

use super::html::{escape, figure, inline, markdown, missing, table, Section};

/// Where the page's inputs are and how to name them in commands.
pub struct Folder {
    /// The policy's results folder.
    pub dir: PathBuf,
    /// The robot.
    pub robot: String,
    /// `" --victim X"` for a user's policy, empty for the shipped victim.
    pub victim_flag: String,
    /// `" --out DIR"` when the folder is not the policy's default, else empty.
    pub out_flag: String,
    /// The shipped victim's results folder, for a user's policy (`None` for the shipped one).
    pub shipped: Option<PathBuf>,
}

/// A figure the page embeds when the folder has it.
struct FigureSpec {
    file: &'static str,
    title: &'static str,
    /// The command's name and whether it takes `--victim` (else it draws the shipped victim).
    command: &'static str,
    takes_victim: bool,
    extra: &'static str,
}

const FIGURES: [FigureSpec; 5] = [
    FigureSpec {
        file: "heatmap.png",
        title: "Perturbation size per observation dimension over time, STAR beside DI2-FGSM",
        command: "heatmap",
        takes_victim: true,
        extra: "",
    },
    FigureSpec {
        file: "motion.png",
        title: "Side views every 0.1 s, no attack vs STAR",
        command: "motion",
        takes_victim: false,
        extra: "",
    },
    FigureSpec {
        file: "motion_fall.png",
        title: "Side views at 4x the budget, the first episode in which STAR topples the robot",
        command: "motion",
        takes_victim: false,
        extra: " --eps EPS --find-fall 20 --file motion_fall.png",
    },
    FigureSpec {
        file: "sweep.png",
        title: "Reward, velocity and falls against eps",
        command: "sweep",
        takes_victim: false,
        extra: "",
    },
    FigureSpec {
        file: "certify.png",
        title: "Certified action bounds along a clean episode",
        command: "certify",
        takes_victim: true,
        extra: "",
    },
];

/// The files of the results folder the page reads (for the path check).
pub const READ: [&str; 10] = [
    "attacks_raw.md",
    "attacks_raw.json",
    "attacks_normalised.md",
    "attacks_normalised.json",
    "star_study.md",
    "heatmap.png",
    "motion.png",
    "motion_fall.png",
    "sweep.png",
    "certify.png",
];

/// The MCU timing report the page reads (`wcet --json`).
pub const WCET_FILE: &str = "wcet.json";

/// The check report the page reads (`check --json`).
pub const CHECK_FILE: &str = "check.json";

impl Folder {
    fn command(&self, name: &str, takes_victim: bool) -> String {
        let victim = if takes_victim {
            self.victim_flag.replace("--victim", victim_flag_of(name))
        } else {
            String::new()
        };
        format!("host-sim {name} --robot {}{victim}{}", self.robot, self.out_flag)
    }

    fn read_text(&self, name: &str) -> Result<Option<String>> {
        read_opt(&self.dir.join(name))
    }
}

/// The flag a command takes its policy with.
fn victim_flag_of(command: &str) -> &'static str {
    match command {
        "certify" | "plant" => "--policy",
        _ => "--victim",
    }
}

/// The file's text, `None` when it does not exist; any other failure is an error naming it.
pub fn read_opt(path: &Path) -> Result<Option<String>> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// The file's JSON, `None` when it does not exist.
pub fn read_json(path: &Path) -> Result<Option<Value>> {
    read_opt(path)?
        .map(|t| serde_json::from_str(&t).with_context(|| format!("{}: not JSON", path.display())))
        .transpose()
}

fn cell_f(v: &Value, digits: usize) -> String {
    v.as_f64().map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

fn steps_cell(row: &Value) -> String {
    row["steps"].as_u64().map_or_else(|| "-".into(), |n| n.to_string())
}

/// This policy's rows beside the shipped victim's, matched by attack and steps.
fn beside_shipped(mine: &Value, shipped: &Value) -> String {
    let empty = Vec::new();
    let theirs = shipped["rows"].as_array().unwrap_or(&empty);
    let header = [
        "Method",
        "Steps",
        "Reward, this policy",
        "Drop (%), this policy",
        "Reward, shipped victim",
        "Drop (%), shipped victim",
        "Fall rate (%), this policy",
        "Fall rate (%), shipped victim",
    ]
    .map(String::from);
    let rows: Vec<Vec<String>> = mine["rows"]
        .as_array()
        .unwrap_or(&empty)
        .iter()
        .map(|r| {
            let other = theirs.iter().find(|o| o["attack"] == r["attack"] && o["steps"] == r["steps"]);
            let of =
                |o: Option<&Value>, key: &str, d: usize| o.map_or_else(|| "-".into(), |o| cell_f(&o[key], d));
            vec![
                escape(r["method"].as_str().unwrap_or("?")),
                steps_cell(r),
                cell_f(&r["reward_mean"], 4),
                cell_f(&r["reward_drop_pct"], 1),
                of(other, "reward_mean", 4),
                of(other, "reward_drop_pct", 1),
                cell_f(&r["fall_rate_pct_mean"], 2),
                of(other, "fall_rate_pct_mean", 2),
            ]
        })
        .collect();
    table(&header, &rows)
}

/// The attack tables, both units, the robot's default first.
pub fn attack_tables(f: &Folder, first: BudgetUnit) -> Result<Section> {
    let mut body = String::new();
    let units = std::iter::once(first).chain(BudgetUnit::ALL.into_iter().filter(|u| *u != first));
    for unit in units {
        let stem = format!("attacks_{}", unit.name());
        match f.read_text(&format!("{stem}.md"))? {
            Some(md) => body.push_str(&markdown(&md)),
            None => body.push_str(&missing(
                &format!("the attack table in {} units (`{stem}.md`)", unit.name()),
                &format!("{} --eps-unit {}", f.command("eval", true), unit.name()),
            )),
        }
        let Some(shipped_dir) = &f.shipped else { continue };
        let mine = read_json(&f.dir.join(format!("{stem}.json")))?;
        let theirs = read_json(&shipped_dir.join(format!("{stem}.json")))?;
        if let (Some(mine), Some(theirs)) = (mine, theirs) {
            body.push_str(&format!("<h4>Beside the shipped victim ({} units)</h4>\n", unit.name()));
            body.push_str(&beside_shipped(&mine, &theirs));
        }
    }
    Ok(Section { id: "attacks", title: "Attack tables".into(), body })
}

/// The STAR study.
pub fn star_study(f: &Folder) -> Result<Section> {
    let body = match f.read_text("star_study.md")? {
        Some(md) => markdown(&md),
        None => missing("the STAR study (`star_study.md`)", &f.command("star-study", true)),
    };
    Ok(Section { id: "star-study", title: "STAR study".into(), body })
}

/// The figures the folder has; the others named with their commands.
pub fn figures(f: &Folder) -> Result<Section> {
    let mut body = String::new();
    let mut shipped_only = Vec::new();
    for spec in &FIGURES {
        let path = f.dir.join(spec.file);
        match std::fs::read(&path) {
            Ok(png) => {
                body.push_str(&figure(&png, spec.title, &format!("{} (`{}`).", spec.title, spec.file)))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if f.shipped.is_some() && !spec.takes_victim {
                    shipped_only.push(format!("`{}` (`host-sim {}`)", spec.file, spec.command));
                } else {
                    let what = format!("{} (`{}`)", spec.title.to_lowercase(), spec.file);
                    body.push_str(&missing(
                        &what,
                        &format!("{}{}", f.command(spec.command, spec.takes_victim), spec.extra),
                    ));
                }
            }
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }
    if !shipped_only.is_empty() {
        body.push_str(&format!(
            "<p class=\"missing\">{} draw the shipped victims only; the replay above shows this policy.</p>\n",
            inline(&shipped_only.join(", "))
        ));
    }
    Ok(Section { id: "figures", title: "Figures".into(), body })
}

fn wcet_table(w: &Value) -> String {
    let mut s = format!(
        "<p>{}: flash {} B (weights {} B), RAM {} B incl. stack peak {} B.</p>\n",
        escape(w["target"].as_str().unwrap_or("?")),
        w["flash_bytes"],
        w["weights_bytes"],
        w["ram_bytes"],
        w["stack_peak_bytes"]
    );
    let header = [
        "configuration",
        "worst instructions",
        "time (us)",
        "share of 10 ms (%)",
        "fits 10 ms",
        "fits 2.5 ms",
    ]
    .map(String::from);
    let yes =
        |v: &Value| if v.as_bool() == Some(true) { "yes".to_string() } else { "<strong>no</strong>".into() };
    let rows: Vec<Vec<String>> = w["rows"]
        .as_array()
        .map(Vec::as_slice)
        .unwrap_or_default()
        .iter()
        .map(|r| {
            vec![
                escape(r["config"].as_str().unwrap_or("?")),
                r["worst_instructions"].to_string(),
                cell_f(&r["est_time_us"], 0),
                r["budget_share"].as_f64().map_or_else(|| "-".into(), |x| format!("{:.1}", 100.0 * x)),
                yes(&r["fits"]),
                yes(&r["fits_2_5_ms"]),
            ]
        })
        .collect();
    s.push_str(&table(&header, &rows));
    s
}

/// The MCU timing from `wcet --json` (in the results folder, or `wcet` given).
pub fn mcu_timing(f: &Folder, wcet: Option<&Path>) -> Result<Section> {
    let path = wcet.map_or_else(|| f.dir.join(WCET_FILE), Path::to_path_buf);
    let policy = f.victim_flag.replace("--victim", "--policy");
    let body = match read_json(&path)? {
        Some(w) => wcet_table(&w),
        None => missing(
            &format!("the MCU timing (`{}`)", crate::workspace::shown(&path)),
            &format!("host-sim wcet{policy} --json {}", crate::workspace::shown(&path)),
        ),
    };
    Ok(Section { id: "mcu", title: "MCU timing".into(), body })
}

fn check_body(c: &Value) -> String {
    let passed = c["passed"].as_bool() == Some(true);
    let verdict =
        if passed { "<span class=\"pass\">passed</span>" } else { "<span class=\"fail\">FAILED</span>" };
    let mut s = format!(
        "<p>Verdict: {verdict}, spec <code>{}</code>, policy <code>{}</code>, {} failure(s).</p>\n",
        escape(c["spec"].as_str().unwrap_or("?")),
        escape(c["policy"].as_str().unwrap_or("?")),
        c["failures"]
    );
    let header = ["", "assertion", "measured", "threshold"].map(String::from);
    let rows: Vec<Vec<String>> = c["assertions"]
        .as_array()
        .map(Vec::as_slice)
        .unwrap_or_default()
        .iter()
        .map(|a| {
            let mark = if a["passed"].as_bool() == Some(true) { "pass" } else { "<strong>FAIL</strong>" };
            let text = |k: &str| escape(&a[k].as_str().map_or_else(|| a[k].to_string(), str::to_string));
            vec![mark.into(), format!("<code>{}</code>", text("name")), text("shown"), text("threshold")]
        })
        .collect();
    s.push_str(&table(&header, &rows));
    s
}

/// The `check` verdict from `check --json` (in the results folder, or `check` given).
pub fn check_verdict(f: &Folder, check: Option<&Path>) -> Result<Section> {
    let path = check.map_or_else(|| f.dir.join(CHECK_FILE), Path::to_path_buf);
    let body = match read_json(&path)? {
        Some(c) => check_body(&c),
        None => missing(
            &format!("the `check` verdict (`{}`)", crate::workspace::shown(&path)),
            &format!("host-sim check SPEC.toml --json {}", crate::workspace::shown(&path)),
        ),
    };
    Ok(Section { id: "check", title: "The check verdict".into(), body })
}
