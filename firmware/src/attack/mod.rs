//! Observation attacks: everything that perturbs the victim's observation inside the control
//! tick, behind one interface ([`Attack`]): [`single_step`] (Random, FGSM, single-step
//! R+FGSM), [`iterative`] (PGD, TPGD, EOT-PGD, R+FGSM, MI-, NI-, DI2-FGSM, MAD) and [`star`];
//! beyond the paper, the attacks that carry a network of their own: [`critic`] (the victim's
//! value function), [`optimal`] (a learned perturbation) and [`paad`] (a learned direction
//! and a gradient realiser), over [`learned`]'s shared head. [`AttackSpec`] names them for
//! reports and command lines; [`AnyAttack`] runs any of them without dynamic dispatch, with
//! the networks they need in [`AttackNets`]. [`adaptive`]'s [`MonitorAware`](adaptive::MonitorAware)
//! wraps any of them into an attack that knows the sensor-consistency monitor.

pub mod adaptive;
pub mod critic;
pub mod iterative;
pub mod learned;
pub mod loss;
pub mod optimal;
pub mod paad;
pub mod single_step;
pub mod star;

use self::critic::{CriticAttack, CriticBody};
use self::iterative::{Iterative, Method};
use self::learned::HeadSampling;
use self::optimal::{AdversaryBody, OptimalAttack};
use self::paad::{DirectorBody, PaAd};
use self::single_step::{Fgsm, RFgsmSingle, RandomNoise};
use self::star::{MaskBody, Star, StarParams};
use crate::obs::{NormObs, Perturbation, OBS_DIM};
use crate::policy::ControlPolicy;
use crate::rng::FirmwareRng;

/// Most steps an iterative attack may take: what [`AttackSpec::parse_checked`] and the link's
/// `Begin` decoder (`firmware::link::msg::BeginMsg::decode_checked`) accept.
///
/// Why 100: an iterative attack runs all its steps inside every control tick, so its step count
/// is work per tick that a `Begin` message sets. One step costs one victim forward pass and
/// input gradient, about 145 k instructions, 0.36 M modelled cycles, 2.2 ms at 168 MHz on the
/// Cortex-M4F cost model of `host-sim wcet` (PGD-10 22.6 ms, PGD-20 43.2 ms per tick), twice
/// that for EOT-PGD. The
/// paper's tables use 10 and 20 steps; 100 (5x the paper's largest) keeps room for step-count
/// studies while bounding a tick at about 0.22 s (EOT-PGD-100: 0.43 s) of modelled MCU time,
/// 22-43 control periods of 10 ms: far over the deadline (timing mode counts a miss), but an
/// answer to every sensor frame well inside the host's 5 s reply timeout, where `u32::MAX`
/// steps would stall the controller for months per tick.
pub const MAX_ATTACK_STEPS: u32 = 100;

/// The largest attack budget `eps` taken (in either unit): the host's `--eps` bound and the
/// link's `Begin` bound, far above any budget that leaves the victim an observation to act
/// on. A budget is a finite number in `[0, MAX_EPS]`.
pub const MAX_EPS: f32 = 100.0;

/// Why [`AttackSpec::parse_checked`] refused a name and step count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParseAttackError {
    /// Not one of [`AttackSpec::NAMES`].
    UnknownName,
    /// A step count of 0.
    ZeroSteps,
    /// A step count over [`MAX_ATTACK_STEPS`] (the count given).
    TooManySteps(u32),
}

impl core::fmt::Display for ParseAttackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::UnknownName => f.write_str("unknown attack name"),
            Self::ZeroSteps => f.write_str("attack steps must be at least 1"),
            Self::TooManySteps(n) => write!(f, "{n} attack steps: at most {MAX_ATTACK_STEPS}"),
        }
    }
}

impl core::error::Error for ParseAttackError {}

/// The unit an attack budget was given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetUnit {
    /// Normalised-observation units: what the network sees (the default, as ATLA/SA-PPO).
    Normalised,
    /// Raw sensor units, converted per dimension through the policy's normaliser.
    Raw,
}

impl BudgetUnit {
    /// Every unit, in the order reports list them.
    pub const ALL: [BudgetUnit; 2] = [BudgetUnit::Raw, BudgetUnit::Normalised];

