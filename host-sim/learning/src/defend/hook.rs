//! The STAR attack of the defense rollouts: the PPO rollout hook ([`ObsPerturbation`]) that
//! gives every env's controller the firmware's [`Star`] attack, white-box against the
//! *current* victim (the controller's policy is the current actor with the frozen
//! normaliser), with the shipped mask network and the robot's budget (resolved through the
//! victim's normaliser, exported as the firmware's [`VictimBody`] at the start of each
//! iteration). Inactive (the warm-up), the controllers run no attack and draw no random
//! numbers. It always freezes the running normaliser: STAR's budget is stated in normalised
//! units, so the units must not drift under the attack.

use firmware::attack::star::{MaskBody, Star, StarParams};
use firmware::attack::{AnyAttack, Budget, BudgetSpec, NoAttack};
use firmware::policy::{BodyError, Policy, VictimBody};
use firmware::rng::FirmwareRng;

use crate::ppo::rollout::ObsPerturbation;

/// STAR against the current victim, or nothing during the warm-up.
pub struct StarPerturbation<'a> {
    star: Star<'a>,
    budget: Budget,
    active: bool,
    seed: u64,
}

/// The seed of the attack RNGs of one rollout: from the defense seed and the PPO iteration,
/// so every iteration draws fresh noise and a resumed run draws the same.
pub fn rollout_seed(defense_seed: u64, ppo_iteration: u64) -> u64 {
    defense_seed ^ 0x5DEF_E45E_0000_0000 ^ (ppo_iteration + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

impl<'a> StarPerturbation<'a> {
    /// STAR with `mask` and `budget` (resolved through `victim`'s normaliser) against
    /// `victim`; `active` false is the warm-up. `seed` is the rollout's ([`rollout_seed`]).
    pub fn new(
        victim: &VictimBody,
        mask: &'a MaskBody,
        budget: BudgetSpec,
        active: bool,
        seed: u64,
    ) -> Result<Self, BodyError> {
        let policy = Policy::new(victim)?;
        Ok(Self {
            budget: budget.resolve(&policy),
            star: Star::new(mask, StarParams::default())?,
            active,
            seed,
        })
    }

    /// Whether the attack runs.
    pub fn active(&self) -> bool {
        self.active
    }
}

impl ObsPerturbation for StarPerturbation<'_> {
    /// Env `index`'s STAR (its first mask of each episode comes from the uniform prior) or,
    /// in the warm-up, no attack; its RNG is seeded from the rollout's seed and `index`.
    fn attack(&self, index: usize) -> (AnyAttack<'_>, FirmwareRng) {
        let rng =
            FirmwareRng::seed_from_u64(self.seed ^ (index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
        let attack = if self.active { AnyAttack::Star(self.star.clone()) } else { AnyAttack::None(NoAttack) };
        (attack, rng)
    }

    fn budget(&self) -> &Budget {
        &self.budget
    }

    fn updates_normaliser(&self) -> bool {
        false
    }
}
