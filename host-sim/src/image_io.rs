//! Weights image files on the host: read into 4-byte aligned memory (the firmware parser
//! views the body in place) and written atomically (temp file + rename); every file the
//! commands write goes through [`write_atomic`] or [`write_atomic_with`].

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use firmware::image::{self, Image, ImageBody, ImageError, RobotId};

/// Why an image file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// Reading or writing failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, not chained: printed once).
        cause: std::io::Error,
    },
    /// The bytes are not a valid image of the expected kind.
    #[error("{path}: {cause}")]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, not chained: printed once).
        cause: ImageError,
    },
}

/// The bytes of an image file, starting on a 4-byte boundary.
#[derive(Clone, Debug)]
pub struct ImageBytes {
    raw: Vec<u8>,
    offset: usize,
    len: usize,
    path: PathBuf,
}

impl ImageBytes {
    /// Copies `bytes` into aligned storage (`path` names them in errors).
    pub fn from_bytes(bytes: &[u8], path: impl Into<PathBuf>) -> Self {
        let mut raw = vec![0u8; bytes.len() + 3];
        let offset = raw.as_ptr().align_offset(4);
        raw[offset..offset + bytes.len()].copy_from_slice(bytes);
        Self { raw, offset, len: bytes.len(), path: path.into() }
    }

    /// Reads a file.
    pub fn read(path: &Path) -> Result<Self, ImageFileError> {
        let bytes = fs::read(path).map_err(|cause| ImageFileError::Io { path: path.into(), cause })?;
        Ok(Self::from_bytes(&bytes, path))
    }

    /// The aligned bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.raw[self.offset..self.offset + self.len]
    }

    /// Parses the image as a `B`.
    pub fn parse<B: ImageBody>(&self) -> Result<Image<'_, B>, ImageFileError> {
        image::parse(self.bytes()).map_err(|cause| ImageFileError::Image { path: self.path.clone(), cause })
    }
}

/// Encodes `body` as an image.
pub fn encode<B: ImageBody>(robot: RobotId, body: &B) -> Vec<u8> {
    let mut out = vec![0u8; B::IMAGE_LEN];
    // The buffer has exactly the needed length, so writing cannot fail.
    let n = image::write(robot, body, &mut out).unwrap_or(0);
    out.truncate(n);
    out
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, synced, then renamed
/// (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    write_atomic_with(path, |out| out.write_all(bytes))
}

/// Writes `path` atomically through `fill`: into a temporary file beside it,
/// `.NAME.tmp-PID-N` (hidden, named after the target and the writing process), synced, then
/// renamed over `path`; on an error the temporary file is removed. A process killed
/// mid-write leaves its temporary file behind: the next atomic write into the same folder
/// removes every such file whose process is gone (and those of the older `NAME.PID.tmp`
/// naming for the same target).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<fs::File>) -> std::io::Result<()>,
) -> Result<(), std::io::Error> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{}: not a file path", path.display()))
    })?;
    remove_stale_temps(&dir, &name.to_string_lossy());
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{}{TEMP_MARK}{}-{n}", name.to_string_lossy(), std::process::id()));
    let written = (|| {
        let mut out = std::io::BufWriter::new(fs::File::create(&tmp)?);
        fill(&mut out)?;
        out.into_inner().map_err(std::io::IntoInnerError::into_error)?.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// What marks a temporary file of [`write_atomic_with`]: `.NAME` + this + `PID-N`.
pub const TEMP_MARK: &str = ".tmp-";

/// The writing process of a temporary file name of [`write_atomic_with`] (`.NAME.tmp-PID-N`),
/// or of the older naming for `target` (`STEM.PID.tmp` for `STEM.EXT`).
pub fn temp_owner(file: &str, target: &str) -> Option<u32> {
    if let Some(rest) = file.strip_prefix('.') {
        let (_, tail) = rest.rsplit_once(TEMP_MARK)?;
        let (pid, n) = tail.split_once('-')?;
        if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        return pid.parse().ok();
    }
    let stem = Path::new(target).file_stem()?.to_str()?;
    let pid = file.strip_prefix(stem)?.strip_prefix('.')?.strip_suffix(".tmp")?;
    pid.parse().ok()
}

/// Whether process `pid` is running (Linux: /proc; elsewhere every process counts as
/// running, so nothing is removed that might be in use).
pub fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Removes the temporary files in `dir` left by writers that are gone (best effort).
fn remove_stale_temps(dir: &Path, target: &str) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(file) = file.to_str() else { continue };
        if temp_owner(file, target).is_some_and(|pid| !process_alive(pid)) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Encodes and writes an image atomically.
pub fn write_image<B: ImageBody>(path: &Path, robot: RobotId, body: &B) -> Result<(), ImageFileError> {
    write_atomic(path, &encode(robot, body)).map_err(|cause| ImageFileError::Io { path: path.into(), cause })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("host-sim-image-io-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    /// The PID of a process that has exited.
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn temp_file_names_name_the_target_and_the_writer() {
        assert_eq!(temp_owner(".checkpoint.bin.tmp-4242-0", "x"), Some(4242));
        assert_eq!(temp_owner(".a.tmp-b.tmp-17-3", "x"), Some(17));
        assert_eq!(temp_owner("checkpoint.4242.tmp", "checkpoint.bin"), Some(4242));
        for other in [
            ".hidden",
            ".x.tmp-",
            ".x.tmp-12",
            ".x.tmp-12-",
            ".x.tmp-ab-1",
            "checkpoint.bin",
            "notes.4242.tmp",
        ] {
            assert_eq!(temp_owner(other, "checkpoint.bin"), None, "{other}");
        }
        assert!(process_alive(std::process::id()));
    }

    #[test]
    fn a_killed_writers_temp_files_are_removed_by_the_next_write() {
        let d = dir("stale");
        let dead = dead_pid();
        let stale = [
            format!(".checkpoint.bin.tmp-{dead}-0"),
            format!(".curve.csv.tmp-{dead}-7"),
            format!("checkpoint.{dead}.tmp"),
        ];
        for s in &stale {
            fs::write(d.join(s), b"half a checkpoint").unwrap();
        }
        // A live writer's file (this process, another write in flight) and files that are
        // not temporary ones stay.
        let live = format!(".other.img.tmp-{}-999", std::process::id());
        for keep in [live.as_str(), "notes.txt", ".hidden"] {
            fs::write(d.join(keep), b"keep").unwrap();
        }
        write_atomic(&d.join("checkpoint.bin"), b"whole").unwrap();
        assert_eq!(fs::read(d.join("checkpoint.bin")).unwrap(), b"whole");
        assert_eq!(names(&d), vec![".hidden".to_string(), live, "checkpoint.bin".into(), "notes.txt".into()]);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_write_leaves_no_temp_file_and_the_old_file_intact() {
        let d = dir("failed");
        let target = d.join("report.json");
        write_atomic(&target, b"old").unwrap();
        let e = write_atomic_with(&target, |out| {
            out.write_all(b"new, half")?;
            Err(std::io::Error::other("killed"))
        });
        assert!(e.is_err());
        assert_eq!(fs::read(&target).unwrap(), b"old");
        assert_eq!(names(&d), vec!["report.json".to_string()]);
        let _ = fs::remove_dir_all(&d);
    }
}
