//! What each command reads and writes ([`CommandPaths`]), in one place: the front end
//! ([`super::execute`], `merge`, `plan`) checks these lists ([`Io::check`]) before running
//! anything. The defaults mirror the commands' own (the shipped artifacts in
//! robots/<robot>/, the output folders under results/ and target/).

use std::path::{Path, PathBuf};

use firmware::attack::BudgetUnit;

use crate::analysis::{default_out, heatmap, motion, plant, sweep};
use crate::defend::command::DefendOptions;
use crate::defend::eval::{DefendEvalOptions, CURVE_FILE, DEFENDED_FILE};
use crate::eval::inputs::{MASK_FILE, VICTIM_FILE};
use crate::eval::{EvalOptions, ALL_ROBOTS};
use crate::paths::{Io, PathClash};
use crate::pil::PilOptions;
use crate::ppo::command::TrainVictimOptions;
use crate::reproduce::ReproduceOptions;
use crate::run_cmd::RunOptions;
use crate::star_study::StudyOptions;
use crate::star_train::command::TrainStarOptions;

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

impl CommandPaths for crate::check::CheckOptions {
    fn paths(&self) -> Io {
        crate::check::CheckOptions::paths(self)
    }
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
                let stem = crate::eval::table_stem(unit, self.monitor);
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
        io.input_opt("--resume", self.resume.as_ref()).input_opt("--adapt-from", self.adapt_from.as_ref());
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
        io.input_opt("--resume", self.resume.as_ref()).input_opt("--adapt-from", self.adapt_from.as_ref());
        // Without a checkpoint the kind is the flag's; with one, the checkpoint's (read later).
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
        io.input_dir("--adaptive", self.adaptive_dir());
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
            &default_out(self.report.out.as_deref(), &self.robot, self.policy.as_deref()),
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

impl CommandPaths for crate::monitor_study::MonitorOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--victim", self.victim.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        io.input_opt("--sensors", self.sensors.as_ref());
        io.input_dir(format!("the robot folder of {}", self.robot), robot_dir(&self.robot));
        io.outputs_in(
            "--out",
            &default_out(self.report.out.as_deref(), &self.robot, self.victim.as_deref()),
            &crate::monitor_study::OUTPUTS,
        );
        io
    }
}

impl CommandPaths for sweep::SweepOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        shipped_inputs(&mut io, &self.robot);
        io.outputs_in("--out", &default_out(self.report.out.as_deref(), &self.robot, None), &sweep::OUTPUTS);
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
        let out = self.out.clone().unwrap_or_else(|| crate::workspace::current().results());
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

impl CommandPaths for crate::report_page::ReportOptions {
    fn paths(&self) -> Io {
        let mut io = Io::new();
        robot_toml(&mut io, &self.robot);
        victim_input(&mut io, "--victim", self.victim.as_deref(), robot_dir(&self.robot).join(VICTIM_FILE));
        for file in self.inputs() {
            io.input(format!("{} (read by the page)", file.display()), file);
        }
        io.output("the page (in --out)", self.output());
        io
    }
}

/// `wcet --json PATH --policy IMG`: the JSON report beside the board images it writes.
pub fn wcet_paths(json: Option<&Path>, policy: Option<&Path>) -> Io {
    let mut io = Io::new();
    let images = crate::mcu::board::images_dir();
    io.outputs_in("the board images folder", &images, &["victim.img", "mask.img", "imported.img"]);
    io.output_opt("--json", json);
    io.input_opt("--policy", policy);
    io
}
