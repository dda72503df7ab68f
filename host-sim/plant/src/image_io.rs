//! Files on the host: weights images read into 4-byte aligned memory (the firmware parser
//! views the body in place); every file the commands write goes through [`write_atomic`] or
//! [`write_atomic_with`] (atomic replacement, never over a FIFO, device or folder), and every
//! input they read whole through [`read_input`] (regular files of bounded size only).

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
        let bytes = read_input(path, MAX_IMAGE_BYTES)
            .map_err(|cause| ImageFileError::Io { path: path.into(), cause })?;
        Ok(Self::from_bytes(&bytes, path))
    }

    /// The aligned bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.raw[self.offset..self.offset + self.len]
    }

    /// Parses a policy image by the format version in its header: 2 as an imported
    /// policy's shaped image, any other as a victim image (format 1), so that a refused
    /// image is refused for its own cause (CRC, a NaN, the kind, a truncation), not for the
    /// other format's version.
    pub fn parse_policy(&self) -> Result<PolicyImage<'_>, ImageFileError> {
        let shaped =
            self.bytes().get(8..10) == Some(&firmware::shaped_image::SHAPED_VERSION.to_le_bytes()[..]);
        if shaped {
            firmware::shaped_image::parse(self.bytes())
                .map(PolicyImage::Shaped)
                .map_err(|cause| ImageFileError::Image { path: self.path.clone(), cause })
        } else {
            self.parse::<firmware::policy::VictimBody>().map(PolicyImage::Victim)
        }
    }

    /// Parses the image as a `B`.
    pub fn parse<B: ImageBody>(&self) -> Result<Image<'_, B>, ImageFileError> {
        image::parse(self.bytes()).map_err(|cause| ImageFileError::Image { path: self.path.clone(), cause })
    }
}

/// The largest weights image [`ImageBytes::read`] reads (bytes): far above any network a
/// microcontroller holds.
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// The largest text input (spec, robot.toml, URDF, JSON report, plan) read (bytes).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// The largest data input (checkpoint, partial result, `.safetensors` weights) read (bytes).
pub const MAX_DATA_BYTES: u64 = 1 << 30;

