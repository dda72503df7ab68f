//! Where the evaluated networks come from: the `nominal` stand-in victim (holds the
//! standing pose) or a weights image file; STAR mask images.
//!
//! Every artifact a command reads for a robot, a victim, a defended victim or a STAR mask
//! image, a PPO or defense checkpoint, goes through [`load_for`]: the format's own checks
//! (magic, CRC, kind, shapes, finite values) and then [`check_robot`], one rule for all: an
//! artifact made for another robot is refused; one that names no robot (an image tagged
//! `Unspecified`, a version-1 PPO checkpoint) is used with a warning.

use std::path::Path;

use anyhow::{bail, Context};

use firmware::attack::star::MaskBody;
use firmware::image::{ImageBody, RobotId};
use firmware::imported::{ImportedControl, ImportedPolicy};
use firmware::pod::F32Pod;
use firmware::policy::{ControlPolicy, Policy, VictimBody};
use firmware::shaped_image::ShapedParts;

use crate::image_io::{ImageBytes, ImageFileError};
use crate::params::Params;
use crate::robot_config::RobotConfig;

/// A victim whose output is always 0, so its targets are the nominal pose: zero weights and
/// biases, `obs_mean` 0, `obs_var` 1, `out_offset` = the robot's nominal joint angles (rad),
/// `out_scale` = its action scale (rad per unit), `out_std` 1.
pub fn nominal_victim(robot: &RobotConfig) -> Params<VictimBody> {
    let mut p = Params::<VictimBody>::zeroed();
    let body = p.get_mut();
    body.obs_var = [1.0; 34];
    body.out_offset = robot.nominal_joint_angles;
    body.out_scale = [robot.action_scale; 12];
    body.out_std = [1.0; 12];
    p
}

/// A policy's weights as read: the shipped victims' fixed network (a victim image, format
/// 1) or an imported one (a shaped image, format 2; `host-sim import`).
#[derive(Clone, Debug)]
pub enum PolicyImage {
    /// The fixed 34 -> 128 -> 128 -> 12 network.
    Fixed(Params<VictimBody>),
    /// An imported policy's image bytes (parsed and checked when read).
    Imported(ImageBytes),
}

/// A borrowed [`PolicyImage`]: what evaluation setups carry.
#[derive(Clone, Copy, Debug)]
// The imported view carries its shape and layout inline (a few hundred bytes, copied with the
// setup), so that it borrows nothing but the image.
#[allow(clippy::large_enum_variant)]
pub enum PolicyRef<'a> {
    /// The fixed network.
    Fixed(&'a VictimBody),
    /// An imported policy's parts, viewed in its image.
    Imported(ShapedParts<'a>),
}

impl PolicyImage {
    /// Reads a victim or shaped policy image (checked: magic, CRC, kind, shapes, values,
    /// and that the firmware can run an imported policy); returns it and its robot.
    pub fn read(path: &Path) -> anyhow::Result<(Self, RobotId)> {
        let bytes = ImageBytes::read(path)?;
        let robot = match bytes.parse_policy()? {
            crate::image_io::PolicyImage::Victim(img) => {
                return Ok((Self::Fixed(Params::copy_of(img.body)), img.robot))
            }
            crate::image_io::PolicyImage::Shaped(img) => {
                ImportedPolicy::new(&img.parts).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                img.robot
            }
        };
        Ok((Self::Imported(bytes), robot))
    }

    /// The borrowed view.
    pub fn as_ref(&self) -> PolicyRef<'_> {
        match self {
            Self::Fixed(body) => PolicyRef::Fixed(body.get()),
            // Parsed and checked in `read`; the same bytes parse again.
            Self::Imported(bytes) => match firmware::shaped_image::parse(bytes.bytes()) {
                Ok(img) => PolicyRef::Imported(img.parts),
                Err(_) => unreachable!("a shaped image that parsed once parses again"),
            },
        }
    }

    /// The fixed network, if it is one.
    pub fn fixed(&self) -> Option<&VictimBody> {
        match self {
            Self::Fixed(body) => Some(body.get()),
            Self::Imported(_) => None,
        }
    }
}

