//! The STAR observation perturbation of the defense rollouts: the PPO rollout hook
//! ([`ObsPerturbation`]) that runs the firmware's [`Star`] attack, white-box, against the
//! *current* victim (its actor and frozen normaliser, exported as the firmware's
//! [`VictimBody`] at the start of each iteration), with the shipped mask network and the
//! robot's budget. Inactive (the warm-up), it changes nothing and draws no random numbers.
//! It always freezes the running normaliser: STAR's budget is stated in normalised units,
//! so the units must not drift under the attack.

use firmware::attack::star::{MaskBody, Star, StarParams};
use firmware::attack::{Attack, AttackContext, Budget, BudgetSpec};
use firmware::obs::{NormObs, OBS_DIM};
use firmware::policy::{BodyError, Policy, VictimBody};
use firmware::rng::FirmwareRng;

use crate::ppo::rollout::ObsPerturbation;

/// STAR against the current victim, or nothing during the warm-up.
pub struct StarPerturbation<'a> {
    policy: Policy<'a>,
    star: Star<'a>,
    budget: Budget,
    active: bool,
    seed: u64,
}

/// One env's STAR state over a rollout: the attack (its first mask of each episode comes
/// from the uniform prior) and its RNG.
pub struct StarEnv<'a> {
    star: Star<'a>,
    rng: FirmwareRng,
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
        victim: &'a VictimBody,
        mask: &'a MaskBody,
        budget: BudgetSpec,
        active: bool,
        seed: u64,
    ) -> Result<Self, BodyError> {
        let policy = Policy::new(victim)?;
        Ok(Self {
            budget: budget.resolve(&policy),
            policy,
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

impl<'a> ObsPerturbation for StarPerturbation<'a> {
    type Env = Option<StarEnv<'a>>;

    fn env(&self, index: usize) -> Self::Env {
        let rng =
            FirmwareRng::seed_from_u64(self.seed ^ (index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
        self.active.then(|| StarEnv { star: self.star.clone(), rng })
    }

    fn begin_episode(&self, env: &mut Self::Env) {
        if let Some(e) = env {
            e.star.begin_episode();
        }
    }

    fn perturb(&self, env: &mut Self::Env, s: &mut [f32; OBS_DIM]) {
        let Some(e) = env else { return };
        let clean = NormObs(*s);
        let ctx = AttackContext { policy: &self.policy, clean: &clean, budget: &self.budget };
        let eta = e.star.perturb(&ctx, &mut e.rng);
        *s = clean.perturbed(&eta).0;
    }

    fn updates_normaliser(&self) -> bool {
        false
    }
}
