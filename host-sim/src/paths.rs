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
//! [`CommandPaths`] is implemented for every command's options here, in one place: the
//! command line ([`crate::cli::execute`]) checks them before running anything.

use std::path::{Component, Path, PathBuf};

use firmware::attack::BudgetUnit;

use crate::analysis::{default_out, heatmap, motion, plant, sweep};
use crate::defend::command::DefendOptions;
use crate::defend::eval::{DefendEvalOptions, CURVE_FILE, DEFENDED_FILE};
use crate::eval::inputs::{MASK_FILE, VICTIM_FILE};
use crate::eval::{EvalOptions, ALL_ROBOTS};
use crate::pil::PilOptions;
use crate::ppo::command::TrainVictimOptions;
use crate::reproduce::ReproduceOptions;
use crate::run_cmd::RunOptions;
use crate::star_study::StudyOptions;
use crate::star_train::command::TrainStarOptions;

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

/// The paths of a command's options.
pub trait CommandPaths {
    /// Every file (and folder) the command would read and write with these options.
    fn paths(&self) -> Io;

    /// [`Io::check`] of [`CommandPaths::paths`].
    fn check_paths(&self) -> Result<(), PathClash> {
        self.paths().check()
    }
}

// What each command reads and writes. The defaults mirror the commands' own (the shipped
// artifacts in robots/<robot>/, the output folders under results/ and target/).

/// `robots/<robot>/`.
fn robot_dir(robot: &str) -> PathBuf {
    crate::robots::robots_dir().join(robot)
}

/// The robot's robot.toml, an input of every command that names a robot.
fn robot_toml(io: &mut Io, robot: &str) {
    io.input(format!("{robot}'s robot.toml"), robot_dir(robot).join("robot.toml"));
}

/// A victim option: a path, `nominal` (no file), or (None) the shipped image `default`.
fn victim_input(io: &mut Io, flag: &str, choice: Option<&str>, default: PathBuf) {
    match choice {
        Some("nominal") => {}
        Some(path) => {
            io.input(flag, path);
        }
        None => {
            io.input(format!("the shipped victim (default of {flag})"), default);
        }
    }
}

/// A mask option: a path, or the shipped image `default`.
fn mask_input(io: &mut Io, flag: &str, choice: Option<&Path>, default: PathBuf) {
    match choice {
        Some(path) => io.input(flag, path),
        None => io.input(format!("the shipped mask (default of {flag})"), default),
    };
}

impl CommandPaths for RunOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        if self.policy != "nominal" {
            io.input("--policy", &self.policy);
        }
        io.input_opt("--mask", self.mask.as_ref()).input_opt("--sensors", self.sensors.as_ref());
        io.output_opt("--trace", self.trace.as_ref()).output_opt("--json", self.json.as_ref());
        io
    }
}

impl CommandPaths for EvalOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        io.input_opt("--sensors", self.sensors.as_ref());
        let names: Vec<&str> =
            if self.robot == "all" { ALL_ROBOTS.to_vec() } else { vec![self.robot.as_str()] };
        for name in names {
            let dir = robot_dir(name);
            robot_toml(&mut io, name);
            victim_input(&mut io, "--victim", self.victim.as_deref(), dir.join(VICTIM_FILE));
            mask_input(&mut io, "--mask", self.mask.as_deref(), dir.join(MASK_FILE));
            let out = match &self.out {
                Some(d) if self.robot == "all" => d.join(name),
                other => default_out(other.as_deref(), name, self.victim.as_deref()),
            };
            for unit in [BudgetUnit::Raw, BudgetUnit::Normalised] {
                let stem = crate::eval::table_stem(unit);
                let names = ["md", "csv", "json"].map(|ext| format!("{stem}.{ext}"));
                io.outputs_in("--out", &out, &names.each_ref().map(String::as_str));
            }
        }
        io.output_opt("--json", self.json.as_ref());
        io
    }
}

