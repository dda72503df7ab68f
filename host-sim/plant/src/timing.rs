//! Wall times: what changes from one run of the same command to the next. Commands print
//! them and write them to an ignored `STEM.timing.json` beside their outputs (`.gitignore`:
//! `*.timing.json`), never into the tracked outputs, which hold the same bytes for the same
//! inputs whatever the machine, its load or its thread count.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// `DIR/STEM.timing.json`.
pub fn path(dir: &Path, stem: &str) -> PathBuf {
    dir.join(format!("{stem}.timing.json"))
}

/// Writes `{"wall_s": .., "threads": ..}` to [`path`]`(dir, stem)`: `wall_s` in seconds.
pub fn write(dir: &Path, stem: &str, wall_s: f64, threads: usize) -> anyhow::Result<()> {
    let file = path(dir, stem);
    let doc = serde_json::json!({ "wall_s": wall_s, "threads": threads });
    crate::image_io::write_atomic(&file, format!("{doc:#}\n").as_bytes())
        .with_context(|| format!("writing {}", file.display()))
}