    /// The name reports, command lines and `robot.toml` use: `raw` or `normalised`.
    pub const fn name(self) -> &'static str {
        match self {
            BudgetUnit::Normalised => "normalised",
            BudgetUnit::Raw => "raw",
        }
    }

    /// Parses [`BudgetUnit::name`]'s output.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "normalised" => Some(BudgetUnit::Normalised),
            "raw" => Some(BudgetUnit::Raw),
            _ => None,
        }
    }
}

/// A budget as a user states it: one scalar `eps` in a unit. [`BudgetSpec::resolve`] turns
/// it into the per-dimension bounds an attack applies, through the victim's normaliser.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetSpec {
    /// The L-infinity bound, in `unit` (raw: the sensor's own units per dimension, e.g. m/s,
    /// rad, rad/s; normalised: the network's input units).
    pub eps: f32,
    /// The unit `eps` is stated in.
    pub unit: BudgetUnit,
}

impl BudgetSpec {
    /// `eps` in `unit`.
    pub const fn new(eps: f32, unit: BudgetUnit) -> Self {
        Self { eps, unit }
    }

    /// The same unit, `eps` times `factor` (budget sweeps, budget-matched baselines).
    pub fn scaled(self, factor: f32) -> Self {
        Self { eps: self.eps * factor, ..self }
    }

    /// The per-dimension bounds for a victim whose normaliser divides by `obs_std` (raw units
    /// per normalised unit; [`Policy::obs_std`](crate::policy::Policy::obs_std)).
    pub fn resolve_with_std(&self, obs_std: &[f32; OBS_DIM]) -> Budget {
        match self.unit {
            BudgetUnit::Normalised => Budget::normalised(self.eps),
            BudgetUnit::Raw => Budget::raw_with_std(self.eps, obs_std),
        }
    }

    /// The per-dimension bounds against `policy`.
    pub fn resolve(&self, policy: &impl ControlPolicy) -> Budget {
        self.resolve_with_std(policy.obs_std())
    }

    /// The per-dimension bounds for the victim `body` (its normaliser's divisors).
    pub fn resolve_for(&self, body: &crate::policy::VictimBody) -> Budget {
        self.resolve_with_std(&body.input_std())
    }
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
    pub fn raw(eps: f32, policy: &impl ControlPolicy) -> Self {
        Self::raw_with_std(eps, policy.obs_std())
    }

    /// `eps` in raw sensor units on every dimension, for a normaliser dividing by `obs_std`
    /// (a divisor that is not a number `> 0` gives a bound of 0 on its dimension).
    pub fn raw_with_std(eps: f32, obs_std: &[f32; OBS_DIM]) -> Self {
        let e = if eps > 0.0 { eps } else { 0.0 };
        let mut out = [0.0f32; OBS_DIM];
        for (o, s) in out.iter_mut().zip(obs_std) {
            let b = e / *s;
            *o = if b.is_finite() && b >= 0.0 { b } else { 0.0 };
        }
        Self { eps: out, unit: BudgetUnit::Raw, stated: e }
    }

    /// The budget as stated (scalar and unit).
    pub fn spec(&self) -> BudgetSpec {
        BudgetSpec::new(self.stated, self.unit)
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
#[derive(Debug)]
pub struct AttackContext<'a, P> {
    /// The victim.
    pub policy: &'a P,
    /// The clean normalised observation.
    pub clean: &'a NormObs,
    /// The budget.
    pub budget: &'a Budget,
}

/// An observation attack: given the clean observation, the victim, an RNG and a budget, it
/// returns the perturbation it applies (normalised units, within the budget).
pub trait Attack {
    /// The perturbation for this tick.
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation;