/// Runs code generic over the policy type: [`PolicyRef::visit`] calls it with the
/// controller policy of the image (the fixed victim's or an imported one).
pub trait PolicyVisitor {
    /// What the visit returns.
    type Out;
    /// Called with the policy.
    fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out;
}

impl<'a> PolicyRef<'a> {
    /// Raw units per normalised unit of each observation dimension (for budgets).
    pub fn obs_std(&self) -> [f32; 34] {
        match self {
            Self::Fixed(body) => body.input_std(),
            Self::Imported(parts) => match ImportedPolicy::new(parts) {
                Ok(p) => p.obs_std(),
                Err(_) => [1.0; 34],
            },
        }
    }

    /// The per-dimension bounds of `spec` for this policy (through its normaliser).
    pub fn budget(&self, spec: &firmware::attack::BudgetSpec) -> firmware::attack::Budget {
        spec.resolve_with_std(&self.obs_std())
    }

    /// The fixed network, if it is one.
    pub fn fixed(&self) -> Option<&'a VictimBody> {
        match self {
            Self::Fixed(body) => Some(body),
            Self::Imported(_) => None,
        }
    }

    /// FNV-1a digest of the network ([`net_digest`] for a fixed victim; for an imported
    /// one, its shape, activations, layout and every value).
    pub fn digest(&self) -> u64 {
        match self {
            Self::Fixed(body) => net_digest(*body),
            Self::Imported(p) => {
                let mut d = firmware::digest::Digest::default();
                for l in p.shape.layers() {
                    d.bytes(&[l.inputs.to_le_bytes(), l.outputs.to_le_bytes()].concat());
                    d.bytes(format!("{:?}", l.activation).as_bytes());
                }
                for s in p.layout.sources() {
                    d.f32s(&[f32::from(s.kind.code()), s.scale, s.offset, s.kind.param()]);
                }
                for part in [p.obs_mean, p.obs_var, p.out_offset, p.out_scale, p.out_std, p.params] {
                    d.f32s(part);
                }
                d.value()
            }
        }
    }

    /// Calls `visitor` with the policy the controller runs, or says why the firmware
    /// refuses it.
    pub fn visit<V: PolicyVisitor>(&self, visitor: V) -> Result<V::Out, String> {
        match self {
            Self::Fixed(body) => Ok(visitor.visit(Policy::new(body).map_err(|e| format!("{e:?}"))?)),
            Self::Imported(parts) => {
                let policy = ImportedPolicy::new(parts).map_err(|e| e.to_string())?;
                Ok(visitor.visit(ImportedControl::new(policy)))
            }
        }
    }
}

/// A network read from a weights image, with the robot the image names.
#[derive(Clone, Debug)]
pub struct LoadedNet<B: F32Pod> {
    /// The weights and statistics.
    pub body: Params<B>,
    /// The robot the image was made for.
    pub robot: RobotId,
}

/// Reads a victim weights image (checked: magic, CRC, kind, shapes, finite values).
pub fn load_victim(path: &Path) -> Result<LoadedNet<VictimBody>, ImageFileError> {
    load(path)
}

/// Reads a STAR mask weights image (same checks as [`load_victim`]).
pub fn load_mask(path: &Path) -> Result<LoadedNet<MaskBody>, ImageFileError> {
    load(path)
}

fn load<B: ImageBody>(path: &Path) -> Result<LoadedNet<B>, ImageFileError> {
    let bytes = ImageBytes::read(path)?;
    let image = bytes.parse::<B>()?;
    Ok(LoadedNet { body: Params::copy_of(image.body), robot: image.robot })
}

/// FNV-1a digest of a network's values (the victim and mask digests manifests record).
pub fn net_digest<B: F32Pod>(body: &B) -> u64 {
    let mut d = firmware::digest::Digest::default();
    d.f32s(body.as_flat());
    d.value()
}

/// [`net_digest`] of a STAR mask.
pub fn mask_digest(mask: &MaskBody) -> u64 {
    net_digest(mask)
}

/// Something read from a file that names the robot it was made for.
pub trait Artifact: Sized {
    /// What it is, in messages (`victim image`, `PPO checkpoint`).
    const WHAT: &'static str;

