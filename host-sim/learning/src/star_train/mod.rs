//! Training STAR's mask network (the paper's Algorithm 1) against a frozen victim:
//! `host-sim train-star`.
//!
//! The adversary's action is the mask `M` that the firmware's STAR step draws inside the
//! firmware [`Controller`](firmware::controller::Controller) (the same code that runs in
//! evaluation and on the MCU); the first mask of every episode comes from the Bernoulli(0.5)
//! prior (Algorithm 1, line 4). The perturbation is
//! `eta = eps (beta M + (1 - beta)(1 - M)) sign(grad_s J(s + sigma N(0, I), mu(s)))`
//! (in the network's normalised units; `eps` 0.1 ANYmal / 0.025 Aliengo in `--eps-unit`,
//! raw sensor units by default, so `eps_i = eps / std_i`; `beta` 0.75,
//! `sigma` 1e-4, temperature `T` 1).
//!
//! ## What is optimised (per iteration, on-policy)
//!
//! - Adversary reward per control step (10 ms): `r_adv = -r_victim`, where `r_victim` is the
//!   victim's training reward: the environment reward `-4e-5 sum(tau^2) + 0.3 min(v_x, 4)`
//!   plus its terminal reward `-fall_penalty` (default 10, as the victim trainer) on a fall.
//!   So `r_adv = -r_env + fall_penalty * [fallen]`. After a fall the robot, the controller
//!   and the attack restart from the next episode start (a new episode, prior mask first).
//! - Returns and advantages: GAE ([`crate::ppo::gae`]) with `lambda` 0.95 (the paper: 1;
//!   see below) and `gamma` 0.998 (the paper's Table I), a fall ending the episode; advantages normalised
//!   to mean 0, std 1 over the iteration's samples.
//! - Value function `V(s) = value_scale * v(s)`: `v` a host `Mlp<34, 64, 1, 2>` (3 hidden
//!   layers of 64, LeakyReLU) on the clean normalised state `s` (the victim's normaliser),
//!   `value_scale = 1 / (1 - gamma)` = 500 (so `v` predicts a mean reward per step, of order
//!   1; returns are of order 100), trained by mean squared error to the returns `R`.
//! - Mask network `nu`: `p_i(s) = sigmoid(z_i(s) / T)`, `log nu(M | s) = sum_i [M_i log p_i +
//!   (1 - M_i) log(1 - p_i)]`, recomputed under the current network from the stored clean
//!   state and the stored mask; `rho = exp(log nu(M | s) - log nu_old(M | s))`.
//!
//! The exact loss, for a minibatch `B` of `n` samples (Adam, lr 3e-4, on the sum of the
//! two parts' gradients; each part's gradient clipped to global norm `max_grad_norm` 0.5
//! separately):
//!
//! ```text
//! L = (1/n) sum_{i in B, active}  [ max(-A_i rho_i, -A_i clip(rho_i, 1 - c, 1 + c))
//!                                   + alpha * 2 * H(nu(. | s_i)) ]
//!   + (1/n) sum_{i in B}           value_coef * (V(s_i) - R_i)^2
//! H(nu(. | s)) = -sum_i [p_i log p_i + (1 - p_i) log(1 - p_i)]     (nats, analytic Bernoulli)
//! ```
//!
//! with `c` = 0.2, `alpha` = 2e-4, `value_coef` = 0.5, `V = value_scale * v`. A sample is
//! *active* when the STAR step ran (the controller was not in safe mode) and its mask was not
//! drawn from the prior (a prior mask's probability does not depend on the network: no
//! policy gradient). The rollout's `log nu_old` and the update's `log nu` are computed by the
//! same host function ([`bernoulli::log_prob`]), so the first epoch's ratios are exactly 1.
//!
//! The entropy term is the paper's `alpha (H(nu(.|s)) + H(mu (+) nu(.|s)))`, which the
//! adversary *minimises* (decisive masks: `+alpha` in a loss that is minimised). We read
//! `mu (+) nu` as the joint distribution of the victim's action and the mask; given `s` the
//! two are drawn independently, so `H(mu (+) nu) = H(nu) + H(mu)`. The victim's Gaussian
//! entropy `H(mu) = sum_j log(sigma_j sqrt(2 pi e))` depends only on its frozen std (and the
//! evaluated victim acts with its mean), so it is a constant with no gradient and is dropped;
//! what remains is `alpha * 2 H(nu)`.
//!
//! ## Why GAE lambda 0.95, not the paper's 1
//!
//! The 34 Bernoulli choices of a step share one advantage; a single dimension's effect on
//! the return is far smaller than the return's noise, so each dimension's gradient estimate
//! is mostly noise ([`diagnose`], `host-sim star-diagnose`, measures it per dimension and
//! estimator). With Monte-Carlo returns (`lambda = 1`) Adam, whose step size does not
//! shrink with the gradient's signal-to-noise ratio, random-walks the mask away from the
//! prior instead of towards the masks that help the attack. GAE `lambda = 0.95` with the
//! value function cuts the advantage's variance and raises the per-iteration signal; the
//! default is 0.95 and `--lambda 1` gives the paper's estimator. The evidence (diagnosis,
//! the sensitivity runs of `scripts/star-sensitivity.sh`) is in `results/<robot>/`.
//!
//! One concept per module: [`config`], [`model`] (mask network + value function as one flat
//! vector), [`bernoulli`] (log-prob and entropy of a mask), [`recorder`] (the STAR attack
//! that records its step), [`rollout`], [`update`], [`trainer`], [`checkpoint`],
//! [`curves`], [`diagnose`] (the gradient's signal per dimension), [`command`] (the runs
//! from typed options).

pub mod bernoulli;
pub mod checkpoint;
pub mod command;
pub mod config;
pub mod curves;
pub mod diagnose;
pub mod model;
pub mod recorder;
pub mod rollout;
pub mod trainer;
pub mod update;

pub use config::StarConfig;
pub use trainer::{run_iteration, StarIterationStats, StarTrainState};
#[cfg(test)]
mod tests;
