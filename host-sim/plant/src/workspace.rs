//! Where the project's folders are: the checkout that holds `robots/` and `results/`, and
//! the folder for builds and scratch output.
//!
//! The front end names the workspace once, at start ([`init`]); library code reads it
//! through [`current`] and never derives it from its own build (no `CARGO_MANIFEST_DIR`).
//! Where nothing was named (a library user, a unit test), it is found at run time from the
//! current folder ([`Workspace::find_from`]).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A checkout's folders.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Workspace {
    root: PathBuf,
    target: PathBuf,
}

impl Workspace {
    /// The checkout at `root`, with builds and scratch output in `root/target`.
    pub fn at(root: impl Into<PathBuf>) -> Self {
        let root = root.into();
        Self { target: root.join("target"), root }
    }

    /// The same checkout with builds and scratch output in `target` (`CARGO_TARGET_DIR`).
    pub fn with_target(self, target: impl Into<PathBuf>) -> Self {
        Self { target: target.into(), ..self }
    }

    /// The nearest folder at or above `start` that is a checkout (it holds `Cargo.toml` and
    /// a `robots/` folder).
    pub fn find_from(start: &Path) -> Option<Self> {
        start.ancestors().find(|d| d.join("Cargo.toml").is_file() && d.join("robots").is_dir()).map(Self::at)
    }

    /// The checkout's root.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The robot directories' folder, `robots/`.
    pub fn robots(&self) -> PathBuf {
        self.root.join("robots")
    }

    /// The shipped results' folder, `results/`.
    pub fn results(&self) -> PathBuf {
        self.root.join("results")
    }

    /// The folder for builds and scratch output.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// A scratch folder for `what` (the board builds, shard partials) in [`Self::target`].
    pub fn scratch(&self, what: &str) -> PathBuf {
        self.target.join(what)
    }
}

static CURRENT: OnceLock<Workspace> = OnceLock::new();

/// Names this process's workspace (the front end does, before any command). Set once;
/// returns false if another was named (or found) before.
pub fn init(workspace: Workspace) -> bool {
    CURRENT.set(workspace.clone()).is_ok() || CURRENT.get() == Some(&workspace)
}

/// This process's workspace: the one [`init`] named, else the checkout around the current
/// folder, else the current folder itself.
pub fn current() -> &'static Workspace {
    CURRENT.get_or_init(|| {
        let here = std::env::current_dir().unwrap_or_default();
        Workspace::find_from(&here).unwrap_or_else(|| Workspace::at(here))
    })
}

/// The workspace root ([`current`]'s).
pub fn root() -> PathBuf {
    current().root().to_path_buf()
}

/// A path as reports show it: relative to the workspace root when inside it.
pub fn shown(path: &Path) -> String {
    path.strip_prefix(current().root()).unwrap_or(path).display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkout_is_found_from_any_folder_inside_it_and_not_from_outside() {
        let top = std::env::temp_dir().join(format!("workspace-find-{}", std::process::id()));
        let deep = top.join("checkout/host-sim/lab/src");
        std::fs::create_dir_all(&deep).unwrap();
        std::fs::create_dir_all(top.join("checkout/robots")).unwrap();
        assert_eq!(Workspace::find_from(&deep), None, "no Cargo.toml yet");
        std::fs::write(top.join("checkout/Cargo.toml"), "").unwrap();
        let found = Workspace::find_from(&deep).unwrap();
        assert_eq!(found.root(), top.join("checkout"));
        assert_eq!(found.target(), top.join("checkout/target"));
        assert_eq!(found.scratch("shards"), top.join("checkout/target/shards"));
        assert_eq!(Workspace::find_from(&top), None);
        let moved = found.with_target(top.join("elsewhere"));
        assert_eq!(moved.scratch("board-qemu"), top.join("elsewhere/board-qemu"));
        assert_eq!(moved.robots(), top.join("checkout/robots"));
        std::fs::remove_dir_all(&top).unwrap();
    }
}