/// Reads input `path` whole. It must be a regular file (symbolic links followed) of at most
/// `max` bytes: a FIFO, a device, a folder or a socket is refused before it is opened (a
/// FIFO would wait for a writer, `/dev/zero` never ends), and so is a larger file.
pub fn read_input(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let too_big = |len: u64| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{len} bytes or more; the most read from one input is {max}"),
        )
    };
    let meta = fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file (a FIFO, device or folder): inputs are read from files",
        ));
    }
    if meta.len() > max {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    fs::File::open(path)?.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_input`] of a UTF-8 text file of at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> std::io::Result<String> {
    String::from_utf8(read_input(path, MAX_TEXT_BYTES)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// A parsed policy image ([`ImageBytes::parse_policy`]).
#[derive(Debug)]
// Matched at once where it is parsed, never stored: the shaped view's inline shape and
// layout (a few hundred bytes) are not worth a box.
#[allow(clippy::large_enum_variant)]
pub enum PolicyImage<'a> {
    /// A victim image (format 1): the fixed network.
    Victim(Image<'a, firmware::policy::VictimBody>),
    /// A shaped image (format 2): an imported policy.
    Shaped(firmware::shaped_image::ShapedImage<'a>),
}

/// The image's robot tag from the robot's name (`anymal`, `aliengo`; else unspecified).
pub fn robot_id(name: &str) -> RobotId {
    match name {
        "anymal" => RobotId::Anymal,
        "aliengo" => RobotId::Aliengo,
        _ => RobotId::Unspecified,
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

/// Writes `bytes` to `path` (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    write_atomic_with(path, |out| out.write_all(bytes))
}

/// Where a write to a path goes, from what is there now ([`write_target`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WriteTarget {
    /// A regular file, or nothing yet: replaced atomically at this path (for a symbolic
    /// link to a regular file, the file it names, so the link stays a link).
    Replace(PathBuf),
    /// A FIFO or a character device (`/dev/null`, `/dev/stdout`, a terminal): opened for
    /// writing and written in place, as the shell's `>` does, never renamed over.
    Through,
}

/// What [`write_target`] refuses to write into, and why.
fn refused(path: &Path, what: &str) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("{} is {what}: refusing to write a file there", path.display()),
    )
}

/// Decides how a write to `path` proceeds: [`WriteTarget::Replace`] for a regular file or
/// a path with nothing at it, [`WriteTarget::Through`] for a FIFO or a character device; an
/// error for a folder, a block device, a socket or a symbolic link that names nothing.
/// Symbolic links are followed.
pub fn write_target(path: &Path) -> std::io::Result<WriteTarget> {
    use std::os::unix::fs::FileTypeExt;
    let link = match fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(WriteTarget::Replace(path.into())),
        Err(e) => return Err(e),
    };
    let symlink = link.file_type().is_symlink();
    let meta = if symlink {
        match fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(refused(path, "a symbolic link to nothing"))
            }
            Err(e) => return Err(e),
        }
    } else {
        link
    };
    let t = meta.file_type();
    match () {
        // Only a regular file is resolved to its canonical path (the file a link names is
        // replaced): `/dev/stdout` links to `/proc/self/fd/1`, which names `pipe:[N]` when
        // stdout is a pipe, a target with a type but no path that canonicalises.
        _ if t.is_file() && symlink => Ok(WriteTarget::Replace(fs::canonicalize(path)?)),
        _ if t.is_file() => Ok(WriteTarget::Replace(path.to_path_buf())),
        _ if t.is_fifo() || t.is_char_device() => Ok(WriteTarget::Through),
        _ if t.is_dir() => Err(refused(path, "a folder")),
        _ if t.is_block_device() => Err(refused(path, "a block device")),
        _ if t.is_socket() => Err(refused(path, "a socket")),
        _ => Err(refused(path, "not a regular file")),
    }
}

/// Writes `path` through `fill`; every file a command writes goes through here.
///
/// - A regular file, or a path with nothing at it, is replaced atomically: `fill` writes a
///   temporary file beside it, `.NAME.tmp-MACHINE-PID-RANDOM` (hidden; MACHINE names the
///   boot and PID namespace, RANDOM is 64 random bits, so names never repeat across
///   processes, containers or machines sharing a folder), which is synced and then renamed
///   over `path`; on an error it is removed and `path` is untouched. A symbolic link to a
///   regular file replaces the file it names.
/// - A FIFO or a character device is written in place ([`WriteTarget::Through`]): the
///   reader of `mkfifo p; host-sim run --json p` gets the report, `/dev/null` discards it,
///   `/dev/full` fails with its error. Opening a FIFO waits for its reader.
/// - A folder, a block device, a socket or a dangling symbolic link is refused, and nothing
///   is written.
///
/// A process killed mid-write leaves its temporary file behind: the next write into the
/// same folder removes those of writers of this machine and PID namespace that are gone,
/// and any temporary file (this naming or an older one) untouched for [`STALE_TEMP_AGE`].
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<fs::File>) -> std::io::Result<()>,
) -> Result<(), std::io::Error> {
    match write_target(path)? {
        WriteTarget::Through => {
            let mut out = std::io::BufWriter::new(fs::OpenOptions::new().write(true).open(path)?);
            fill(&mut out)?;
            out.flush()
        }
        WriteTarget::Replace(at) => replace(&at, fill),
    }
}

/// The atomic replacement of [`write_atomic_with`].
fn replace(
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
    let tmp = dir.join(temp_name(&name.to_string_lossy()));
    let written = (|| {
        let file = fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut out = std::io::BufWriter::new(file);
        fill(&mut out)?;
        out.into_inner().map_err(std::io::IntoInnerError::into_error)?.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// What marks a temporary file of [`write_atomic_with`]: `.NAME` + this + `MACHINE-PID-RANDOM`.
pub const TEMP_MARK: &str = ".tmp-";

/// A temporary file untouched this long is stale, whoever wrote it (a writer on another
/// machine or in another PID namespace, whose liveness cannot be seen from here).
pub const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

/// A fresh temporary file name for target `name`: `.NAME.tmp-MACHINE-PID-RANDOM`.
fn temp_name(name: &str) -> String {
    format!(".{name}{TEMP_MARK}{:016x}-{}-{:016x}", machine_id(), std::process::id(), random_u64())
}

/// 64 random bits from the standard library's per-process random hash keys (seeded by the
/// operating system), mixed with a counter and the clock.
fn random_u64() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    h.write_u128(now.as_nanos());
    h.finish()
}

/// This machine's boot and PID namespace, as a digest (Linux: the kernel's boot id and
/// `/proc/self/ns/pid`), so that a PID is only judged where it means the same process;
/// 0 where they cannot be read (then only [`STALE_TEMP_AGE`] removes temporary files).
pub fn machine_id() -> u64 {
    static ID: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *ID.get_or_init(|| {
        let boot = fs::read_to_string("/proc/sys/kernel/random/boot_id");
        let ns = fs::read_link("/proc/self/ns/pid");
        match (boot, ns) {
            (Ok(boot), Ok(ns)) => {
                let mut d = firmware::digest::Digest::new();
                d.bytes(boot.trim().as_bytes());
                d.bytes(ns.to_string_lossy().as_bytes());
                d.value().max(1)
            }
            _ => 0,
        }
    })
}

/// Who wrote a temporary file of [`write_atomic_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TempOwner {
    /// This naming: the writer's [`machine_id`] and PID.
    Process {
        /// The writer's machine and PID namespace.
        machine: u64,
        /// Its PID there.
        pid: u32,
    },
    /// An older naming (`.NAME.tmp-PID-N`, `STEM.PID.tmp`), whose PID may be another
    /// namespace's: judged by age only.
    Legacy,
}

/// The writer of temporary file `file` ([`temp_name`]'s naming or an older one for
/// `target`), or `None` when `file` is not a temporary file.
pub fn temp_owner(file: &str, target: &str) -> Option<TempOwner> {
    let digits = |s: &str, hex: bool| {
        !s.is_empty() && s.bytes().all(|b| if hex { b.is_ascii_hexdigit() } else { b.is_ascii_digit() })
    };
    if let Some(rest) = file.strip_prefix('.') {
        let (_, tail) = rest.rsplit_once(TEMP_MARK)?;
        let parts: Vec<&str> = tail.split('-').collect();
        return match parts.as_slice() {
            [machine, pid, random]
                if machine.len() == 16 && digits(machine, true) && digits(random, true) =>
            {
                let machine = u64::from_str_radix(machine, 16).ok()?;
                Some(TempOwner::Process { machine, pid: pid.parse().ok()? })
            }
            [pid, n] if digits(pid, false) && digits(n, false) => Some(TempOwner::Legacy),
            _ => None,
        };
    }
    let stem = Path::new(target).file_stem()?.to_str()?;
    let pid = file.strip_prefix(stem)?.strip_prefix('.')?.strip_suffix(".tmp")?;
    digits(pid, false).then_some(TempOwner::Legacy)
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

/// Whether the temporary file at `path`, written by `owner`, is left over: its writer, of
/// this machine and PID namespace, is gone, or it has not changed for [`STALE_TEMP_AGE`].
fn is_stale(path: &Path, owner: TempOwner) -> bool {
    let ours_and_gone = match owner {
        TempOwner::Process { machine, pid } => machine != 0 && machine == machine_id() && !process_alive(pid),
        TempOwner::Legacy => false,
    };
    let old = fs::symlink_metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .is_some_and(|age| age >= STALE_TEMP_AGE);
    ours_and_gone || old
}

/// Removes the temporary files in `dir` left by writers that are gone (best effort; only
/// regular files).
fn remove_stale_temps(dir: &Path, target: &str) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(file) = file.to_str() else { continue };
        let Some(owner) = temp_owner(file, target) else { continue };
        let path = entry.path();
        if entry.file_type().is_ok_and(|t| t.is_file()) && is_stale(&path, owner) {
            let _ = fs::remove_file(path);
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
    fn temp_file_names_name_the_target_the_machine_and_the_writer() {
        let ours = machine_id();
        let name = temp_name("checkpoint.bin");
        assert!(name.starts_with(".checkpoint.bin.tmp-"), "{name}");
        assert_eq!(
            temp_owner(&name, "x"),
            Some(TempOwner::Process { machine: ours, pid: std::process::id() })
        );
        // Two names for one target in one process differ (random, not a PID counter).
        assert_ne!(temp_name("a"), temp_name("a"));
        let other = ".a.tmp-b.tmp-00000000000000ff-17-0123456789abcdef";
        assert_eq!(temp_owner(other, "x"), Some(TempOwner::Process { machine: 0xff, pid: 17 }));
        assert_eq!(temp_owner(".checkpoint.bin.tmp-4242-0", "x"), Some(TempOwner::Legacy));
        assert_eq!(temp_owner("checkpoint.4242.tmp", "checkpoint.bin"), Some(TempOwner::Legacy));
        for not_temp in [
            ".hidden",
            ".x.tmp-",
            ".x.tmp-12",
            ".x.tmp-12-",
            ".x.tmp-ab-1",
            ".x.tmp-00ff-1-2",
            ".x.tmp-00000000000000ff--2",
            "checkpoint.bin",
            "notes.4242.tmp",
            "checkpoint.x1.tmp",
        ] {
            assert_eq!(temp_owner(not_temp, "checkpoint.bin"), None, "{not_temp}");
        }
        assert!(process_alive(std::process::id()));
    }

    /// Sets `path`'s modification time `age` into the past.
    fn age(path: &Path, age: std::time::Duration) {
        let f = fs::OpenOptions::new().write(true).open(path).unwrap();
        f.set_modified(std::time::SystemTime::now() - age).unwrap();
    }

    #[test]
    fn a_killed_writers_temp_files_are_removed_by_the_next_write_and_others_only_when_old() {
        let d = dir("stale");
        let dead = dead_pid();
        let ours = machine_id();
        let gone = format!(".checkpoint.bin.tmp-{ours:016x}-{dead}-0000000000000001");
        // A writer on another machine (or PID namespace) with a PID that is free here: its
        // file is live as far as this machine can tell, until it is a day old.
        let elsewhere = format!(".curve.csv.tmp-{:016x}-{dead}-0000000000000002", ours ^ 1);
        let elsewhere_old = format!(".curve.png.tmp-{:016x}-{dead}-0000000000000003", ours ^ 1);
        let legacy = format!(".old.csv.tmp-{dead}-7");
        let legacy_old = format!("checkpoint.{dead}.tmp");
        for s in [&gone, &elsewhere, &elsewhere_old, &legacy, &legacy_old] {
            fs::write(d.join(s), b"half a file").unwrap();
        }
        for s in [&elsewhere_old, &legacy_old] {
            age(&d.join(s), STALE_TEMP_AGE + std::time::Duration::from_secs(60));
        }
        // A live writer's file (this process, another write in flight) and files that are
        // not temporary ones stay.
        let live = temp_name("other.img");
        for keep in [live.as_str(), "notes.txt", ".hidden"] {
            fs::write(d.join(keep), b"keep").unwrap();
        }
        write_atomic(&d.join("checkpoint.bin"), b"whole").unwrap();
        assert_eq!(fs::read(d.join("checkpoint.bin")).unwrap(), b"whole");
        let mut expected =
            vec![".hidden".to_string(), elsewhere, legacy, live, "checkpoint.bin".into(), "notes.txt".into()];
        expected.sort();
        assert_eq!(names(&d), expected);
        let _ = fs::remove_dir_all(&d);
    }

    /// Makes a FIFO at `path` (`mkfifo`).
    fn mkfifo(path: &Path) {
        let ok = std::process::Command::new("mkfifo").arg(path).status().unwrap().success();
        assert!(ok, "mkfifo {}", path.display());
    }

    #[test]
    fn a_fifo_is_written_through_and_stays_a_fifo() {
        use std::os::unix::fs::FileTypeExt;
        let d = dir("fifo");
        let fifo = d.join("report.json");
        mkfifo(&fifo);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"{\"the\": \"report\"}").unwrap();
        assert_eq!(reader.join().unwrap(), b"{\"the\": \"report\"}");
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(names(&d), vec!["report.json".to_string()]);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn devices_are_written_through_and_folders_and_dangling_links_refused() {
        let d = dir("special");
        // Classified only: no test writes to a device node.
        assert_eq!(write_target(Path::new("/dev/null")).unwrap(), WriteTarget::Through);
        let to_null = d.join("null");
        std::os::unix::fs::symlink("/dev/null", &to_null).unwrap();
        assert_eq!(write_target(&to_null).unwrap(), WriteTarget::Through);
        // A symbolic link to a folder: refused, the link and the folder untouched.
        let folder = d.join("folder");
        fs::create_dir(&folder).unwrap();
        let to_folder = d.join("to-folder");
        std::os::unix::fs::symlink(&folder, &to_folder).unwrap();
        for p in [&folder, &to_folder] {
            let e = write_atomic(p, b"x").unwrap_err().to_string();
            assert!(e.contains("is a folder") && e.contains(&p.display().to_string()), "{e}");
        }
        assert!(fs::symlink_metadata(&to_folder).unwrap().file_type().is_symlink());
        assert!(fs::read_dir(&folder).unwrap().next().is_none());
        let dangling = d.join("dangling");
        std::os::unix::fs::symlink(d.join("nothing"), &dangling).unwrap();
        assert!(write_atomic(&dangling, b"x").unwrap_err().to_string().contains("symbolic link to nothing"));
        // A symbolic link to a regular file: the file is replaced, the link stays.
        let file = d.join("file.json");
        fs::write(&file, b"old").unwrap();
        let to_file = d.join("to-file.json");
        std::os::unix::fs::symlink(&file, &to_file).unwrap();
        write_atomic(&to_file, b"new").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"new");
        assert!(fs::symlink_metadata(&to_file).unwrap().file_type().is_symlink());
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn inputs_are_regular_files_of_bounded_size() {
        let d = dir("inputs");
        let file = d.join("spec.toml");
        fs::write(&file, b"robot = 1").unwrap();
        assert_eq!(read_input(&file, 9).unwrap(), b"robot = 1");
        assert!(read_input(&file, 8).unwrap_err().to_string().contains("the most read from one input is 8"));
        // Refused before opening: a FIFO with no writer (would wait), a device that never
        // ends, a folder.
        let fifo = d.join("fifo");
        mkfifo(&fifo);
        for p in [fifo.as_path(), Path::new("/dev/zero"), d.as_path()] {
            let e = read_input(p, MAX_TEXT_BYTES).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{}: {e}", p.display());
        }
        let link = d.join("link");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert_eq!(read_text(&link).unwrap(), "robot = 1");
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