impl CommandPaths for StudyOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let dir = robot_dir(&self.robot);
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--victim", self.victim.as_deref(), dir.join(VICTIM_FILE));
        io.input("the shipped mask", dir.join(MASK_FILE));
        for m in &self.masks {
            io.input("--mask", m);
        }
        io.outputs_in(
            "--out",
            &default_out(self.out.as_deref(), &self.robot, self.victim.as_deref()),
            &["star_study.md", "star_study.json"],
        );
        io
    }
}

/// A trainer's outputs in `out`: the checkpoint may replace the `--resume` input.
fn trainer_outputs(io: &mut Io, flag: &str, out: &Path, names: &[&str]) {
    for name in names {
        let what = format!("{name} in {flag} {}", out.display());
        if *name == "checkpoint.bin" {
            io.output_continuing(what, out.join(name), "--resume");
        } else {
            io.output(what, out.join(name));
        }
    }
}

impl CommandPaths for TrainVictimOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        io.input_opt("--resume", self.resume.as_ref());
        trainer_outputs(&mut io, "--out", &self.out, &crate::ppo::command::OUTPUTS);
        io
    }
}

impl CommandPaths for TrainStarOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--victim", self.victim.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        io.input_opt("--resume", self.resume.as_ref());
        trainer_outputs(&mut io, "--out", &self.out, &crate::star_train::command::OUTPUTS);
        io
    }
}

impl CommandPaths for crate::star_train::command::StarDiagnoseOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let dir = self.robots.join(&self.robot);
        io.input_opt("--checkpoint", self.checkpoint_path(&dir));
        if let Some(v) = self.victim.as_deref().filter(|v| *v != "nominal") {
            io.input("--victim", v);
        }
        io.output("--out", &self.out);
        io
    }
}

impl CommandPaths for crate::adv_train::command::TrainAdversaryOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--victim", self.victim.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        io.input_opt("--resume", self.resume.as_ref());
        // Without --resume the kind is the flag's; with it, the checkpoint's (read later).
        let kind = self.kind.unwrap_or(crate::adv_train::AdversaryKind::Optimal);
        let image = crate::adv_train::command::image_file(kind);
        let out = self.out_dir(kind);
        trainer_outputs(
            &mut io,
            "--out",
            &out,
            &["checkpoint.bin", "curve.csv", "curve.png", &image, "manifest.json"],
        );
        io
    }
}

impl CommandPaths for crate::ppo::export_critic::ExportCriticOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        let (checkpoint, victim, out) = self.resolved();
        io.input("--checkpoint", checkpoint).input("--victim", victim);
        io.output("--out", &out).output("the critic's manifest", out.with_extension("manifest.json"));
        io
    }
}

impl CommandPaths for DefendOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let dir = robot_dir(&self.robot);
        robot_toml(&mut io, &self.robot);
        match &self.resume {
            Some(resume) => {
                io.input("--resume", resume);
            }
            None => {
                match &self.victim_checkpoint {
                    Some(p) => io.input("--victim-checkpoint", p),
                    None => io
                        .input(
                            "the shipped PPO checkpoint (default of --victim-checkpoint)",
                            dir.join("training/checkpoint.bin"),
                        )
                        .input("the shipped victim", dir.join(VICTIM_FILE)),
                };
                mask_input(&mut io, "--mask", self.mask.as_deref(), dir.join(MASK_FILE));
            }
        }
        trainer_outputs(&mut io, "--out", &self.out, &crate::defend::command::OUTPUTS);
        io
    }
}

impl CommandPaths for DefendEvalOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let dir = robot_dir(&self.robot);
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--original", self.original.as_deref(), dir.join(VICTIM_FILE));
        victim_input(&mut io, "--defended", self.defended.as_deref(), dir.join(DEFENDED_FILE));
        mask_input(&mut io, "--mask", self.mask.as_deref(), dir.join(MASK_FILE));
        match &self.curve {
            Some(c) => io.input("--curve", c),
            None => io.input("the shipped defense curve", dir.join("training").join(CURVE_FILE)),
        };
        let outputs = self.outputs();
        io.outputs_in("--out", &self.out_dir(), &outputs.each_ref().map(String::as_str));
        io
    }
}

