//! What a command reads and writes, checked before it starts: no output is one of its
//! inputs, no two outputs are the same file, no input lies in a folder it fills, and the
//! file names a user gives for files inside an output folder (`motion --file`,
//! `defend-eval --stem`) are plain names, so that nothing is written outside that folder.
//!
//! Paths are compared after canonicalisation: an existing file by
//! [`std::fs::canonicalize`] (symbolic links resolved; on Unix, hard links are caught by
//! device and inode too), a file still to be written by its deepest existing ancestor
//! folder, canonicalised, and the rest of its path with `.` and `..` resolved. So
//! `run --policy v.img --json ./dir/../v.img` is refused like `--json v.img`.
//!
//! One exception: an output that continues an input, a trainer's checkpoint written over
//! the `--resume` checkpoint it was read from (the file is read whole before the run, and
//! replacing it is what resuming in place means).
//!
//! This module knows no command: each command's list of paths is built by the front end
//! (`host-sim`'s `cli::paths`) or, where the command needs it itself, by the command's module.

use std::path::{Component, Path, PathBuf};

/// Whether a path is read or written, and whether it is one file or a folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    /// A file the command reads.
    Input,
    /// A folder whose files the command reads.
    InputDir,
    /// A file the command writes.
    Output,
    /// A folder the command writes files into (names not listed).
    OutputDir,
}

#[derive(Clone, Debug)]
struct Entry {
    role: Role,
    what: String,
    path: PathBuf,
    /// For an output: the `what` of the input it may replace (a resumed checkpoint).
    continues: Option<String>,
}

/// A command's inputs and outputs.
#[derive(Clone, Debug, Default)]
pub struct Io {
    entries: Vec<Entry>,
}

/// Why a command's paths were refused: the message names both paths and the flags (or the
/// implicit files) they came from.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PathClash(pub String);

impl Io {
    /// No paths.
    pub fn new() -> Self {
        Self::default()
    }

    fn push(
        &mut self,
        role: Role,
        what: impl Into<String>,
        path: &Path,
        continues: Option<&str>,
    ) -> &mut Self {
        self.entries.push(Entry {
            role,
            what: what.into(),
            path: path.to_path_buf(),
            continues: continues.map(str::to_string),
        });
        self
    }

    /// A file the command reads; `what` names it in messages (`--policy`, `the shipped
    /// victim`).
    pub fn input(&mut self, what: impl Into<String>, path: impl AsRef<Path>) -> &mut Self {
        self.push(Role::Input, what, path.as_ref(), None)
    }

    /// A file the command reads, when there is one.
    pub fn input_opt(&mut self, what: impl Into<String>, path: Option<impl AsRef<Path>>) -> &mut Self {
        match path {
            Some(p) => self.input(what, p),
            None => self,
        }
    }

    /// A folder whose files the command reads (no output may be written inside it).
    pub fn input_dir(&mut self, what: impl Into<String>, path: impl AsRef<Path>) -> &mut Self {
        self.push(Role::InputDir, what, path.as_ref(), None)
    }

    /// A file the command writes.
    pub fn output(&mut self, what: impl Into<String>, path: impl AsRef<Path>) -> &mut Self {
        self.push(Role::Output, what, path.as_ref(), None)
    }

    /// A file the command writes, when there is one.
    pub fn output_opt(&mut self, what: impl Into<String>, path: Option<impl AsRef<Path>>) -> &mut Self {
        match path {
            Some(p) => self.output(what, p),
            None => self,
        }
    }

    /// Files `names` written into `dir` (`what` names the folder's flag: `--out`).
    pub fn outputs_in(&mut self, what: &str, dir: &Path, names: &[&str]) -> &mut Self {
        for name in names {
            self.output(format!("{name} in {what} {}", dir.display()), dir.join(name));
        }
        self
    }

    /// A file the command writes that may replace the input whose `what` is `input`: the
    /// checkpoint a trainer resumed from.
    pub fn output_continuing(
        &mut self,
        what: impl Into<String>,
        path: impl AsRef<Path>,
        input: &str,
    ) -> &mut Self {
        self.push(Role::Output, what, path.as_ref(), Some(input))
    }

    /// A folder the command writes files into (no input may lie inside it).
    pub fn output_dir(&mut self, what: impl Into<String>, path: impl AsRef<Path>) -> &mut Self {
        self.push(Role::OutputDir, what, path.as_ref(), None)
    }

