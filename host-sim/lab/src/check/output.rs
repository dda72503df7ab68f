//! The gate's reports: the terminal summary, JUnit XML, JSON, markdown, and the golden file.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::assertion::Assertion;
use super::{CheckOptions, CheckReport};

/// One line per assertion, then the count (and the changes against `--compare`).
pub fn terminal(r: &CheckReport) -> String {
    let mut s = format!(
        "host-sim check {} | {} | policy {} | {} episodes x {} control steps | seed {}\n",
        r.spec.file.display(),
        r.spec.robot,
        r.policy,
        r.spec.episodes,
        r.spec.control_steps,
        r.spec.seed
    );
    let width = r.assertions.iter().map(|a| a.name.len()).max().unwrap_or(0);
    for a in &r.assertions {
        let mark = if a.passed { "PASS" } else { "FAIL" };
        let _ = writeln!(s, "{mark}  {:<width$}  {:>22}  {}", a.name, a.shown, a.threshold);
        if !a.passed && !a.detail.is_empty() {
            let _ = writeln!(s, "      {}", a.detail);
        }
    }
    if let Some(changes) = &r.changes {
        let n = changes.iter().filter(|c| c.regression).count();
        let _ = writeln!(s, "against the baseline: {n} regression(s)");
        for c in changes.iter().filter(|c| c.regression) {
            let _ = writeln!(s, "  {}: {} -> {}", c.name, c.before, c.after);
        }
    }
    let _ = writeln!(
        s,
        "{} assertions: {} passed, {} failed ({:.1} s)",
        r.assertions.len(),
        r.assertions.len() - r.failures(),
        r.failures(),
        r.wall_s
    );
    s
}

fn xml_escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => s.push(c),
        }
    }
    s
}

/// JUnit XML: one `testsuite` per spec, one `testcase` per assertion, a `failure` element
/// for each that failed (the shape the JUnit XSD, GitLab, Jenkins and GitHub reporters read).
pub fn junit(r: &CheckReport) -> String {
    let e = |t: &str| xml_escape(t);
    let suite = format!("host-sim check {}", r.spec.robot);
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<testsuites name=\"host-sim check\" tests=\"{}\" failures=\"{}\" errors=\"0\" time=\"{:.3}\">",
        r.assertions.len(),
        r.failures(),
        r.wall_s
    );
    let _ = writeln!(
        s,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\" time=\"{:.3}\">",
        e(&suite),
        r.assertions.len(),
        r.failures(),
        r.wall_s
    );
    s += "    <properties>\n";
    for (name, value) in [
        ("spec", r.spec.file.display().to_string()),
        ("policy", r.policy.clone()),
        ("seed", r.spec.seed.to_string()),
        ("episodes", r.spec.episodes.to_string()),
        ("control_steps", r.spec.control_steps.to_string()),
    ] {
        let _ = writeln!(s, "      <property name=\"{}\" value=\"{}\"/>", e(name), e(&value));
    }
    s += "    </properties>\n";
    for a in &r.assertions {
        let _ = write!(
            s,
            "    <testcase name=\"{}\" classname=\"{}\" time=\"{:.3}\"",
            e(&a.name),
            e(&format!("check.{}", r.spec.robot)),
            a.seconds
        );
        if a.passed {
            s += "/>\n";
        } else {
            let message = format!("measured {}, threshold {}", a.shown, a.threshold);
            let _ = writeln!(
                s,
                ">\n      <failure message=\"{}\" type=\"threshold\">{}</failure>\n    </testcase>",
                e(&message),
                e(&format!("{message}\n{}", a.detail))
            );
        }
    }
    s += "  </testsuite>\n</testsuites>\n";
    s
}

/// The JSON report (also a `--compare` baseline).
pub fn json(r: &CheckReport) -> serde_json::Value {
    serde_json::json!({
        "spec": r.spec.file.display().to_string(),
        "robot": r.spec.robot,
        "policy": r.policy,
        "seed": r.spec.seed,
        "episodes": r.spec.episodes,
        "control_steps": r.spec.control_steps,
        "passed": r.failures() == 0,
        "failures": r.failures(),
        "wall_s": r.wall_s,
        "digests": r.digests,
        "assertions": r.assertions,
    })
}

