//! The adaptive attacks of a defense table: the learned attacks (STAR's mask, the critic,
//! the optimal attack's adversary, PA-AD's director) retrained against the defended victim,
//! as a folder beside it holds them (`<defended stem>-adaptive/`: `mask.img`, `critic.img`,
//! `optimal.img`, `pa-ad.img`, each with its manifest). The shipped networks were trained
//! against the original victim, so against a defended one they are transfer attacks; an
//! attacker who knows the defense retrains them (`train-adversary --adapt-from`,
//! `train-star --adapt-from`, `export-critic` of the defense checkpoint). Each network is
//! taken only if its manifest names the defended victim; the rest are left out with a note.

use std::path::{Path, PathBuf};

use anyhow::Result;
use firmware::attack::star::MaskBody;
use firmware::attack::{AttackNets, AttackSpec, BudgetUnit};

use crate::attack_nets::LearnedNets;
use crate::eval::inputs::{resolve_mask, shown, MaskChoice, MASK_FILE};
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// The learned attacks retrained against one defended victim.
#[derive(Clone, Debug, Default)]
pub struct AdaptiveAttacks {
    /// The folder they were read from (shown in reports).
    pub source: String,
    /// The critic, adversary and director (each `None` where absent or not the defended
    /// victim's).
    pub nets: LearnedNets,
    /// STAR's mask, retrained.
    pub mask: Option<Params<MaskBody>>,
    /// Plain-words notes: what was left out, and why.
    pub notes: Vec<String>,
}

/// Where a defended image's adaptive attacks live by default: `<folder>/<stem>-adaptive/`
/// beside it (`robots/anymal/defended-adaptive/` for `robots/anymal/defended.img`).
pub fn default_dir(defended: &Path) -> PathBuf {
    let stem = defended.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    defended.with_file_name(format!("{stem}-adaptive"))
}

impl AdaptiveAttacks {
    /// Reads `dir` for `robot`: networks whose manifests name the victim of digest
    /// `defended` (the budget unit `unit` as the table's). A missing folder is no error:
    /// the table then has transfer rows only, and says so.
    pub fn load(dir: &Path, robot: &RobotConfig, unit: BudgetUnit, defended: u64) -> Result<Self> {
        let source = shown(dir);
        if !dir.is_dir() {
            let note = format!(
                "No learned attack was retrained against the defended victim (no folder {source}): its learned rows are transfer attacks only."
            );
            return Ok(Self { source, notes: vec![note], ..Self::default() });
        }
        let nets = LearnedNets::shipped(dir, robot, unit, defended)?;
        let mut notes: Vec<String> = nets.notes.iter().map(|n| format!("Adaptive: {n}")).collect();
        let mask = match resolve_mask(None, &dir.join(MASK_FILE), robot)? {
            MaskChoice::Loaded { body, path } => {
                let trained_against = crate::provenance::read(&path).and_then(|p| p.victim_digest);
                if trained_against == Some(defended) {
                    Some(body)
                } else {
                    notes.push(format!(
                        "Adaptive: STAR row skipped: {} was not trained against the defended victim (its manifest says so, or is missing).",
                        shown(&path)
                    ));
                    None
                }
            }
            MaskChoice::Missing(note) => {
                notes.push(format!("Adaptive: {note}"));
                None
            }
        };
        Ok(Self { source, nets, mask, notes })
    }

    /// The networks as the firmware attacks borrow them.
    pub fn nets(&self) -> AttackNets<'_> {
        self.nets.nets(self.mask.as_ref().map(Params::get))
    }

    /// Whether any network was taken.
    pub fn is_empty(&self) -> bool {
        self.mask.is_none() && self.nets.sources().is_empty()
    }

    /// The digest of each network, prefixed `adaptive_` (a shard's partial records them).
    pub fn digests(&self) -> Vec<(String, Option<u64>)> {
        let mask = self.mask.as_ref().map(|m| crate::victim::mask_digest(m.get()));
        std::iter::once(("mask", mask))
            .chain(self.nets.digests())
            .map(|(what, d)| (format!("adaptive_{what}"), d))
            .collect()
    }
}

/// The rows an adaptive plan runs: of `runnable` (the plan's runnable rows, in table order),
/// STAR and the learned attacks.
pub fn rows(runnable: Vec<AttackSpec>) -> Vec<AttackSpec> {
    runnable.into_iter().filter(|s| *s == AttackSpec::Star || AttackSpec::LEARNED.contains(s)).collect()
}