    /// Reads `path` with every check its format has (magic, CRC, kind, shapes, values);
    /// returns it and the robot it names.
    fn read(path: &Path) -> anyhow::Result<(Self, RobotId)>;
}

impl Artifact for Params<VictimBody> {
    const WHAT: &'static str = "victim image";

    fn read(path: &Path) -> anyhow::Result<(Self, RobotId)> {
        let net = load_victim(path)?;
        Ok((net.body, net.robot))
    }
}

impl Artifact for PolicyImage {
    const WHAT: &'static str = "victim image";

    fn read(path: &Path) -> anyhow::Result<(Self, RobotId)> {
        PolicyImage::read(path)
    }
}

impl Artifact for Params<MaskBody> {
    const WHAT: &'static str = "STAR mask image";

    fn read(path: &Path) -> anyhow::Result<(Self, RobotId)> {
        let net = load_mask(path)?;
        Ok((net.body, net.robot))
    }
}

/// Reads the artifact at `path` and checks that it was made for `robot` ([`check_robot`]);
/// errors name the file and what it is.
pub fn load_for<A: Artifact>(path: &Path, robot: &RobotConfig) -> anyhow::Result<A> {
    let (artifact, made_for) = A::read(path).with_context(|| format!("{} {}", A::WHAT, path.display()))?;
    check_robot(A::WHAT, path, made_for, robot)?;
    Ok(artifact)
}

/// A victim (or defended victim) image for `robot`.
pub fn load_victim_for(path: &Path, robot: &RobotConfig) -> anyhow::Result<Params<VictimBody>> {
    load_for(path, robot)
}

/// A STAR mask image for `robot`.
pub fn load_mask_for(path: &Path, robot: &RobotConfig) -> anyhow::Result<Params<MaskBody>> {
    load_for(path, robot)
}

/// The one robot rule: `made_for` must be `robot`'s tag; an artifact that names no robot is
/// accepted with a warning (it cannot be checked).
pub fn check_robot(what: &str, path: &Path, made_for: RobotId, robot: &RobotConfig) -> anyhow::Result<()> {
    if made_for == RobotId::Unspecified {
        log::warn!("{what} {} names no robot: it cannot be checked against {}", path.display(), robot.name);
        return Ok(());
    }
    if !fits_robot(made_for, &robot.name) {
        bail!("{what} {}: made for {}, not {}", path.display(), robot_label(made_for), robot.name);
    }
    Ok(())
}

/// The robot a tag names, as robot folders are named (`anymal`, `aliengo`).
pub fn robot_label(id: RobotId) -> &'static str {
    match id {
        RobotId::Unspecified => "no robot",
        RobotId::Anymal => "anymal (ANYmal)",
        RobotId::Aliengo => "aliengo (Aliengo)",
    }
}

/// Whether an image made for `image` may drive the robot named `robot` (an image tied to
/// no robot fits any).
pub fn fits_robot(image: RobotId, robot: &str) -> bool {
    match image {
        RobotId::Unspecified => true,
        RobotId::Anymal => robot == "anymal",
        RobotId::Aliengo => robot == "aliengo",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_robot_rule_for_every_artifact() {
        let anymal = crate::robots::load_named("anymal").unwrap();
        let p = Path::new("x.img");
        assert!(check_robot("victim image", p, RobotId::Anymal, &anymal).is_ok());
        assert!(check_robot("victim image", p, RobotId::Unspecified, &anymal).is_ok());
        let e = check_robot("PPO checkpoint", p, RobotId::Aliengo, &anymal).unwrap_err().to_string();
        assert!(
            e.contains("PPO checkpoint x.img") && e.contains("aliengo") && e.contains("not anymal"),
            "{e}"
        );
    }

    #[test]
    fn a_mask_is_not_a_victim() {
        let anymal = crate::robots::load_named("anymal").unwrap();
        let mask = anymal.robot_dir().join("mask.img");
        let e = format!("{:#}", load_victim_for(&mask, &anymal).unwrap_err());
        assert!(e.contains("victim image") && e.contains("mask.img"), "{e}");
    }
}
