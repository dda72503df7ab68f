//! Training the learned attacks beyond the paper against a frozen victim, `host-sim
//! train-adversary --kind optimal|pa-ad`: one PPO skeleton for a Gaussian adversary head
//! `34 -> 64 -> 64 -> 64 -> D` on the clean normalised state.
//!
//! - `optimal` (ATLA's optimal attack, Zhang et al. 2021): D = 34, the action `u` is the
//!   perturbation before its squashing, `eta = eps * tanh(u)` (the firmware's
//!   [`OptimalAttack`](firmware::attack::optimal::OptimalAttack)).
//! - `pa-ad` (Sun et al. 2022): D = 12, the action is PA-AD's direction `d` in the victim's
//!   action space, realised inside the ball by the firmware's gradient actor
//!   ([`PaAd`](firmware::attack::paad::PaAd), 10 sign steps by default).
//!
//! Both run inside the firmware [`Controller`](firmware::controller::Controller) with the
//! firmware attack sampling its head (`u ~ N(nu(s), sigma^2)`, `sigma` a learned
//! state-independent std), so what is trained is what `eval` and the MCU run (they act with
//! the mean).
//!
//! ## What is optimised (per iteration, on-policy, as the mask trainer [`crate::star_train`])
//!
//! - Adversary reward per control step: `-r_env + fall_penalty [fallen]` (the victim's
//!   training reward negated); a fall ends the episode and the next starts.
//! - GAE (`gamma` 0.99, `lambda` 0.95, ATLA's adversary values), advantages normalised.
//! - `V(s) = value_scale * v(s)`, `v` a `34 -> 64 -> 64 -> 64 -> 1` network, MSE to the
//!   returns; `value_scale = 1 / (1 - gamma)`.
//! - The clipped surrogate on `log N(u; nu(s), sigma^2)` ([`crate::ppo::gaussian`]),
//!   recomputed from the stored state and action, minus `entropy_coef * sum ln sigma`.
//!   A sample is active when the attack ran (the controller was not in safe mode).
//! - Adam on the sum of both parts' gradients, each part (head and std; value function)
//!   clipped to global norm `max_grad_norm` on its own; the std floored at `min_std` after
//!   each update. Gradients are summed over fixed chunks in chunk order: the result does
//!   not depend on the thread count.
//!
//! One concept per module: [`config`], [`model`] (head, std and value function as one flat
//! vector), [`kind`] (which firmware attack a head drives), [`rollout`], [`update`],
//! [`trainer`], [`checkpoint`], [`command`] (the run from typed options).

pub mod checkpoint;
pub mod command;
pub mod config;
pub mod kind;
pub mod model;
pub mod rollout;
pub mod trainer;
pub mod update;

pub use config::AdvConfig;
pub use kind::AdversaryKind;
pub use trainer::{run_iteration, AdvIterationStats, AdvTrainState};
#[cfg(test)]
mod tests;
