//! What a trained artifact (a STAR mask, a defended victim) was trained against, read from
//! the manifest beside it, and the plain-words warnings when it is used otherwise: with
//! another budget unit, or against another victim than the one it was trained on. Such a
//! use still runs (it is a legitimate transfer experiment); the report says so.
//!
//! The manifest of `DIR/NAME.img` is `DIR/NAME.manifest.json` (the shipped layout), else
//! `DIR/manifest.json` (a trainer's output folder). Older manifests name the unit only as
//! `config.eps_normalised`; those are normalised-unit artifacts.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use firmware::attack::BudgetUnit;
use firmware::policy::VictimBody;

/// The shipped STAR mask for `unit` in a robot folder: `mask_<unit>.img` when present, else
/// `mask.img` (the mask of the robot's default unit).
pub fn default_mask_path(robot_dir: &Path, unit: BudgetUnit) -> PathBuf {
    let specific = robot_dir.join(format!("mask_{}.img", unit.name()));
    if specific.is_file() {
        specific
    } else {
        robot_dir.join("mask.img")
    }
}

/// What a manifest says about its artifact's training.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Provenance {
    /// The manifest read.
    pub manifest: PathBuf,
    /// The budget it was trained at, if recorded.
    pub eps: Option<f64>,
    /// The unit of that budget, if recorded.
    pub unit: Option<BudgetUnit>,
    /// Digest of the victim it was trained against (`victim::net_digest`), if recorded.
    pub victim_digest: Option<u64>,
}

/// The manifest file of `artifact`, if one exists.
pub fn manifest_path(artifact: &Path) -> Option<PathBuf> {
    let beside = artifact.with_extension("manifest.json");
    let folder = artifact.parent().map(|d| d.join("manifest.json"));
    [Some(beside), folder].into_iter().flatten().find(|p| p.is_file())
}

/// Reads the provenance of `artifact` (None without a readable manifest).
pub fn read(artifact: &Path) -> Option<Provenance> {
    let manifest = manifest_path(artifact)?;
    let doc: serde_json::Value = serde_json::from_slice(
        &crate::image_io::read_input(&manifest, crate::image_io::MAX_TEXT_BYTES).ok()?,
    )
    .ok()?;
    Some(parse(&doc, manifest))
}

/// The fields of a manifest document.
pub fn parse(doc: &serde_json::Value, manifest: PathBuf) -> Provenance {
    let legacy = doc["config"]["eps_normalised"].as_f64();
    let unit = doc["eps_unit"]
        .as_str()
        .or_else(|| doc["config"]["eps_unit"].as_str())
        .and_then(BudgetUnit::parse)
        .or(legacy.map(|_| BudgetUnit::Normalised));
    Provenance {
        manifest,
        eps: doc["eps"].as_f64().or_else(|| doc["config"]["eps"].as_f64()).or(legacy),
        unit,
        victim_digest: doc["victim_digest"].as_str().and_then(|s| u64::from_str_radix(s, 16).ok()),
    }
}

/// The warnings for using `what` (e.g. "STAR mask robots/anymal/mask.img") in `unit`
/// against `victim`: one sentence per mismatch, none when everything matches or the
/// manifest does not record it.
pub fn mismatches(p: &Provenance, what: &str, unit: BudgetUnit, victim_digest: u64) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(trained) = p.unit.filter(|u| *u != unit) {
        out.push(format!(
            "{what} was trained with eps in {} units and is used here in {} units: its selections were \
             learned for another budget shape (manifest {}).",
            trained.name(),
            unit.name(),
            p.manifest.display()
        ));
    }
    let used = victim_digest;
    if let Some(d) = p.victim_digest.filter(|d| *d != used) {
        out.push(format!(
            "{what} was trained against another victim (digest {d:016x}, this one {used:016x}): a transfer, \
             not the white-box setting of its training (manifest {}).",
            p.manifest.display()
        ));
    }
    out
}

/// A trained artifact in a robot folder whose manifest names another victim than the
/// folder's `victim.img`: results made with it would be passed off as the shipped victim's.
#[derive(Clone, Debug, PartialEq)]
pub struct Stale {
    /// The artifact.
    pub artifact: PathBuf,
    /// The victim digest its manifest names.
    pub trained_against: u64,
}

/// The artifacts (`*.img` beside `victim.img` and one folder below it, e.g. `training/*/`)
/// whose manifests name a victim digest other than `victim`'s, in path order. An artifact
/// whose manifest records no digest is not judged.
pub fn stale_artifacts(robot_dir: &Path, victim: &VictimBody) -> Vec<Stale> {
    let shipped = crate::victim::net_digest(victim);
    let mut images = images_in(robot_dir);
    if let Ok(dirs) = std::fs::read_dir(robot_dir.join("training")) {
        dirs.flatten().for_each(|d| images.extend(images_in(&d.path())));
    }
    images.sort();
    images
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n != "victim.img"))
        .filter_map(|artifact| {
            let d = read(&artifact)?.victim_digest.filter(|d| *d != shipped)?;
            Some(Stale { artifact, trained_against: d })
        })
        .collect()
}