/// The analysis figures' inputs: the shipped victim and mask.
fn shipped_inputs(io: &mut Io, robot: &str) {
    let dir = robot_dir(robot);
    robot_toml(io, robot);
    io.input("the shipped victim", dir.join(VICTIM_FILE)).input("the shipped mask", dir.join(MASK_FILE));
}

impl CommandPaths for heatmap::HeatmapOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        shipped_inputs(&mut io, &self.robot);
        if let Some(v) = self.victim.as_deref().filter(|v| *v != "nominal") {
            io.input("--victim", v);
        }
        io.outputs_in(
            "--out",
            &default_out(self.out.as_deref(), &self.robot, self.victim.as_deref()),
            &heatmap::OUTPUTS,
        );
        io
    }
}

impl CommandPaths for motion::MotionOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        shipped_inputs(&mut io, &self.robot);
        let outputs = self.outputs();
        io.outputs_in(
            "--out",
            &default_out(self.out.as_deref(), &self.robot, None),
            &outputs.each_ref().map(String::as_str),
        );
        io
    }
}

impl CommandPaths for plant::PlantOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--policy", self.policy.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        io.input_opt("--sensors", self.sensors.as_ref());
        io.outputs_in(
            "--out",
            &default_out(self.out.as_deref(), &self.robot, self.policy.as_deref()),
            &plant::OUTPUTS,
        );
        io
    }
}

impl CommandPaths for crate::certify::CertifyOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--policy", self.policy.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        io.outputs_in(
            "--out",
            &default_out(self.out.as_deref(), &self.robot, self.policy.as_deref()),
            &crate::certify::OUTPUTS,
        );
        io
    }
}

impl CommandPaths for crate::check::CheckOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        io.input("SPEC", &self.spec).input_opt("--compare", self.compare.as_ref());
        io.output_opt("--junit", self.junit.as_ref())
            .output_opt("--json", self.json.as_ref())
            .output_opt("--markdown", self.markdown.as_ref());
        io
    }
}

impl CommandPaths for sweep::SweepOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        shipped_inputs(&mut io, &self.robot);
        io.outputs_in("--out", &default_out(self.out.as_deref(), &self.robot, None), &sweep::OUTPUTS);
        io
    }
}

impl CommandPaths for PilOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let dir = robot_dir(&self.robot);
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--policy", self.policy.as_deref(), dir.join(VICTIM_FILE));
        match &self.mask {
            Some(m) => io.input("--mask", m),
            None => io.input("the shipped mask", dir.join(MASK_FILE)),
        };
        io.input_opt("--elf", self.elf.as_ref());
        io.input_opt("--server", self.server.as_ref());
        io.output_opt("--json", self.json.as_ref());
        io
    }
}

impl CommandPaths for ReproduceOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        let out = self.out.clone().unwrap_or_else(|| crate::workspace::root().join("results"));
        let names: Vec<&str> =
            if self.robot == "all" { ALL_ROBOTS.to_vec() } else { vec![self.robot.as_str()] };
        io.output(format!("README.md in --out {}", out.display()), out.join("README.md"));
        for name in names {
            io.input_dir(format!("the robot folder of {name}"), robot_dir(name));
            io.output_dir(format!("{name}/ in --out {}", out.display()), out.join(name));
        }
        if self.retrain {
            io.output_dir(format!("retrained/ in --out {}", out.display()), out.join("retrained"));
        }
        io
    }
}

/// `wcet --json PATH --policy IMG`: the JSON report beside the board images it writes.
pub fn wcet_paths(json: Option<&Path>, policy: Option<&Path>) -> Io {
    let mut io = Io::new();
    let images = crate::workspace::root().join("target/board-qemu-images");
    io.outputs_in("the board images folder", &images, &["victim.img", "mask.img", "imported.img"]);
    io.output_opt("--json", json);
    io.input_opt("--policy", policy);
    io
}
