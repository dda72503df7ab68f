//! The per-step trace of a run as CSV: one row per control step of every episode.
//!
//! Columns: `episode, step, reward, forward_velocity` (m/s), `fallen` (0/1), `obs_0..obs_33`
//! (raw observation the control tick saw, in the firmware's order: height m, up axis,
//! joint angles rad, body linear velocity m/s, angular velocity rad/s, joint velocities
//! rad/s), `action_0..action_11` (network output, normalised units), `tau_0..tau_11`
//! (N m, last physics step), `pert_0..pert_33` (attack perturbation, normalised units),
//! `foot_<leg>` (0/1 ground contact, the robot's leg names). Floats are printed in Rust's
//! shortest round-trip form, so the file holds the exact bits.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::episode::{EpisodeResult, StepRecord};

/// The header line (no newline).
pub fn header(legs: &[String]) -> String {
    let mut h = String::from("episode,step,reward,forward_velocity,fallen");
    let groups = [("obs", 34), ("action", 12), ("tau", 12), ("pert", 34)];
    for (name, n) in groups {
        for i in 0..n {
            let _ = write!(h, ",{name}_{i}");
        }
    }
    for leg in legs {
        let _ = write!(h, ",foot_{leg}");
    }
    h
}

/// One row (no newline).
pub fn row(episode: usize, step: usize, r: &StepRecord) -> String {
    let mut s = format!("{episode},{step},{},{},{}", r.reward, r.forward_velocity, u8::from(r.fallen));
    let values = r.obs.as_array().iter().chain(&r.action.0).chain(&r.torques.0).chain(&r.perturbation.0);
    for v in values {
        let _ = write!(s, ",{v}");
    }
    for f in r.feet {
        let _ = write!(s, ",{}", u8::from(f));
    }
    s
}

/// Writes the trace of `episodes` (their records, in order) to `path`, atomically (a killed
/// run leaves no half trace).
pub fn write(path: &Path, legs: &[String], episodes: &[EpisodeResult]) -> std::io::Result<()> {
    crate::image_io::write_atomic_with(path, |out| {
        writeln!(out, "{}", header(legs))?;
        for (e, ep) in episodes.iter().enumerate() {
            for (k, rec) in ep.records.iter().enumerate() {
                writeln!(out, "{}", row(e, k, rec))?;
            }
        }
        Ok(())
    })
}
