//! A lock on an output folder a trainer is writing (issue 32, class 5): a second trainer
//! given the same `--out` while the first runs is refused at once, with the folder and the
//! holder named, instead of both writing every file and the last one winning.
//!
//! The lock is an advisory `flock` ([`std::fs::File::try_lock`]) on `DIR/.lock`, held for as
//! long as the [`OutLock`] lives. The kernel drops it when its holder exits, however it exits
//! (`kill -9` included), so a lock file left by a dead process never blocks: the next trainer
//! locks it and writes its own holder line. The file itself is removed on drop while it is
//! still locked; a taker checks that the file it locked is still the one at `DIR/.lock` (same
//! device and inode) and tries again otherwise, so a removal never lets two holders in.
//!
//! The holder line (`pid N host H`) is for the error message only; the lock is the `flock`.
//! On file systems without `flock` support the error says so rather than training unlocked.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// The lock file's name inside the output folder.
pub const LOCK_FILE: &str = ".lock";

/// A held lock on an output folder; released (and its file removed) on drop.
#[derive(Debug)]
pub struct OutLock {
    file: File,
    path: PathBuf,
}

impl OutLock {
    /// The lock file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Removed while still locked: a waiting taker then finds its file gone and retries.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// This machine's host name, for the holder line (`?` where it cannot be read).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "?".into())
}

/// Whether `file` is the file now at `path` (it was not removed or replaced after opening).
#[cfg(unix)]
fn still_there(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn still_there(_file: &File, path: &Path) -> bool {
    path.is_file()
}

/// Creates `dir` (and its parents) if needed and locks it for this process: refused at once,
/// naming the folder and the holder, when another process holds it.
pub fn lock(dir: &Path) -> Result<OutLock> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(LOCK_FILE);
    // A few tries: each failure of `still_there` means a holder removed the file in between.
    for _ in 0..16 {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("opening the output lock {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.take(256).read_to_string(&mut holder);
                let holder = holder.trim();
                let holder = if holder.is_empty() { "another process (no holder line yet)" } else { holder };
                bail!(
                    "output folder {} is in use by {holder} (lock {}); wait for it to finish or give another --out",
                    dir.display(),
                    path.display()
                );
            }
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| {
                    format!(
                        "locking the output folder {} ({}): this file system may not support locks",
                        dir.display(),
                        path.display()
                    )
                });
            }
        }
        if !still_there(&file, &path) {
            continue;
        }
        let line = format!("pid {} host {}\n", std::process::id(), host_name());
        file.set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)))
            .and_then(|_| file.write_all(line.as_bytes()))
            .with_context(|| format!("writing the output lock {}", path.display()))?;
        return Ok(OutLock { file, path });
    }
    bail!("could not lock the output folder {}: {} kept being replaced", dir.display(), path.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("host-sim-out-lock-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_lock_is_refused_and_a_dropped_one_frees_the_folder() {
        let d = dir("twice");
        let first = lock(&d).unwrap();
        assert!(first.path().is_file());
        // flock is per open file: a second open in this process conflicts like another process.
        let err = format!("{:#}", lock(&d).unwrap_err());
        assert!(err.contains(&d.display().to_string()), "{err}");
        assert!(err.contains(&format!("pid {}", std::process::id())), "{err}");
        assert!(err.contains("host "), "{err}");
        drop(first);
        assert!(!d.join(LOCK_FILE).exists());
        let again = lock(&d).unwrap();
        drop(again);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_lock_file_left_by_a_dead_process_does_not_block() {
        let d = dir("stale");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(LOCK_FILE), "pid 4294967 host gone\n").unwrap();
        let held = lock(&d).unwrap();
        let line = std::fs::read_to_string(held.path()).unwrap();
        assert_eq!(line, format!("pid {} host {}\n", std::process::id(), host_name()));
        drop(held);
        let _ = std::fs::remove_dir_all(&d);
    }
}