/// A markdown summary for a pull-request comment: the table, regressions in bold.
pub fn markdown(r: &CheckReport) -> String {
    let verdict = if r.failures() == 0 { "passed" } else { "**FAILED**" };
    let mut s = format!(
        "### host-sim check `{}`: {verdict}\n\n{}: policy `{}`, {} paired episodes x {} control steps, seed {}. \
         {} of {} assertions passed in {:.1} s.\n\n",
        r.spec.file.display(),
        r.spec.robot,
        r.policy,
        r.spec.episodes,
        r.spec.control_steps,
        r.spec.seed,
        r.assertions.len() - r.failures(),
        r.assertions.len(),
        r.wall_s
    );
    let changes = r.changes.as_deref().unwrap_or(&[]);
    let with_baseline = r.changes.is_some();
    s += if with_baseline {
        "| | assertion | measured | threshold | baseline |\n|---|---|---|---|---|\n"
    } else {
        "| | assertion | measured | threshold |\n|---|---|---|---|\n"
    };
    for a in &r.assertions {
        let mark = if a.passed { "pass" } else { "**FAIL**" };
        let _ = write!(s, "| {mark} | `{}` | {} | {} |", a.name, a.shown, a.threshold);
        if with_baseline {
            let cell = match changes.iter().find(|c| c.name == a.name) {
                Some(c) if c.regression => format!("**{} (regression)**", c.before),
                Some(c) => c.before.clone(),
                None => "new".into(),
            };
            let _ = write!(s, " {cell} |");
        }
        s.push('\n');
    }
    let failed: Vec<&Assertion> = r.assertions.iter().filter(|a| !a.passed && !a.detail.is_empty()).collect();
    if !failed.is_empty() {
        s += "\n";
        for a in failed {
            let _ = writeln!(s, "- `{}`: {}", a.name, a.detail);
        }
    }
    s
}

fn write(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    crate::image_io::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `--junit`, `--json` and `--markdown`.
pub fn write_files(r: &CheckReport, o: &CheckOptions) -> Result<()> {
    if let Some(p) = &o.junit {
        write(p, &junit(r))?;
    }
    if let Some(p) = &o.json {
        write(p, &serde_json::to_string_pretty(&json(r))?)?;
    }
    if let Some(p) = &o.markdown {
        write(p, &markdown(r))?;
    }
    Ok(())
}

/// The golden file: the JSON report with every row's digest.
pub fn write_golden(r: &CheckReport) -> Result<()> {
    let mut doc = json(r);
    doc["note"] = "golden file of host-sim check: written by --update-golden; the determinism assertion compares `digests`".into();
    // Wall times change run to run: the golden file keeps only what is reproducible.
    doc["wall_s"] = serde_json::Value::Null;
    if let Some(list) = doc["assertions"].as_array_mut() {
        list.iter_mut().for_each(|a| a["seconds"] = 0.0.into());
    }
    write(&r.spec.golden, &serde_json::to_string_pretty(&doc)?)
}

/// A JSON report read back; `hint` ends the message when it cannot be read.
fn read_json(path: &Path, hint: &str) -> Result<serde_json::Value> {
    let text =
        crate::image_io::read_text(path).with_context(|| format!("reading {} ({hint})", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a host-sim check report", path.display()))
}

/// The row digests of a golden file.
pub fn read_golden_digests(path: &Path) -> Result<BTreeMap<String, String>> {
    let doc = read_json(path, "record it with --update-golden")?;
    serde_json::from_value(doc["digests"].clone())
        .with_context(|| format!("{}: field `digests` is not a map of row names to digests", path.display()))
}

/// The assertions of a report or golden file (`--compare`).
pub fn read_assertions(path: &Path) -> Result<Vec<Assertion>> {
    let doc = read_json(path, "--compare takes a report written by check --json, or a golden file")?;
    serde_json::from_value(doc["assertions"].clone())
        .with_context(|| format!("{}: field `assertions` is not a list of check assertions", path.display()))
}