    /// Starts an episode (what an attack keeps across ticks starts afresh; STAR: the next
    /// mask comes from the uniform prior). Nothing by default.
    fn begin_episode(&mut self) {}
}

impl<P> Clone for AttackContext<'_, P> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<P> Copy for AttackContext<'_, P> {}

/// No attack: the zero perturbation, no RNG draws.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoAttack;

impl Attack for NoAttack {
    fn perturb<P: ControlPolicy>(&mut self, _: &AttackContext<'_, P>, _: &mut FirmwareRng) -> Perturbation {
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
    /// The critic attack: `steps` sign steps down the victim's value function.
    Critic {
        /// Sign steps per tick (step size eps / steps).
        steps: u32,
    },
    /// The optimal attack (ATLA): a learned perturbation `eps tanh(nu(s))`.
    Optimal,
    /// PA-AD: a learned action-space direction, realised by `steps` sign steps.
    PaAd {
        /// Realiser steps per tick (step size eps / steps).
        steps: u32,
    },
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

    /// The attacks beyond the paper's baselines, appended to the tables below its 18 rows:
    /// MAD (SA-MDP's maximal action difference) at 10 and 20 steps.
    pub const BEYOND: [AttackSpec; 2] = [
        AttackSpec::Iterative(Iterative { method: Method::Mad, steps: 10 }),
        AttackSpec::Iterative(Iterative { method: Method::Mad, steps: 20 }),
    ];

    /// The attacks beyond the paper that carry a network of their own (appended after
    /// [`AttackSpec::BEYOND`] when the networks are at hand): the critic attack at 10 steps,
    /// the optimal attack, PA-AD at 10 realiser steps.
    pub const LEARNED: [AttackSpec; 3] =
        [AttackSpec::Critic { steps: 10 }, AttackSpec::Optimal, AttackSpec::PaAd { steps: 10 }];

    /// Command-line / report name, e.g. `pgd`, `mi-fgsm`, `star`.
    pub const fn name(&self) -> &'static str {
        match self {
            AttackSpec::None => "none",
            AttackSpec::Random => "random",
            AttackSpec::Fgsm => "fgsm",
            AttackSpec::RFgsmSingle => "rfgsm-single",
            AttackSpec::Star => "star",
            AttackSpec::Critic { .. } => "critic",
            AttackSpec::Optimal => "optimal",
            AttackSpec::PaAd { .. } => "pa-ad",
            AttackSpec::Iterative(it) => match it.method {
                Method::Pgd => "pgd",
                Method::Tpgd => "tpgd",
                Method::EotPgd => "eot-pgd",
                Method::RFgsm => "rfgsm",
                Method::MiFgsm => "mi-fgsm",
                Method::NiFgsm => "ni-fgsm",
                Method::Di2Fgsm => "di2-fgsm",
                Method::Mad => "mad",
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
            AttackSpec::Critic { .. } => "Critic",
            AttackSpec::Optimal => "Optimal",
            AttackSpec::PaAd { .. } => "PA-AD",
            AttackSpec::Iterative(it) => match it.method {
                Method::Pgd => "PGD",
                Method::Tpgd => "TPGD",
                Method::EotPgd => "EOT-PGD",
                Method::RFgsm => "R+FGSM",
                Method::MiFgsm => "MI-FGSM",
                Method::NiFgsm => "NI-FGSM",
                Method::Di2Fgsm => "DI2-FGSM",
                Method::Mad => "MAD",
            },
        }
    }

    /// Every name [`AttackSpec::parse`] accepts.
    pub const NAMES: [&'static str; 16] = [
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
        "mad",
        "critic",
        "optimal",
        "pa-ad",
    ];

    /// Parses a name (see [`AttackSpec::NAMES`]); iterative attacks take `steps` (>= 1).
    ///
    /// Kept for compatibility: a step count of 0 becomes 1 and no upper bound is checked.
    /// Input from outside (a command line, the link) goes through
    /// [`AttackSpec::parse_checked`].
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
            "mad" => it(Method::Mad),
            "critic" => Some(AttackSpec::Critic { steps: steps.max(1) }),
            "optimal" => Some(AttackSpec::Optimal),
            "pa-ad" => Some(AttackSpec::PaAd { steps: steps.max(1) }),
            _ => None,
        }
    }

    /// Parses a name (see [`AttackSpec::NAMES`]) and a step count in
    /// `1..=`[`MAX_ATTACK_STEPS`]. The count is checked for every attack, the single-step
    /// ones included (which ignore it), so that one rule holds for every name; the name is
    /// checked first.
    pub fn parse_checked(name: &str, steps: u32) -> Result<Self, ParseAttackError> {
        let spec = Self::parse(name, steps).ok_or(ParseAttackError::UnknownName)?;
        match steps {
            0 => Err(ParseAttackError::ZeroSteps),
            n if n > MAX_ATTACK_STEPS => Err(ParseAttackError::TooManySteps(n)),
            _ => Ok(spec),
        }
    }

    /// Steps of an iterative attack (the critic attack's and PA-AD's included); `None` for
    /// single-step ones.
    pub const fn steps(&self) -> Option<u32> {
        match self {
            AttackSpec::Iterative(it) => Some(it.steps),
            AttackSpec::Critic { steps } | AttackSpec::PaAd { steps } => Some(*steps),
            _ => None,
        }
    }

