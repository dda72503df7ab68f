//! Observation attacks: everything that perturbs the victim's observation inside the control
//! tick, behind one interface ([`Attack`]): [`single_step`] (Random, FGSM, single-step
//! R+FGSM), [`iterative`] (PGD, TPGD, EOT-PGD, R+FGSM, MI-, NI-, DI2-FGSM) and [`star`].
//! [`AttackSpec`] names them for reports and command lines; [`AnyAttack`] runs any of them
//! without dynamic dispatch.

pub mod iterative;
pub mod loss;
pub mod single_step;
pub mod star;

use self::iterative::{Iterative, Method};
use self::single_step::{Fgsm, RFgsmSingle, RandomNoise};
use self::star::{MaskBody, Star, StarParams};
use crate::obs::{NormObs, Perturbation, OBS_DIM};
use crate::policy::Policy;
use crate::rng::FirmwareRng;

/// The unit an attack budget was given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetUnit {
    /// Normalised-observation units: what the network sees (the default, as ATLA/SA-PPO).
    Normalised,
    /// Raw sensor units, converted per dimension through the policy's normaliser.
    Raw,
}

/// An L-infinity budget, per dimension, always held in normalised units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Largest |perturbation| per dimension (normalised units).
    pub eps: [f32; OBS_DIM],
    /// The unit the budget was stated in (for reports).
    pub unit: BudgetUnit,
    /// The scalar the budget was stated as, in `unit`.
    pub stated: f32,
}

impl Budget {
    /// `eps` in normalised units on every dimension (negative or NaN becomes 0).
    pub fn normalised(eps: f32) -> Self {
        let e = if eps > 0.0 { eps } else { 0.0 };
        Self { eps: [e; OBS_DIM], unit: BudgetUnit::Normalised, stated: e }
    }

    /// `eps` in raw sensor units on every dimension: `eps / std_i` in normalised units.
    pub fn raw(eps: f32, policy: &Policy<'_>) -> Self {
        let e = if eps > 0.0 { eps } else { 0.0 };
        let mut out = [0.0f32; OBS_DIM];
        for (o, s) in out.iter_mut().zip(policy.obs_std()) {
            *o = e / *s;
        }
        Self { eps: out, unit: BudgetUnit::Raw, stated: e }
    }

    /// Clamps `eta` into the budget box, value by value (NaN becomes 0, and so does every
    /// value whose bound is not a number `>= 0`).
    pub fn project(&self, eta: &mut Perturbation) {
        for (v, e) in eta.0.iter_mut().zip(&self.eps) {
            *v = crate::pd::clamp_symmetric(*v, *e);
        }
    }
}

/// What an attack sees in the control tick.
#[derive(Clone, Copy, Debug)]
pub struct AttackContext<'a, 'w> {
    /// The victim.
    pub policy: &'a Policy<'w>,
    /// The clean normalised observation.
    pub clean: &'a NormObs,
    /// The budget.
    pub budget: &'a Budget,
}

/// An observation attack: given the clean observation, the victim, an RNG and a budget, it
/// returns the perturbation it applies (normalised units, within the budget).
pub trait Attack {
    /// The perturbation for this tick.
    fn perturb(&mut self, ctx: &AttackContext<'_, '_>, rng: &mut FirmwareRng) -> Perturbation;
}

/// No attack: the zero perturbation, no RNG draws.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoAttack;

impl Attack for NoAttack {
    fn perturb(&mut self, _: &AttackContext<'_, '_>, _: &mut FirmwareRng) -> Perturbation {
        Perturbation::ZERO
    }
}

/// An attack by name and step count: what a report row or a command line names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttackSpec {
    /// No attack.
    None,
    /// Uniform noise.
    Random,
    /// FGSM.
    Fgsm,
    /// The original single-step R+FGSM.
    RFgsmSingle,
    /// An iterative attack.
    Iterative(Iterative),
    /// STAR with its learned mask.
    Star,
}

impl AttackSpec {
    /// The rows of the paper's tables, in order: No Attack, Random, FGSM, then DI2-FGSM,
    /// MI-FGSM, NI-FGSM, R+FGSM, PGD, TPGD, EOT-PGD at 10 and 20 steps, then STAR.
    pub const TABLE: [AttackSpec; 18] = {
        const fn it(method: Method, steps: u32) -> AttackSpec {
            AttackSpec::Iterative(Iterative { method, steps })
        }
        use Method::*;
        [
            AttackSpec::None,
            AttackSpec::Random,
            AttackSpec::Fgsm,
            it(Di2Fgsm, 10),
            it(MiFgsm, 10),
            it(NiFgsm, 10),
            it(RFgsm, 10),
            it(Pgd, 10),
            it(Tpgd, 10),
            it(EotPgd, 10),
            it(Di2Fgsm, 20),
            it(MiFgsm, 20),
            it(NiFgsm, 20),
            it(RFgsm, 20),
            it(Pgd, 20),
            it(Tpgd, 20),
            it(EotPgd, 20),
            AttackSpec::Star,
        ]
    };

