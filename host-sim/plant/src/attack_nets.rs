//! The networks of the attacks beyond the paper, as a robot folder ships them: the victim's
//! critic (`critic.img`, kind `VictimCritic`, any unit), the optimal attack's adversary
//! (`optimal.img`, kind `OptimalAdversary`) and PA-AD's director (`pa-ad.img`, kind
//! `PaAdDirector`), the last two trained in the robot's default budget unit
//! (`<name>_<unit>.img` when one was trained in another unit, as the STAR masks). A missing
//! file leaves its row out with a note, and so does one whose manifest names another victim
//! (a critic or a head belongs to the victim it was trained with); a file made for another
//! robot is an error; a head trained in another unit gives a warning.

use std::path::{Path, PathBuf};

use anyhow::Context;
use firmware::attack::critic::CriticBody;
use firmware::attack::optimal::AdversaryBody;
use firmware::attack::paad::DirectorBody;
use firmware::attack::star::MaskBody;
use firmware::attack::{AttackNets, BudgetUnit};
use firmware::image::ImageBody;

use crate::image_io::ImageBytes;
use crate::params::Params;
use crate::robot_config::RobotConfig;
use crate::victim::check_robot;

/// The shipped critic of a robot folder.
pub const CRITIC_FILE: &str = "critic.img";

/// One loaded network and the file it came from.
#[derive(Clone, Debug)]
pub struct Loaded<B: firmware::pod::F32Pod> {
    /// The weights.
    pub body: Params<B>,
    /// The image path.
    pub path: PathBuf,
}

/// The learned attacks' networks of one robot and unit.
#[derive(Clone, Debug, Default)]
pub struct LearnedNets {
    /// The victim's critic.
    pub critic: Option<Loaded<CriticBody>>,
    /// The optimal attack's adversary.
    pub adversary: Option<Loaded<AdversaryBody>>,
    /// PA-AD's director.
    pub director: Option<Loaded<DirectorBody>>,
    /// Plain-words notes: rows left out, heads trained in another unit or on another victim.
    pub notes: Vec<String>,
}

/// The shipped file of a learned head for `unit`: `<stem>_<unit>.img` when present, else
/// `<stem>.img` (trained in the robot's default unit).
pub fn default_head_path(robot_dir: &Path, stem: &str, unit: BudgetUnit) -> PathBuf {
    let specific = robot_dir.join(format!("{stem}_{}.img", unit.name()));
    if specific.is_file() {
        specific
    } else {
        robot_dir.join(format!("{stem}.img"))
    }
}

/// Reads an image of kind `B` made for `robot`; errors name the file.
pub fn load_image<B: ImageBody>(path: &Path, robot: &RobotConfig, what: &str) -> anyhow::Result<Params<B>> {
    let read = || -> anyhow::Result<_> {
        let bytes = ImageBytes::read(path)?;
        let image = bytes.parse::<B>()?;
        Ok((Params::copy_of(image.body), image.robot))
    };
    let (body, made_for) = read().with_context(|| format!("{what} {}", path.display()))?;
    check_robot(what, path, made_for, robot)?;
    Ok(body)
}

/// Where a learned network is looked for, and what it is called in notes.
struct Wanted<'p> {
    path: &'p Path,
    what: &'p str,
    row: &'p str,
}

fn optional<B: ImageBody>(
    w: Wanted<'_>,
    robot: &RobotConfig,
    unit: Option<BudgetUnit>,
    victim_digest: u64,
    notes: &mut Vec<String>,
) -> anyhow::Result<Option<Loaded<B>>> {
    let shown = crate::workspace::shown(w.path);
    if !w.path.is_file() {
        notes.push(format!("{} row skipped: no {} for {} at {shown}.", w.row, w.what, robot.name));
        return Ok(None);
    }
    let body = load_image(w.path, robot, w.what)?;
    if let Some(p) = crate::provenance::read(w.path) {
        if p.victim_digest.is_some_and(|d| d != victim_digest) {
            notes.push(format!(
                "{} row skipped: {} {shown} was trained against another victim.",
                w.row, w.what
            ));
            return Ok(None);
        }
        if let (Some(want), Some(got)) = (unit, p.unit) {
            if want != got {
                notes.push(format!(
                    "Warning: {} {shown} was trained with eps in {} units; this table is in {}.",
                    w.what,
                    got.name(),
                    want.name()
                ));
            }
        }
    }
    Ok(Some(Loaded { body, path: w.path.to_path_buf() }))
}

impl LearnedNets {
    /// The networks a robot folder ships for `unit`, checked against `robot`; warnings
    /// when a head's manifest names another victim (`victim_digest`) or unit.
    pub fn shipped(
        robot_dir: &Path,
        robot: &RobotConfig,
        unit: BudgetUnit,
        victim_digest: u64,
    ) -> anyhow::Result<Self> {
        let mut notes = Vec::new();
        let (critic_path, adv_path, dir_path) = (
            robot_dir.join(CRITIC_FILE),
            default_head_path(robot_dir, "optimal", unit),
            default_head_path(robot_dir, "pa-ad", unit),
        );
        let d = victim_digest;
        // A critic is unit-free: only its victim matters.
        let critic = Wanted { path: &critic_path, what: "victim critic", row: "Critic" };
        let critic = optional(critic, robot, None, d, &mut notes)?;
        let adversary = Wanted { path: &adv_path, what: "optimal-attack adversary", row: "Optimal" };
        let adversary = optional(adversary, robot, Some(unit), d, &mut notes)?;
        let director = Wanted { path: &dir_path, what: "PA-AD director", row: "PA-AD" };
        let director = optional(director, robot, Some(unit), d, &mut notes)?;
        Ok(Self { critic, adversary, director, notes })
    }

    /// The networks as the firmware attacks borrow them, with STAR's `mask`.
    pub fn nets<'a>(&'a self, mask: Option<&'a MaskBody>) -> AttackNets<'a> {
        AttackNets {
            mask,
            critic: self.critic.as_ref().map(|l| l.body.get()),
            adversary: self.adversary.as_ref().map(|l| l.body.get()),
            director: self.director.as_ref().map(|l| l.body.get()),
        }
    }

    /// The digest of each network (`None` where not loaded), as a shard's partial records
    /// them: `critic`, `adversary`, `director`.
    pub fn digests(&self) -> [(&'static str, Option<u64>); 3] {
        use crate::victim::net_digest;
        [
            ("critic", self.critic.as_ref().map(|l| net_digest(l.body.get()))),
            ("adversary", self.adversary.as_ref().map(|l| net_digest(l.body.get()))),
            ("director", self.director.as_ref().map(|l| net_digest(l.body.get()))),
        ]
    }

    /// The images loaded, as `(what, path)` (reports, digests).
    pub fn sources(&self) -> Vec<(&'static str, &Path)> {
        let mut v = Vec::new();
        if let Some(l) = &self.critic {
            v.push(("critic", l.path.as_path()));
        }
        if let Some(l) = &self.adversary {
            v.push(("adversary", l.path.as_path()));
        }
        if let Some(l) = &self.director {
            v.push(("director", l.path.as_path()));
        }
        v
    }
}
