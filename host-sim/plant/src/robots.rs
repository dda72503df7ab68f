//! Robots by name: `robots/<name>/robot.toml` under the workspace root.

use std::path::{Path, PathBuf};

use crate::robot_config::{ConfigError, RobotConfig};

/// Why a robot name could not be resolved.
#[derive(Debug, thiserror::Error)]
pub enum RobotNameError {
    /// No such robot directory (or a name that is not a plain directory name).
    #[error("unknown robot '{name}' (available: {})", .available.join(", "))]
    Unknown {
        /// The name asked for.
        name: String,
        /// Robot directories found.
        available: Vec<String>,
    },
    /// The robot's `robot.toml` is unusable.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// The robots `--robot all` evaluates, in this order.
pub const ALL_ROBOTS: [&str; 2] = ["anymal", "aliengo"];

/// File name of a shipped victim in `robots/<robot>/`.
pub const VICTIM_FILE: &str = "victim.img";
/// File name of a shipped STAR mask in `robots/<robot>/`.
pub const MASK_FILE: &str = "mask.img";

static ROBOTS_DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// The folder holding the robot directories: `<workspace root>/robots`, unless
/// [`use_robots_dir`] chose another for this process.
pub fn robots_dir() -> PathBuf {
    ROBOTS_DIR.get().cloned().unwrap_or_else(|| crate::workspace::current().robots())
}

/// Makes every command of this process read robots (and their shipped artifacts) from `dir`
/// (`host-sim reproduce --retrain` evaluates the artifacts it has just trained). Set once;
/// returns false if another folder was set before.
pub fn use_robots_dir(dir: PathBuf) -> bool {
    ROBOTS_DIR.set(dir.clone()).is_ok() || ROBOTS_DIR.get() == Some(&dir)
}

/// Names of the robot directories (those with a `robot.toml`), sorted.
pub fn available(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("robot.toml").is_file())
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    names.sort();
    names
}

/// Loads `robots/<name>/robot.toml` from `dir`; `name` must be a plain directory name.
pub fn load_named_in(dir: &Path, name: &str) -> Result<RobotConfig, RobotNameError> {
    let plain = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let path = dir.join(name).join("robot.toml");
    // Only a robot.toml that is not there makes the name unknown: one that is there but is
    // no regular file (a FIFO, a folder) is refused by the reader, naming the file and why.
    if !plain || !path.exists() {
        return Err(RobotNameError::Unknown { name: name.to_string(), available: available(dir) });
    }
    Ok(RobotConfig::load(&path)?)
}

/// Loads a robot of the workspace by name (`anymal`, `aliengo`).
pub fn load_named(name: &str) -> Result<RobotConfig, RobotNameError> {
    load_named_in(&robots_dir(), name)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 32's campaign, defect J: a robot folder whose robot.toml is a FIFO is refused
    /// for that, at once, not reported as an unknown robot.
    #[test]
    fn a_robot_toml_that_is_no_regular_file_is_named_not_unknown() {
        let dir = std::env::temp_dir().join(format!("plant-robots-fifo-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("fifotoml")).unwrap();
        let fifo = dir.join("fifotoml/robot.toml");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()));
        let e = load_named_in(&dir, "fifotoml").unwrap_err().to_string();
        assert!(e.contains("robot.toml") && e.contains("not a regular file"), "{e}");
        assert!(!e.contains("unknown robot"), "{e}");
        let e = load_named_in(&dir, "absent").unwrap_err().to_string();
        assert!(e.contains("unknown robot 'absent'"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
