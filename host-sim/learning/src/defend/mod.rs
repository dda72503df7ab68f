//! The defense: adversarial training of the shipped victim under STAR (the paper's Sec. V-D,
//! ATLA style) or SA-PPO's state-smoothness regulariser (`--method sa-ppo`, beyond the
//! paper), `host-sim defend`, and its evaluation, `host-sim defend-eval`.
//!
//! **SA-PPO** (Zhang et al. 2020) runs the same recipe from the same checkpoint (lr,
//! warm-up, frozen normaliser, seeds, curve), but its rollouts are clean: after the warm-up
//! PPO's loss gains `kappa` (0.1) times `max over B(s) of KL(pi(s) || pi(s'))`, the ball
//! being the robot's budget, the inner max solved by 10 TPGD steps of the firmware once per
//! iteration ([`crate::ppo::smoothness`] has every choice). The curve's last column is the
//! regulariser's mean KL at the searched states.
//!
//! ```sh
//! host-sim defend --robot aliengo --iterations 40 --warmup 5 --seed 1 --out target/defend-aliengo
//! host-sim defend --robot aliengo --iterations 60 --resume target/defend-aliengo/checkpoint.bin --out target/defend-aliengo
//! host-sim defend-eval --robot aliengo      # original vs defended under all 18 rows -> results/aliengo/defense.*
//! ```
//!
//! What the training does, and every choice:
//!
//! - **Starting point.** PPO continues from the victim's own training checkpoint
//!   (`robots/<robot>/training/checkpoint.bin`: actor, std, critic, Adam moments, the
//!   normaliser), so the critic is the trained one, not random. The checkpoint is checked to
//!   export to exactly `robots/<robot>/victim.img`. The PPO configuration is the victim's
//!   (100 envs x 400 steps, 4 epochs x 4 minibatches, clip 0.2, GAE 0.95, gamma 0.996,
//!   value clipping, gradient norm 0.5, std floor 0.2, -10 on a fall) but for the learning
//!   rate: **3e-4** (the paper's fine-tuning rate, [`state::DEFENSE_LR`]), also the ceiling
//!   of the adaptive KL schedule, which keeps running and may lower it when an update moves
//!   the policy too far (the victim's own run had reached 1e-3 and more).
//! - **The attack.** The firmware's [`firmware::attack::star::Star`], paper parameters
//!   (T = 1, beta = 0.75, sigma = 1e-4, masks sampled, the first mask of each episode from
//!   the uniform prior), the shipped mask `robots/<robot>/mask.img` (trained against the
//!   original victim and kept fixed: the paper does not retrain it during the defense), the
//!   robot's `attack.eps` in `--eps-unit` (ANYmal 0.1, Aliengo 0.025; raw sensor units by
//!   default, the manifest records which). It is white-box
//!   against the **current** victim: at the start of every iteration the actor is exported
//!   as the firmware's `VictimBody` and STAR's gradient goes through it ([`hook`]).
//! - **Warm-up.** The first `--warmup` (5) iterations run clean (the lower learning rate
//!   settles the optimiser on the victim's own data first); STAR is on from then on, on every
//!   env and every step (no clean/attacked mixing).
//! - **What the victim learns from.** The perturbed observation replaces the clean one for
//!   the actor (it acts on it, the stored sample and its log-probability are of it) and for
//!   the critic (its value and the bootstrap value), as ATLA: the agent only ever sees the
//!   perturbed state. This goes through one hook in the PPO rollout
//!   ([`crate::ppo::rollout::ObsPerturbation`]); the trainer itself is PPO's.
//! - **Normaliser frozen.** STAR's budget reaches the network through the normaliser (raw
//!   units: `eps / std_i`; normalised units: `eps`); a normaliser that kept merging
//!   attacked-run statistics would change what eps means during training (and
//!   after ~14 M samples it would barely move anyway). It is frozen for the whole defense,
//!   warm-up included, so the defended image has the original normaliser.
//! - **Seeds.** `--seed` re-seeds the per-env action noise at the start and seeds the attack
//!   RNGs, re-derived each iteration from `(seed, PPO iteration, env)`; episode starts
//!   continue the victim run's numbering. A resumed run equals an uninterrupted one.
//! - **The curve.** One row per iteration (`curve.csv`, [`state::HEADER`]): whether STAR
//!   was on, the mean L-infinity of the applied perturbation, PPO's figures (its rollout
//!   reward is the reward *under attack* once STAR is on), and a small evaluation of the
//!   updated deterministic victim (`--eval-episodes` 4 fixed episodes of 400 steps, firmware
//!   controller, clean and under STAR), which shows the drop and the recovery without the
//!   action noise.
//! - **Training length: 50 iterations, warm-up 5** (2 M env steps, the last 45 iterations under STAR).
//!   Measured first: one iteration is 12 s on a free machine, 16 s on average with the
//!   other work of this shared 2-core machine (Aliengo 50 iterations 799 s, ANYmal 821 s),
//!   so 50 iterations fit the ~15-minute goal per robot (no length from the paper is
//!   used); this is short against the victims' own 105 (ANYmal) and 350 (Aliengo)
//!   iterations, and `--resume` continues a shipped run exactly.
//! - **What it gave** (`results/<robot>/defense.md`, 20 paired episodes per row): Aliengo's
//!   defended median reward is higher than the original's on all 18 rows (lowest median
//!   1.0025 vs 0.9731), but it is slower (3.8-4.2 vs 4.2-4.5 m/s row means) and has a heavier low
//!   tail (3 of 20 clean episodes at 0.29-0.40 reward, falls 0.21% vs 0.05%); ANYmal's
//!   defended victim is worse on every row (median 0.73-0.77 vs 0.82-0.84): it runs faster
//!   (up to 4.8 vs 4.3 m/s, past the reward's 4 m/s cap) at a higher torque cost. Neither attack
//!   budget hurt the original much to begin with (see the attack tables), so there was
//!   little to defend against. Controls (`--warmup 50`: the same 50 iterations, no attack;
//!   `results/<robot>/defense_control.md`): Aliengo's clean fine-tuning reaches the same
//!   medians (1.004-1.008) with fewer falls, so its gain is continued PPO, not robustness;
//!   ANYmal's drops as well (0.73-0.76), the STAR-trained victim 0.028 at most above it.
//!
//! Outputs of `defend` in `--out`: `checkpoint.bin` (every `--checkpoint-every` iterations,
//! atomic), `curve.csv` and `curve.png` ([`curve`]), `defended.img`, `manifest.json`.
//! `defend-eval` (the lab's, host-sim's `defend::eval`) evaluates original vs defended under
//! every attack row.

pub mod checkpoint;
pub mod command;
pub mod curve;
pub mod hook;
pub mod state;
pub mod trainer;

/// File name of a shipped defended victim in `robots/<robot>/`.
pub const DEFENDED_FILE: &str = "defended.img";

#[cfg(test)]
mod tests;