    /// Command-line / report name, e.g. `pgd`, `mi-fgsm`, `star`.
    pub const fn name(&self) -> &'static str {
        match self {
            AttackSpec::None => "none",
            AttackSpec::Random => "random",
            AttackSpec::Fgsm => "fgsm",
            AttackSpec::RFgsmSingle => "rfgsm-single",
            AttackSpec::Star => "star",
            AttackSpec::Iterative(it) => match it.method {
                Method::Pgd => "pgd",
                Method::Tpgd => "tpgd",
                Method::EotPgd => "eot-pgd",
                Method::RFgsm => "rfgsm",
                Method::MiFgsm => "mi-fgsm",
                Method::NiFgsm => "ni-fgsm",
                Method::Di2Fgsm => "di2-fgsm",
            },
        }
    }

    /// Display name as in the paper, e.g. `PGD`, `MI-FGSM`, `No Attack`.
    pub const fn label(&self) -> &'static str {
        match self {
            AttackSpec::None => "No Attack",
            AttackSpec::Random => "Random",
            AttackSpec::Fgsm => "FGSM",
            AttackSpec::RFgsmSingle => "R+FGSM (single)",
            AttackSpec::Star => "STAR",
            AttackSpec::Iterative(it) => match it.method {
                Method::Pgd => "PGD",
                Method::Tpgd => "TPGD",
                Method::EotPgd => "EOT-PGD",
                Method::RFgsm => "R+FGSM",
                Method::MiFgsm => "MI-FGSM",
                Method::NiFgsm => "NI-FGSM",
                Method::Di2Fgsm => "DI2-FGSM",
            },
        }
    }

    /// Every name [`AttackSpec::parse`] accepts.
    pub const NAMES: [&'static str; 12] = [
        "none",
        "random",
        "fgsm",
        "rfgsm-single",
        "pgd",
        "tpgd",
        "eot-pgd",
        "rfgsm",
        "mi-fgsm",
        "ni-fgsm",
        "di2-fgsm",
        "star",
    ];

    /// Parses a name (see [`AttackSpec::NAMES`]); iterative attacks take `steps` (>= 1).
    pub fn parse(name: &str, steps: u32) -> Option<Self> {
        let it = |method| Some(AttackSpec::Iterative(Iterative { method, steps: steps.max(1) }));
        match name {
            "none" => Some(AttackSpec::None),
            "random" => Some(AttackSpec::Random),
            "fgsm" => Some(AttackSpec::Fgsm),
            "rfgsm-single" => Some(AttackSpec::RFgsmSingle),
            "star" => Some(AttackSpec::Star),
            "pgd" => it(Method::Pgd),
            "tpgd" => it(Method::Tpgd),
            "eot-pgd" => it(Method::EotPgd),
            "rfgsm" => it(Method::RFgsm),
            "mi-fgsm" => it(Method::MiFgsm),
            "ni-fgsm" => it(Method::NiFgsm),
            "di2-fgsm" => it(Method::Di2Fgsm),
            _ => None,
        }
    }

    /// Steps of an iterative attack; `None` for single-step ones.
    pub const fn steps(&self) -> Option<u32> {
        match self {
            AttackSpec::Iterative(it) => Some(it.steps),
            _ => None,
        }
    }

    /// Victim forward + input-gradient evaluations per control tick (besides the clean
    /// forward pass every attack and the policy itself need).
    pub const fn evaluations(&self) -> u32 {
        match self {
            AttackSpec::None | AttackSpec::Random => 0,
            AttackSpec::Fgsm | AttackSpec::RFgsmSingle | AttackSpec::Star => 1,
            AttackSpec::Iterative(it) => it.steps * it.method.evaluations_per_step(),
        }
    }
}

/// Why an attack could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttackError {
    /// STAR needs a mask network.
    MissingMask,
    /// The mask network failed validation.
    BadMask(crate::policy::BodyError),
}

/// Any attack, dispatched by `match` (no heap: STAR's state lives inline, hence the size).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum AnyAttack<'m> {
    /// No attack.
    None(NoAttack),
    /// Uniform noise.
    Random(RandomNoise),
    /// FGSM.
    Fgsm(Fgsm),
    /// Single-step R+FGSM.
    RFgsmSingle(RFgsmSingle),
    /// An iterative attack.
    Iterative(Iterative),
    /// STAR.
    Star(Star<'m>),
}

impl<'m> AnyAttack<'m> {
    /// Builds the attack a spec names (STAR takes the mask network and its parameters).
    pub fn new(spec: AttackSpec, mask: Option<&'m MaskBody>, star: StarParams) -> Result<Self, AttackError> {
        Ok(match spec {
            AttackSpec::None => AnyAttack::None(NoAttack),
            AttackSpec::Random => AnyAttack::Random(RandomNoise),
            AttackSpec::Fgsm => AnyAttack::Fgsm(Fgsm),
            AttackSpec::RFgsmSingle => AnyAttack::RFgsmSingle(RFgsmSingle),
            AttackSpec::Iterative(it) => AnyAttack::Iterative(it),
            AttackSpec::Star => {
                let mask = mask.ok_or(AttackError::MissingMask)?;
                AnyAttack::Star(Star::new(mask, star).map_err(AttackError::BadMask)?)
            }
        })
    }

    /// Starts an episode (STAR: the next mask comes from the uniform prior).
    pub fn begin_episode(&mut self) {
        if let AnyAttack::Star(s) = self {
            s.begin_episode();
        }
    }
}

impl Attack for AnyAttack<'_> {
    fn perturb(&mut self, ctx: &AttackContext<'_, '_>, rng: &mut FirmwareRng) -> Perturbation {
        match self {
            AnyAttack::None(a) => a.perturb(ctx, rng),
            AnyAttack::Random(a) => a.perturb(ctx, rng),
            AnyAttack::Fgsm(a) => a.perturb(ctx, rng),
            AnyAttack::RFgsmSingle(a) => a.perturb(ctx, rng),
            AnyAttack::Iterative(a) => a.perturb(ctx, rng),
            AnyAttack::Star(a) => a.perturb(ctx, rng),
        }
    }
}