    /// Victim forward + input-gradient evaluations per control tick (besides the clean
    /// forward pass every attack and the policy itself need; the critic attack's are of the
    /// critic, a network of the victim's size; the learned heads' small passes not counted).
    pub const fn evaluations(&self) -> u32 {
        match self {
            AttackSpec::None | AttackSpec::Random | AttackSpec::Optimal => 0,
            AttackSpec::Critic { steps } | AttackSpec::PaAd { steps } => *steps,
            AttackSpec::Fgsm | AttackSpec::RFgsmSingle | AttackSpec::Star => 1,
            AttackSpec::Iterative(it) => it.steps.saturating_mul(it.method.evaluations_per_step()),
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
    /// The attack needs a network that was not given (the image kind it reads).
    MissingNetwork(crate::image::ImageKind),
    /// A network failed validation (its image kind, and why).
    BadNetwork(crate::image::ImageKind, crate::policy::BodyError),
}

/// The networks the attacks beyond a plain gradient read, each borrowed (in flash on the
/// MCU); an attack whose network is `None` cannot be built ([`AttackError::MissingNetwork`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct AttackNets<'m> {
    /// STAR's mask network.
    pub mask: Option<&'m MaskBody>,
    /// The victim's value network (the critic attack).
    pub critic: Option<&'m CriticBody>,
    /// The optimal attack's adversary.
    pub adversary: Option<&'m AdversaryBody>,
    /// PA-AD's director.
    pub director: Option<&'m DirectorBody>,
}

impl<'m> AttackNets<'m> {
    /// Only a STAR mask (or none).
    pub const fn mask(mask: Option<&'m MaskBody>) -> Self {
        Self { mask, critic: None, adversary: None, director: None }
    }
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
    /// The critic attack.
    Critic(CriticAttack<'m>),
    /// The optimal attack.
    Optimal(OptimalAttack<'m>),
    /// PA-AD.
    PaAd(PaAd<'m>),
}

impl<'m> AnyAttack<'m> {
    /// Builds the attack a spec names (STAR takes the mask network and its parameters); the
    /// attacks with a network of their own other than STAR's need [`AnyAttack::with_nets`].
    pub fn new(spec: AttackSpec, mask: Option<&'m MaskBody>, star: StarParams) -> Result<Self, AttackError> {
        Self::with_nets(spec, &AttackNets::mask(mask), star)
    }

    /// Builds the attack a spec names from the networks at hand (the learned heads act with
    /// their mean: evaluation).
    pub fn with_nets(spec: AttackSpec, nets: &AttackNets<'m>, star: StarParams) -> Result<Self, AttackError> {
        use crate::image::ImageKind;
        let bad = |kind| move |e| AttackError::BadNetwork(kind, e);
        let mask = nets.mask;
        Ok(match spec {
            AttackSpec::Critic { steps } => {
                let c = nets.critic.ok_or(AttackError::MissingNetwork(ImageKind::VictimCritic))?;
                AnyAttack::Critic(CriticAttack::new(c, steps).map_err(bad(ImageKind::VictimCritic))?)
            }
            AttackSpec::Optimal => {
                let a = nets.adversary.ok_or(AttackError::MissingNetwork(ImageKind::OptimalAdversary))?;
                let kind = ImageKind::OptimalAdversary;
                AnyAttack::Optimal(OptimalAttack::new(&a.0, HeadSampling::Mean).map_err(bad(kind))?)
            }
            AttackSpec::PaAd { steps } => {
                let d = nets.director.ok_or(AttackError::MissingNetwork(ImageKind::PaAdDirector))?;
                let kind = ImageKind::PaAdDirector;
                AnyAttack::PaAd(PaAd::new(d, steps, HeadSampling::Mean).map_err(bad(kind))?)
            }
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
    fn begin_episode(&mut self) {
        AnyAttack::begin_episode(self);
    }

    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        match self {
            AnyAttack::None(a) => a.perturb(ctx, rng),
            AnyAttack::Random(a) => a.perturb(ctx, rng),
            AnyAttack::Fgsm(a) => a.perturb(ctx, rng),
            AnyAttack::RFgsmSingle(a) => a.perturb(ctx, rng),
            AnyAttack::Iterative(a) => a.perturb(ctx, rng),
            AnyAttack::Star(a) => a.perturb(ctx, rng),
            AnyAttack::Critic(a) => a.perturb(ctx, rng),
            AnyAttack::Optimal(a) => a.perturb(ctx, rng),
            AnyAttack::PaAd(a) => a.perturb(ctx, rng),
        }
    }
}
