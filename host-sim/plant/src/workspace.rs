//! Where the project's folders are: the workspace root, found from this crate's manifest
//! (host-sim/plant), so that commands find `robots/`, `results/` and `target/` from any
//! working folder.

use std::path::{Path, PathBuf};

/// The workspace root (the parent of this crate's parent folder, host-sim).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2).map(Path::to_path_buf).unwrap_or_default()
}

/// A path as reports show it: relative to the workspace root when inside it.
pub fn shown(path: &Path) -> String {
    let root = root();
    path.strip_prefix(&root).unwrap_or(path).display().to_string()
}
