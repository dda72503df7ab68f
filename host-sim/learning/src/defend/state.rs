//! The defense run's state: the PPO [`TrainState`] continued from the shipped victim's
//! checkpoint, the defense settings, the mask, and the defense learning curve
//! ([`DefendStats`], one CSV row per iteration through [`crate::ppo::curves`]).

use std::fmt::Write as _;

use firmware::attack::star::MaskBody;
use firmware::attack::{BudgetSpec, BudgetUnit};
use firmware::rng::FirmwareRng;

use crate::onpolicy::curves::CurveRow;
use crate::ppo::{IterationStats, TrainState};
use plant::params::Params;

/// PPO's learning rate during the defense (the paper's fine-tuning rate); also the ceiling
/// of the adaptive KL schedule, which may still lower it.
pub const DEFENSE_LR: f32 = 3e-4;

impl DefendParams {
    /// STAR's budget as stated.
    pub fn budget(&self) -> BudgetSpec {
        BudgetSpec::new(self.eps, self.eps_unit)
    }
}

/// Which robust training a defense run does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefendMethod {
    /// The paper's: PPO on STAR-perturbed rollouts (the victim acts on and learns from the
    /// perturbed observation).
    Star,
    /// SA-PPO (Zhang et al. 2020): clean rollouts, and PPO's loss plus `kappa` times the
    /// state-smoothness regulariser `max over B(s) of KL(pi(s) || pi(s'))`, its inner max by
    /// `steps` TPGD steps ([`crate::ppo::smoothness`]).
    SaPpo {
        /// Weight of the regulariser.
        kappa: f32,
        /// TPGD steps of the inner max.
        steps: u32,
    },
}

impl DefendMethod {
    /// The command-line and report name: `star`, `sa-ppo`.
    pub const fn name(&self) -> &'static str {
        match self {
            DefendMethod::Star => "star",
            DefendMethod::SaPpo { .. } => "sa-ppo",
        }
    }
}

/// What fixes a defense run besides the PPO configuration (all in the checkpoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefendParams {
    /// STAR's budget, L-infinity per dimension, in `eps_unit`.
    pub eps: f32,
    /// The unit of `eps`.
    pub eps_unit: BudgetUnit,
    /// Digest of the victim the defense started from (`star_train::trainer::victim_digest`;
    /// 0 in a version-1 checkpoint, which did not record it).
    pub victim_digest: u64,
    /// Clean iterations before STAR is switched on.
    pub warmup: u64,
    /// Seed of the action noise (re-seeded at the start) and of the attack RNGs.
    pub seed: u64,
    /// The PPO iteration of the victim checkpoint the defense started from.
    pub start_iteration: u64,
    /// Episodes of the per-iteration curve evaluation (clean and under STAR; 0: none).
    pub eval_episodes: u32,
    /// Control steps of each curve-evaluation episode.
    pub eval_steps: u32,
    /// The robust training (STAR adversarial training or SA-PPO); after the warm-up.
    pub method: DefendMethod,
}

/// The deterministic victim (mean action) of one iteration, evaluated on a few fixed
/// episodes, clean and under STAR: the curve's view of the drop and the recovery.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CurveEval {
    /// Mean reward per control step, no attack.
    pub clean_reward: f32,
    /// Mean reward per control step under STAR.
    pub star_reward: f32,
    /// Mean forward velocity, no attack (m/s).
    pub clean_velocity: f32,
    /// Mean forward velocity under STAR (m/s).
    pub star_velocity: f32,
    /// Fall rate under STAR (% of control steps).
    pub star_fall_rate_pct: f32,
}

/// One defense iteration's row of the learning curve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DefendStats {
    /// Defense iteration, from 1.
    pub iteration: u64,
    /// Whether the robust training was on this iteration (STAR attacked the rollout, or
    /// SA-PPO's regulariser was in the loss).
    pub attacked: bool,
    /// Mean per-step L-infinity size of the rollout's perturbation (normalised units).
    pub perturbation_linf: f32,
    /// The PPO iteration's figures: its rollout reward is the reward *under attack* once
    /// STAR is on (stochastic policy, training episodes).
    pub ppo: IterationStats,
    /// The curve evaluation after the update (absent with `eval_episodes` 0).
    pub eval: Option<CurveEval>,
    /// SA-PPO: the regulariser's mean KL at the searched states over the update (0 under
    /// STAR and in the warm-up).
    pub smoothness_kl: f32,
}