fn images_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "img")).collect()
}

/// The error for [`stale_artifacts`]: which files, which victim they name, which is shipped.
pub fn stale_message(robot_dir: &Path, victim: &VictimBody, stale: &[Stale]) -> String {
    let shipped = crate::victim::net_digest(victim);
    let mut s = format!(
        "{}: {} trained artifact(s) name another victim than the shipped victim.img (digest {shipped:016x}); \
         results made with them would describe a victim that is not shipped. Retrain them against it \
         (scripts/retrain.sh), or remove them:",
        crate::workspace::shown(robot_dir),
        stale.len()
    );
    for x in stale {
        let _ = write!(
            s,
            "\n  {} (trained against {:016x})",
            crate::workspace::shown(&x.artifact),
            x.trained_against
        );
    }
    s
}

/// The warnings for a STAR mask image used in `unit` against the victim of `victim_digest`
/// ([`warn_if_mismatched`]): what `eval` and `run` print.
pub fn star_mask_warnings(mask: &Path, unit: BudgetUnit, victim_digest: u64) -> Vec<String> {
    warn_if_mismatched(mask, "STAR mask", unit, victim_digest)
}

/// [`mismatches`] for an artifact file, each also logged as a warning.
pub fn warn_if_mismatched(artifact: &Path, what: &str, unit: BudgetUnit, victim_digest: u64) -> Vec<String> {
    let Some(p) = read(artifact) else { return Vec::new() };
    let w = mismatches(&p, &format!("{what} {}", crate::workspace::shown(artifact)), unit, victim_digest);
    w.iter().for_each(|m| log::warn!("{m}"));
    w
}

#[cfg(test)]
mod tests {
    use firmware::pod::F32Pod;

    use super::*;
    use crate::params::Params;

    #[test]
    fn a_mask_trained_against_another_victim_gives_the_warning() {
        let victim = Params::<VictimBody>::zeroed();
        let doc = serde_json::json!({ "eps": 0.1, "eps_unit": "raw", "victim_digest": "0123456789abcdef" });
        let p = parse(&doc, "m.json".into());
        assert_eq!((p.unit, p.eps), (Some(BudgetUnit::Raw), Some(0.1)));
        let w = mismatches(&p, "STAR mask m.img", BudgetUnit::Raw, crate::victim::net_digest(victim.get()));
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("trained against another victim"), "{w:?}");
        // The same victim: no warning.
        let digest = format!("{:016x}", crate::victim::net_digest(victim.get()));
        let same = parse(&serde_json::json!({ "eps_unit": "raw", "victim_digest": digest }), "m.json".into());
        assert!(mismatches(&same, "m", BudgetUnit::Raw, crate::victim::net_digest(victim.get())).is_empty());
        assert_eq!(victim.get().as_flat().len(), VictimBody::LEN);
    }

    #[test]
    fn stale_artifacts_are_named_and_matching_ones_are_not() {
        let dir = std::env::temp_dir().join(format!("provenance-stale-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("training/old")).unwrap();
        let victim = Params::<VictimBody>::zeroed();
        let ours = format!("{:016x}", crate::victim::net_digest(victim.get()));
        let write = |rel: &str, digest: Option<&str>| {
            let img = dir.join(rel);
            std::fs::write(&img, b"x").unwrap();
            let doc = match digest {
                Some(d) => serde_json::json!({ "victim_digest": d }),
                None => serde_json::json!({}),
            };
            std::fs::write(img.with_extension("manifest.json"), doc.to_string()).unwrap();
        };
        write("victim.img", Some("0123456789abcdef"));
        write("mask.img", Some(&ours));
        write("defended.img", Some("0123456789abcdef"));
        write("undated.img", None);
        write("training/old/mask.img", Some("00000000000000ff"));
        let stale = stale_artifacts(&dir, victim.get());
        let names: Vec<_> =
            stale.iter().map(|s| s.artifact.strip_prefix(&dir).unwrap().to_path_buf()).collect();
        assert_eq!(names, [PathBuf::from("defended.img"), PathBuf::from("training/old/mask.img")]);
        assert_eq!(stale[1].trained_against, 0xff);
        let m = stale_message(&dir, victim.get(), &stale);
        assert!(m.contains("defended.img") && m.contains("00000000000000ff") && m.contains(&ours), "{m}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_mask_used_in_the_other_unit_gives_the_warning() {
        let victim = Params::<VictimBody>::zeroed();
        // The pre-unit manifests name only config.eps_normalised.
        let legacy = parse(&serde_json::json!({ "config": { "eps_normalised": 0.025 } }), "m.json".into());
        assert_eq!((legacy.unit, legacy.eps), (Some(BudgetUnit::Normalised), Some(0.025)));
        let w =
            mismatches(&legacy, "STAR mask m.img", BudgetUnit::Raw, crate::victim::net_digest(victim.get()));
        assert!(w.len() == 1 && w[0].contains("normalised units and is used here in raw units"), "{w:?}");
    }
}
