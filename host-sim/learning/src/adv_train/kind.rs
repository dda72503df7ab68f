//! Which firmware attack a trained head drives: the optimal attack (the head's action is the
//! perturbation, D = 34) or PA-AD (the head's action is a direction in action space,
//! D = 12, realised by the firmware's gradient actor).

use firmware::attack::learned::{HeadBody, HeadSampling};
use firmware::attack::optimal::OptimalAttack;
use firmware::attack::paad::PaAd;
use firmware::attack::Attack;
use firmware::image::ImageKind;
use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::policy::BodyError;

/// The learned attacks this trainer makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdversaryKind {
    /// ATLA's optimal attack: `eta = eps tanh(u)`, `u` the head's 34 outputs.
    Optimal,
    /// PA-AD: a 12-value direction, realised by sign steps on `d . mu(s')`.
    PaAd,
}

impl AdversaryKind {
    /// The command-line and file name: `optimal`, `pa-ad`.
    pub const fn name(self) -> &'static str {
        match self {
            AdversaryKind::Optimal => "optimal",
            AdversaryKind::PaAd => "pa-ad",
        }
    }

    /// The weights image kind the trained head is shipped as.
    pub const fn image_kind(self) -> ImageKind {
        match self {
            AdversaryKind::Optimal => ImageKind::OptimalAdversary,
            AdversaryKind::PaAd => ImageKind::PaAdDirector,
        }
    }

    /// The head's output width D.
    pub const fn width(self) -> usize {
        match self {
            AdversaryKind::Optimal => OBS_DIM,
            AdversaryKind::PaAd => NUM_JOINTS,
        }
    }

    /// The stored code (checkpoints): 1 optimal, 2 PA-AD.
    pub const fn code(self) -> u64 {
        match self {
            AdversaryKind::Optimal => 1,
            AdversaryKind::PaAd => 2,
        }
    }

    /// [`AdversaryKind::code`]'s inverse.
    pub fn from_code(code: u64) -> Option<Self> {
        match code {
            1 => Some(AdversaryKind::Optimal),
            2 => Some(AdversaryKind::PaAd),
            _ => None,
        }
    }
}

/// How a head of `D` outputs drives its firmware attack, as the trainer runs it (sampling
/// the head's Gaussian).
pub trait HeadDriver<const D: usize> {
    /// The firmware attack.
    type Attack<'a>: Attack + Send;
    /// The attack over `body`; `realiser_steps` for PA-AD.
    fn build(body: &HeadBody<D>, realiser_steps: u32) -> Result<Self::Attack<'_>, BodyError>;
    /// The head's action of the last tick and its mean (`None` before the first).
    fn last_action(attack: &Self::Attack<'_>) -> Option<([f32; D], [f32; D])>;
}

/// The optimal attack's driver (D = 34).
pub struct OptimalDriver;

impl HeadDriver<OBS_DIM> for OptimalDriver {
    type Attack<'a> = OptimalAttack<'a>;
    fn build(body: &HeadBody<OBS_DIM>, _: u32) -> Result<OptimalAttack<'_>, BodyError> {
        OptimalAttack::new(body, HeadSampling::Sample)
    }
    fn last_action(attack: &OptimalAttack<'_>) -> Option<([f32; OBS_DIM], [f32; OBS_DIM])> {
        attack.head().last_with_mean().copied()
    }
}

/// PA-AD's driver (D = 12).
pub struct PaAdDriver;

impl HeadDriver<NUM_JOINTS> for PaAdDriver {
    type Attack<'a> = PaAd<'a>;
    fn build(body: &HeadBody<NUM_JOINTS>, realiser_steps: u32) -> Result<PaAd<'_>, BodyError> {
        PaAd::new(body, realiser_steps, HeadSampling::Sample)
    }
    fn last_action(attack: &PaAd<'_>) -> Option<([f32; NUM_JOINTS], [f32; NUM_JOINTS])> {
        attack.head().last_with_mean().copied()
    }
}
