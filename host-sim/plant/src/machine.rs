//! What the machine was and was doing: a trainer's manifest records the load beside every
//! steps-per-second figure, so that a figure from a shared machine does not read as the
//! trainer's speed; generated reports say when, from which commit and on what machine they
//! were made.

/// The 1-minute load average (`/proc/loadavg`), where the system has one.
pub fn load_average_1m() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

/// `{"threads", "cpus", "load_average_1m", "shared"}` for a run on `threads` worker threads:
/// `shared` is true when the load average (taken now, at the end of the run) exceeds the
/// run's own threads by more than half a core, i.e. other work was competing for the cores;
/// null when the load is unknown.
pub fn record(threads: usize) -> serde_json::Value {
    let cpus = std::thread::available_parallelism().map_or(0, usize::from);
    let load = load_average_1m();
    serde_json::json!({
        "threads": threads,
        "cpus": cpus,
        "load_average_1m": load,
        "shared": load.map(|l| l > threads as f64 + 0.5),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_record_names_its_threads_and_a_consistent_verdict() {
        let r = super::record(3);
        assert_eq!(r["threads"], 3);
        match r["load_average_1m"].as_f64() {
            Some(l) => assert_eq!(r["shared"].as_bool(), Some(l > 3.5)),
            None => assert!(r["shared"].is_null()),
        }
    }
}

/// The CPU model (`/proc/cpuinfo`'s first `model name`), where the system says.
pub fn cpu_model() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("model name"))?;
    Some(line.split_once(':')?.1.trim().to_string())
}

/// Today's date in UTC, `YYYY-MM-DD`, from the system clock (the civil-from-days algorithm
/// of H. Hinnant; no time-zone database).
pub fn utc_date() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    civil_date(secs / 86_400)
}

/// `YYYY-MM-DD` of day `days` since 1970-01-01.
fn civil_date(days: u64) -> String {
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The checkout's commit (`git rev-parse --short HEAD` in `root`, git found on PATH) and
/// whether tracked files differ from it; `None` outside a git checkout or without git.
pub fn git_commit(root: &std::path::Path) -> Option<(String, bool)> {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
    };
    let head = String::from_utf8(run(&["rev-parse", "--short", "HEAD"])?.stdout).ok()?.trim().to_string();
    let dirty = run(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|o| !o.stdout.is_empty());
    Some((head, dirty))
}

/// One sentence for a generated report: when, from which commit, on what machine.
pub fn provenance_line(root: &std::path::Path) -> String {
    let commit = match git_commit(root) {
        Some((c, false)) => format!("commit {c}"),
        Some((c, true)) => format!("commit {c} with uncommitted changes"),
        None => "an unknown commit (no git checkout)".into(),
    };
    let cpus = std::thread::available_parallelism().map_or(0, usize::from);
    let cpu = cpu_model().map_or_else(String::new, |m| format!(", {m}"));
    format!("Made on {} (UTC) from {commit}, on a machine with {cpus} cores{cpu}.", utc_date())
}

#[cfg(test)]
mod date_tests {
    #[test]
    fn civil_dates_of_known_days() {
        assert_eq!(super::civil_date(0), "1970-01-01");
        assert_eq!(super::civil_date(11_016), "2000-02-29");
        assert_eq!(super::civil_date(20_809), "2026-12-22");
        assert_eq!(super::utc_date().len(), 10);
    }
}