/// The curve's CSV header: the defense columns, then [`crate::ppo::curves::HEADER`] (its
/// `iteration` is the PPO iteration, continuing the victim's), then the curve evaluation.
pub const HEADER: &str = "defense_iteration,attacked,perturbation_linf,iteration,mean_reward,forward_velocity_mps,fall_rate,lr,mean_std,env_steps_per_s,sim_s,update_s,surrogate,value_loss,kl,grad_norm,eval_clean_reward,eval_star_reward,eval_clean_velocity_mps,eval_star_velocity_mps,eval_star_fall_rate_pct,smoothness_kl";

impl CurveRow for DefendStats {
    const HEADER: &'static str = HEADER;
    fn write_row(&self, s: &mut String) {
        let _ = write!(s, "{},{},{},", self.iteration, u8::from(self.attacked), self.perturbation_linf);
        self.ppo.write_row(s);
        match &self.eval {
            Some(e) => {
                let _ = write!(
                    s,
                    ",{},{},{},{},{}",
                    e.clean_reward, e.star_reward, e.clean_velocity, e.star_velocity, e.star_fall_rate_pct
                );
            }
            None => s.push_str(",,,,,"),
        }
        let _ = write!(s, ",{}", self.smoothness_kl);
    }
}

/// Everything a defense run evolves or is fixed by (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct DefendState {
    /// PPO's state (configuration, weights, critic, Adam, lr, normaliser, RNGs).
    pub ppo: TrainState,
    /// The defense settings.
    pub params: DefendParams,
    /// STAR's mask network.
    pub mask: Params<MaskBody>,
    /// Wall time of the defense so far, s (over resumed parts).
    pub wall_s: f64,
    /// The defense learning curve.
    pub history: Vec<DefendStats>,
}

impl DefendState {
    /// A defense starting from the victim's PPO checkpoint `ppo`: learning rate (and the
    /// schedule's ceiling) set to [`DEFENSE_LR`], the action-noise RNGs re-seeded from
    /// `params.seed`; `params.start_iteration` is taken from `ppo`.
    pub fn start(mut ppo: TrainState, mask: Params<MaskBody>, mut params: DefendParams) -> Self {
        ppo.cfg.lr = DEFENSE_LR;
        ppo.cfg.schedule.max_lr = DEFENSE_LR;
        ppo.lr = DEFENSE_LR;
        for (e, rng) in ppo.rngs.iter_mut().enumerate() {
            let s = params.seed ^ 0xDEF0_0000_0000_0000 ^ (e as u64 + 1).wrapping_mul(0xA076_1D64_78BD_642F);
            *rng = FirmwareRng::seed_from_u64(s);
        }
        params.start_iteration = ppo.iteration;
        Self { ppo, params, mask, wall_s: 0.0, history: Vec::new() }
    }

    /// Defense iterations done.
    pub fn iteration(&self) -> u64 {
        self.ppo.iteration - self.params.start_iteration
    }

    /// Whether the next iteration runs the robust training (STAR or SA-PPO's regulariser,
    /// after `warmup` clean ones).
    pub fn attacks_next(&self) -> bool {
        self.iteration() >= self.params.warmup
    }

    /// Sets the number of parallel envs and steps per env (smoke runs and tests; the
    /// victim's checkpoint has 100 x 400). Extra envs get fresh RNGs and counters.
    pub fn resize(&mut self, envs: Option<usize>, steps: Option<usize>) {
        if let Some(n) = envs {
            let seed = self.params.seed;
            let ppo = &mut self.ppo;
            ppo.rngs.truncate(n);
            ppo.episodes.truncate(n);
            for e in ppo.rngs.len()..n {
                ppo.rngs
                    .push(FirmwareRng::seed_from_u64(seed ^ 0xDEF1 ^ (e as u64 + 1).wrapping_mul(0x9E37)));
                ppo.episodes.push(0);
            }
            ppo.cfg.ppo.envs = n;
        }
        if let Some(s) = steps {
            self.ppo.cfg.ppo.steps = s;
        }
    }
}

impl crate::onpolicy::session::Progress for DefendState {
    type Row = DefendStats;
    fn iteration(&self) -> u64 {
        DefendState::iteration(self)
    }
    fn history(&self) -> &[DefendStats] {
        &self.history
    }
}
