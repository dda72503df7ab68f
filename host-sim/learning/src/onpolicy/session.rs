//! A training session, the same for every learner: iterate to the target with a progress
//! line each, checkpoint and curve (CSV and figure) when due and at the end, then the
//! trained weights image, the manifest (JSON) and the report (the iterations' lines and
//! what was written). A learner says how it steps, saves, draws and exports
//! ([`Learner`]); [`Session::train`] runs it.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use super::curves::{write_csv, CurveRow};
use crate::ppo::PpoError;
use crate::trainer_run::TrainerRun;

/// What a session reads of a learner's state: how far it is, and its curve.
pub trait Progress {
    /// One row of the learning curve.
    type Row: CurveRow;
    /// Iterations done.
    fn iteration(&self) -> u64;
    /// The learning curve so far.
    fn history(&self) -> &[Self::Row];
}

/// One row of a learner's curve.
pub type RowOf<L> = <<L as Learner>::State as Progress>::Row;

/// What a learner gives the session.
pub trait Learner {
    /// Its training state (all of it checkpointed).
    type State: Progress;
    /// The progress line of one row.
    fn line(row: &RowOf<Self>) -> String;
    /// Runs one iteration and returns its progress line.
    fn step(&mut self, state: &mut Self::State) -> Result<String>;
    /// Writes `state`'s checkpoint to `path` atomically.
    fn save(path: &Path, state: &Self::State) -> Result<(), PpoError>;
    /// Redraws the curve's figure from its CSV (failures are logged, not fatal).
    fn refresh_figure(&self, csv: &Path, state: &Self::State);
    /// Writes the trained weights image into `out`; returns its file name.
    fn write_image(&self, out: &Path, state: &Self::State) -> Result<String>;
    /// The run's manifest, `session_s` seconds into this session.
    fn manifest(&self, state: &Self::State, session_s: f64) -> serde_json::Value;
}

/// Where and how long a session trains.
pub struct Session<'a> {
    /// Checkpoint period, threads, progress bar.
    pub run: &'a TrainerRun,
    /// The output folder.
    pub out: &'a Path,
    /// Total iterations to reach.
    pub iterations: u64,
    /// When the session started (for the manifest's session time).
    pub started: Instant,
}

impl Session<'_> {
    /// Trains `state` with `learner` to the target; returns the report.
    pub fn train<L: Learner>(&self, learner: &mut L, state: &mut L::State) -> Result<String> {
        let mut both = (state, learner);
        self.run.drive(
            &mut both,
            self.iterations,
            |(s, _)| s.iteration(),
            |(s, l)| l.step(s),
            |(s, l)| self.save_progress(*l, s),
        )?;
        let (state, learner) = both;
        self.save_progress(learner, state)?;
        let image = learner.write_image(self.out, state)?;
        write_json(
            &self.out.join("manifest.json"),
            &learner.manifest(state, self.started.elapsed().as_secs_f64()),
        )?;
        let mut report: String = state.history().iter().map(|r| L::line(r) + "\n").collect();
        report.push_str(&format!(
            "wrote {}/{{checkpoint.bin,curve.csv,{image},manifest.json}}\n",
            self.out.display()
        ));
        Ok(report)
    }

    /// The checkpoint, the curve's CSV and its figure.
    fn save_progress<L: Learner>(&self, learner: &L, state: &L::State) -> Result<()> {
        L::save(&self.out.join("checkpoint.bin"), state)?;
        let csv = self.out.join("curve.csv");
        write_csv(&csv, state.history())?;
        learner.refresh_figure(&csv, state);
        Ok(())
    }
}

/// Writes `doc` as pretty JSON, atomically.
pub fn write_json(path: &Path, doc: &serde_json::Value) -> Result<()> {
    plant::image_io::write_atomic(path, serde_json::to_string_pretty(doc)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// An f32 as the shortest decimal that reads back to it (0.2, not 0.20000000298023224).
pub fn num(x: f32) -> serde_json::Value {
    format!("{x}").parse::<f64>().map(serde_json::Value::from).unwrap_or(serde_json::Value::Null)
}

/// The manifest entries every trainer records: the command line it was given (its
/// options' `command_line`, which the front end fills in; the library reads no argv), the
/// robot, the wall times, the checkpoint resumed from, the threads and the machine; merged
/// into `doc` (an object).
pub fn with_session_record(
    mut doc: serde_json::Value,
    command_line: &str,
    robot: &str,
    start: Start<'_>,
    (train_wall_s, session_s): (f64, f64),
) -> serde_json::Value {
    let threads = rayon::current_num_threads();
    let record = serde_json::json!({
        "command": command_line,
        "robot": robot,
        "train_wall_s": train_wall_s,
        "this_session_wall_s": session_s,
        "threads": threads,
        "machine": plant::machine::record(threads),
    });
    if let Some(d) = doc.as_object_mut() {
        for part in [record, start.record()] {
            if let serde_json::Value::Object(r) = part {
                d.extend(r);
            }
        }
    }
    doc
}

/// Where an attacker's run starts: afresh from its seed, from a checkpoint of its own run
/// against the same victim (resumed exactly), or from a checkpoint trained against another
/// victim (adapted: a fresh run against this victim, with that checkpoint's settings and
/// networks as its starting point).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Start<'a> {
    /// Weights from the seed.
    #[default]
    Fresh,
    /// Continue this checkpoint's run (all optimiser and RNG state; same victim required).
    Resume(&'a Path),
    /// A fresh run whose networks and settings come from this checkpoint, trained against
    /// any victim: what an attacker who knows the defended victim starts from. Adam's
    /// moments, the RNGs, the iteration count and the curve start anew.
    Adapt(&'a Path),
}

impl<'a> Start<'a> {
    /// From a trainer's `resume` and `adapt_from` options; both at once is refused.
    pub fn of(resume: Option<&'a Path>, adapt_from: Option<&'a Path>) -> anyhow::Result<Self> {
        match (resume, adapt_from) {
            (Some(_), Some(_)) => anyhow::bail!("--resume and --adapt-from exclude each other"),
            (Some(p), None) => Ok(Self::Resume(p)),
            (None, Some(p)) => Ok(Self::Adapt(p)),
            (None, None) => Ok(Self::Fresh),
        }
    }

    /// A run that resumes `checkpoint` if given, else a fresh one (the trainers without
    /// `--adapt-from`).
    pub fn resuming(checkpoint: Option<&'a Path>) -> Self {
        checkpoint.map_or(Self::Fresh, Self::Resume)
    }

    /// The checkpoint read, if any.
    pub fn checkpoint(self) -> Option<&'a Path> {
        match self {
            Self::Fresh => None,
            Self::Resume(p) | Self::Adapt(p) => Some(p),
        }
    }

    /// The manifest's record of it: `resumed_from` and `adapted_from`, each a path or null.
    pub fn record(self) -> serde_json::Value {
        let shown = |p: &Path| p.display().to_string();
        serde_json::json!({
            "resumed_from": match self { Self::Resume(p) => Some(shown(p)), _ => None },
            "adapted_from": match self { Self::Adapt(p) => Some(shown(p)), _ => None },
        })
    }
}