    /// Checks that every output names a file (not a folder, not `.`), then every output
    /// against every input and against the other outputs.
    pub fn check(&self) -> Result<(), PathClash> {
        for e in self.entries.iter().filter(|e| e.role == Role::Output) {
            if e.path.file_name().is_none() || e.path.is_dir() {
                return Err(PathClash(format!(
                    "{} ({}) names a folder: give the file's name",
                    e.what,
                    e.path.display()
                )));
            }
        }
        let keyed: Vec<(&Entry, PathBuf)> = self.entries.iter().map(|e| (e, key(&e.path))).collect();
        let show = |e: &Entry| format!("{} ({})", e.what, e.path.display());
        for (i, (a, ka)) in keyed.iter().enumerate() {
            for (b, kb) in &keyed[i + 1..] {
                let (a, b, ka, kb) = match (a.role, b.role) {
                    (Role::Input | Role::InputDir, Role::Output | Role::OutputDir) => (*b, *a, kb, ka),
                    _ => (*a, *b, ka, kb),
                };
                // Now `a` is an output whenever either is.
                match (a.role, b.role) {
                    (Role::Output, Role::Input) if same_file(&a.path, ka, &b.path, kb) => {
                        if a.continues.as_deref() == Some(b.what.as_str()) {
                            continue;
                        }
                        return Err(PathClash(format!(
                            "{} is the same file as {}: writing it would overwrite an input; choose another \
                             output path",
                            show(a),
                            show(b)
                        )));
                    }
                    (Role::Output, Role::Output) if same_file(&a.path, ka, &b.path, kb) => {
                        return Err(PathClash(format!(
                            "{} and {} are the same file: one output would overwrite the other",
                            show(a),
                            show(b)
                        )));
                    }
                    (Role::Output, Role::InputDir) if ka.starts_with(kb) => {
                        return Err(PathClash(format!(
                            "{} would be written inside {}, which this command reads",
                            show(a),
                            show(b)
                        )));
                    }
                    (Role::OutputDir, Role::Input) if kb.starts_with(ka) => {
                        return Err(PathClash(format!(
                            "{} lies inside {}, which this command writes into",
                            show(b),
                            show(a)
                        )));
                    }
                    (Role::OutputDir, Role::InputDir) if ka.starts_with(kb) || kb.starts_with(ka) => {
                        return Err(PathClash(format!(
                            "{} and {} overlap: this command would write into the folder it reads",
                            show(a),
                            show(b)
                        )));
                    }
                    _ => {}
                }
            }
        }
        // After the clashes (their messages name the input): what ships, an existing file
        // under the robots folder, is never an output, whatever the command reads.
        let shipped = key(&crate::robots::robots_dir());
        for (e, k) in &keyed {
            if e.role == Role::Output && e.path.is_file() && k.starts_with(&shipped) {
                return Err(PathClash(format!(
                    "{} is a shipped artifact under {}: no command writes over what ships; choose another \
                     output path",
                    show(e),
                    shipped.display()
                )));
            }
        }
        Ok(())
    }
}

/// `path` as compared: canonical when it exists; else its deepest existing ancestor,
/// canonicalised, with the rest appended (`.` and `..` resolved lexically).
pub fn key(path: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(path) {
        return c;
    }
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().map(|d| d.join(path)).unwrap_or_else(|_| path.to_path_buf())
    };
    let mut normal = PathBuf::new();
    for c in absolute.components() {
        match c {
            Component::ParentDir => {
                normal.pop();
            }
            Component::CurDir => {}
            other => normal.push(other),
        }
    }
    let mut head = normal.clone();
    let mut tail = Vec::new();
    loop {
        if let Ok(c) = std::fs::canonicalize(&head) {
            return tail.iter().rev().fold(c, |p, t| p.join(t));
        }
        match head.file_name() {
            Some(name) => {
                tail.push(name.to_os_string());
                head.pop();
            }
            None => return normal,
        }
    }
}

fn same_file(a: &Path, ka: &Path, b: &Path, kb: &Path) -> bool {
    ka == kb || same_inode(a, b)
}

#[cfg(unix)]
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.is_file() && x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_inode(_: &Path, _: &Path) -> bool {
    false
}

/// A plain file name (no folder part, not `.` or `..`, not empty): what a flag naming a file
/// inside the output folder takes, so that the file stays inside it.
pub fn plain_file_name(s: &str) -> Result<String, String> {
    let mut parts = Path::new(s).components();
    let plain = matches!((parts.next(), parts.next()), (Some(Component::Normal(n)), None) if n == s)
        && !s.contains(['/', '\\', '\0']);
    if plain {
        Ok(s.to_string())
    } else {
        Err(format!(
            "'{s}' is not a plain file name (no folder part, no '..'): the file goes in the output folder"
        ))
    }
}

/// A plain file name ending `.png` (see [`plain_file_name`]).
pub fn png_file_name(s: &str) -> Result<String, String> {
    let name = plain_file_name(s)?;
    if name.len() > 4 && name.to_ascii_lowercase().ends_with(".png") {
        Ok(name)
    } else {
        Err(format!("'{s}' is not a PNG file name (NAME.png)"))
    }
}
