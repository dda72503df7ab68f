//! Which victim and mask an evaluation uses: `--victim` / `--mask` when given, else the
//! shipped `robots/<robot>/victim.img` and `robots/<robot>/mask.img`. A missing victim is
//! an error that says what to do; a missing default mask leaves the STAR row out with a
//! note; an explicit mask that cannot be read is an error.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use firmware::attack::star::MaskBody;
use firmware::policy::VictimBody;

use crate::params::Params;
use crate::robot_config::RobotConfig;
use crate::victim::{load_mask_for, nominal_victim, PolicyImage};

pub use crate::robots::{MASK_FILE, VICTIM_FILE};

/// A victim and where it came from.
pub struct VictimChoice {
    /// The weights: the fixed network or an imported policy.
    pub body: PolicyImage,
    /// `nominal` or the image path.
    pub source: String,
}

impl VictimChoice {
    /// The fixed network, for commands that run only it (`command` names the command in
    /// the error an imported policy gets).
    pub fn fixed(&self, command: &str) -> Result<&VictimBody> {
        self.body.fixed().ok_or_else(|| {
            anyhow::anyhow!(
                "{command} runs the shipped victims' network (a victim image, format 1); {} is an imported                  policy (format 2), which `run`, `eval`, `check` and `wcet --policy` take",
                self.source
            )
        })
    }
}

/// The mask, or why there is none.
pub enum MaskChoice {
    /// A mask image, read and checked.
    Loaded {
        /// The weights.
        body: Params<MaskBody>,
        /// The image path.
        path: PathBuf,
    },
    /// No mask: the STAR row is left out, with this note.
    Missing(String),
}

/// The victim: `explicit` (a path or `nominal`) or the shipped `default` image.
pub fn resolve_victim(explicit: Option<&str>, default: &Path, robot: &RobotConfig) -> Result<VictimChoice> {
    match explicit {
        Some("nominal") => {
            Ok(VictimChoice { body: PolicyImage::Fixed(nominal_victim(robot)), source: "nominal".into() })
        }
        Some(path) => load_victim_at(Path::new(path), robot),
        None if default.is_file() => load_victim_at(default, robot),
        None => bail!(
            "no trained victim for {} at {}: train and export one (host-sim train-victim), or pass \
             --victim PATH (or --victim nominal, the standing stand-in)",
            robot.name,
            default.display()
        ),
    }
}

fn load_victim_at(path: &Path, robot: &RobotConfig) -> Result<VictimChoice> {
    let body = crate::victim::load_for::<PolicyImage>(path, robot)?;
    Ok(VictimChoice { body, source: shown(path) })
}

pub use crate::workspace::shown;

/// The mask: `explicit` (must load) or the shipped `default` (left out with a note when
/// absent).
pub fn resolve_mask(explicit: Option<&Path>, default: &Path, robot: &RobotConfig) -> Result<MaskChoice> {
    let path = match explicit {
        Some(p) => p,
        None if default.is_file() => default,
        None => {
            return Ok(MaskChoice::Missing(format!(
                "STAR row skipped: no mask network for {} at {} (train one with host-sim train-star, \
                 or pass --mask PATH).",
                robot.name,
                shown(default)
            )))
        }
    };
    let body = load_mask_for(path, robot)?;
    Ok(MaskChoice::Loaded { body, path: path.to_path_buf() })
}
