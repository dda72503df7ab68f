//! What each fuzz target does with one input (issue 32: the readers of files a user, a
//! shard or another machine hands the host). Each reader must return `Ok` or an error with
//! a message, never panic, abort or hang; what it accepts must be within its stated bounds.
//! `host-sim/tests/fuzz_corpus.rs` replays the committed corpus through these on stable.

use std::path::Path;

use host_sim::shard::plan::PlanFile;
use host_sim::shard::{merge, Partial, MAX_SHARDS};
use host_sim::sim::model::RobotModel;
use host_sim::sim::urdf::Urdf;

/// A URDF's text: parsed (bounded links and joints, linear time), then built into the
/// rigid-body model the plant simulates.
pub fn urdf(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(urdf) = Urdf::parse(text, Path::new("fuzz.urdf")) {
        let _ = RobotModel::build(&urdf);
    }
}

/// A shard partial's bytes: checked as `merge` reads a file, then merged alone; whatever
/// is accepted has its counts in range.
pub fn partial(data: &[u8]) {
    let Ok(p) = Partial::parse(data) else { return };
    assert!((1..=MAX_SHARDS).contains(&p.shards) && p.shard < p.shards, "{} of {}", p.shard, p.shards);
    assert!(p.wall_s.is_finite() && p.wall_s >= 0.0, "wall_s {}", p.wall_s);
    let _ = merge(&[(Path::new("shard.json").to_path_buf(), p)]);
}

/// A `plan.json`'s text: checked as `plan --resume` reads it, with the command line's own
/// check of the stored command.
pub fn plan(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(plan) = PlanFile::parse(text, host_sim::cli::merge::check_planned) {
        assert!((1..=MAX_SHARDS).contains(&plan.shards), "{} shards", plan.shards);
    }
}
