//! `host-sim export-critic`: the critic of a victim's PPO checkpoint as a weights image
//! (kind `VictimCritic`, what the critic attack reads) with a manifest naming the victim it
//! belongs to. The victim the checkpoint's actor exports to must be the robot's shipped
//! victim (or `--victim`), so a critic never ships beside a victim it did not train.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::export::{critic_body, victim_body};
use plant::image_io::robot_id;

/// The options of `host-sim export-critic`.
#[derive(Clone, Debug)]
pub struct ExportCriticOptions {
    /// The folder holding the robot directories (`<robots>/<robot>/robot.toml` and its
    /// shipped artifacts); the front end passes it (the `host-sim` binary: robots/ of the
    /// checkout, or the folder `reproduce --retrain` trains into).
    pub robots: PathBuf,
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// The victim's PPO checkpoint, or a defense checkpoint (`host-sim defend`) for a
    /// defended victim's critic; default robots/<robot>/training/checkpoint.bin.
    pub checkpoint: Option<PathBuf>,
    /// The victim image the checkpoint must export to; default robots/<robot>/victim.img.
    pub victim: Option<PathBuf>,
    /// Where to write the image (and `<stem>.manifest.json` beside it); default
    /// robots/<robot>/critic.img.
    pub out: Option<PathBuf>,
    /// The command line recorded as the manifest's `command`: the front end passes its
    /// own (the `host-sim` binary: its argv joined by spaces); the library reads no argv.
    pub command_line: String,
}

impl ExportCriticOptions {
    /// The checkpoint, victim and output paths, defaults filled in.
    pub fn resolved(&self) -> (PathBuf, PathBuf, PathBuf) {
        let dir = self.robots.join(&self.robot);
        (
            self.checkpoint.clone().unwrap_or_else(|| dir.join("training/checkpoint.bin")),
            self.victim.clone().unwrap_or_else(|| dir.join(plant::robots::VICTIM_FILE)),
            self.out.clone().unwrap_or_else(|| dir.join(plant::attack_nets::CRITIC_FILE)),
        )
    }
}

/// The PPO state of a victim's checkpoint: a PPO checkpoint, or a defense checkpoint
/// (`host-sim defend`), whose embedded PPO state holds the defended victim's critic.
pub fn victim_state(path: &std::path::Path) -> Result<super::TrainState> {
    let bytes = super::checkpoint::read_file(path)?;
    if bytes.starts_with(crate::defend::checkpoint::MAGIC) {
        return Ok(crate::defend::checkpoint::decode(&bytes, path)?.ppo);
    }
    Ok(super::checkpoint::decode(&bytes, path)?)
}

/// Runs `host-sim export-critic`; returns what it wrote.
pub fn run(o: &ExportCriticOptions) -> Result<String> {
    let robot = plant::robots::load_named_in(&o.robots, &o.robot)?;
    let (checkpoint, victim_path, out) = o.resolved();
    let state = victim_state(&checkpoint)?;
    let exported = victim_body(&state, &robot.nominal_joint_angles, robot.action_scale);
    let victim = plant::victim::load_victim_for(&victim_path, &robot)?;
    let (ours, theirs) = (plant::victim::net_digest(exported.get()), plant::victim::net_digest(victim.get()));
    if ours != theirs {
        bail!(
            "{}: its actor exports to victim {ours:016x}, not {} ({theirs:016x}); the critic belongs to the checkpoint's victim",
            checkpoint.display(),
            victim_path.display()
        );
    }
    let critic = critic_body(&state.model);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    plant::image_io::write_image(&out, robot_id(&robot.name), critic.get())
        .with_context(|| format!("writing {}", out.display()))?;
    let manifest = serde_json::json!({
        "artifact": out.display().to_string(),
        "what": "the victim's PPO value network (34 -> 128 -> 128 -> 1), weights image kind 3 (VictimCritic), read by the critic attack",
        "command": o.command_line,
        "robot": robot.name,
        "checkpoint": checkpoint.display().to_string(),
        "ppo_iteration": state.iteration,
        "victim": victim_path.display().to_string(),
        "victim_digest": format!("{theirs:016x}"),
        "critic_digest": format!("{:016x}", plant::victim::net_digest(critic.get())),
        "input": "the victim-normalised observation (identity normaliser in the image)",
        "output": "V(s) in return units of the victim's training reward (gamma of the checkpoint's config)",
        "gamma": state.cfg.ppo.gamma,
    });
    let mpath = out.with_extension("manifest.json");
    plant::image_io::write_atomic(&mpath, serde_json::to_string_pretty(&manifest)?.as_bytes())
        .with_context(|| format!("writing {}", mpath.display()))?;
    Ok(format!(
        "wrote {} and {} (victim {theirs:016x}, PPO iteration {})\n",
        out.display(),
        mpath.display(),
        state.iteration
    ))
}
