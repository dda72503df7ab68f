//! What the machine was doing while a speed was measured: a trainer's manifest records it
//! beside every steps-per-second figure, so that a figure from a shared machine does not
//! read as the trainer's speed.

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
