//! The fuzz targets' bodies (`targets.rs`, shared with `host-sim/tests/fuzz_corpus.rs`).

#[path = "../targets.rs"]
mod targets;

pub use targets::*;
