//! What several integration tests share.

use std::process::{Child, Output};
use std::time::{Duration, Instant};

/// Waits for `child` at most `limit` and returns its output; past that, kills it and fails
/// the test naming `what`, so a command that blocks fails its test instead of hanging CI.
pub fn output_within(mut child: Child, limit: Duration, what: &str) -> Output {
    let started = Instant::now();
    while child.try_wait().unwrap_or_else(|e| panic!("{e}")).is_none() {
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not end in {} s", limit.as_secs());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap_or_else(|e| panic!("{e}"))
}
