//! One defense iteration: export the current victim, build the STAR hook (inactive during
//! the warm-up and under SA-PPO) and SA-PPO's regulariser (after the warm-up), run one PPO
//! iteration through them, then (optionally) evaluate the updated
//! victim on a few fixed episodes, clean and under STAR, for the curve.

use std::time::Instant;

use anyhow::{Context, Result};
use firmware::attack::AttackSpec;
use firmware::policy::VictimBody;

use super::hook::{rollout_seed, StarPerturbation};
use super::state::{CurveEval, DefendMethod, DefendState, DefendStats};
use crate::ppo::export::victim_body;
use crate::ppo::rollout::ObsPerturbation;
use crate::ppo::run_iteration_robust;
use crate::ppo::smoothness::Smoothness;
use crate::ppo::task::Task;
use plant::batch::{run_batch, EvalSetup};
use plant::episode::EpisodeConfig;
use plant::params::Params;
use plant::robot_config::RobotConfig;

/// Seed of the curve evaluation's episodes (the same every iteration, so rows compare).
pub const CURVE_EVAL_SEED: u64 = 1;

/// The current victim as a weights-image body (actor, std, frozen normaliser).
pub fn current_victim(state: &DefendState, robot: &RobotConfig) -> Params<VictimBody> {
    victim_body(&state.ppo, &robot.nominal_joint_angles, robot.action_scale)
}

/// Runs one defense iteration on `tasks` (one per env) and appends its curve row.
pub fn run_defense_iteration<T: Task>(
    state: &mut DefendState,
    tasks: &mut [T],
    robot: &RobotConfig,
) -> Result<DefendStats> {
    let t0 = Instant::now();
    let victim = current_victim(state, robot);
    let attacked = state.attacks_next();
    let seed = rollout_seed(state.params.seed, state.ppo.iteration);
    let star_on = attacked && state.params.method == DefendMethod::Star;
    let hook = StarPerturbation::new(victim.get(), state.mask.get(), state.params.budget(), star_on, seed)
        .map_err(|e| anyhow::anyhow!("victim or mask network rejected: {e:?}"))?;
    let smoothness = match state.params.method {
        DefendMethod::SaPpo { kappa, steps } if attacked => {
            Some(Smoothness { kappa, budget: *hook.budget(), steps, seed: seed ^ 0x5A_5050 })
        }
        _ => None,
    };
    let (ppo, perturbation_linf, smoothness_kl) =
        run_iteration_robust(&mut state.ppo, tasks, &hook, smoothness.as_ref())?;
    let eval = match state.params.eval_episodes {
        0 => None,
        _ => Some(curve_eval(state, robot).context("curve evaluation")?),
    };
    state.wall_s += t0.elapsed().as_secs_f64();
    let row =
        DefendStats { iteration: state.iteration(), attacked, perturbation_linf, ppo, eval, smoothness_kl };
    state.history.push(row);
    Ok(row)
}

/// The updated victim on `eval_episodes` fixed episodes, mean action, clean and under STAR
/// (the firmware controller, as `host-sim eval`).
pub fn curve_eval(state: &DefendState, robot: &RobotConfig) -> Result<CurveEval> {
    let victim = current_victim(state, robot);
    let p = &state.params;
    let run = |attack| -> Result<(f32, f32, f32)> {
        let setup = EvalSetup {
            robot,
            victim: plant::victim::PolicyRef::Fixed(victim.get()),
            nets: firmware::attack::AttackNets::mask(Some(state.mask.get())),
            attack,
            star: firmware::attack::star::StarParams::default(),
            adaptive: None,
            budget: p.budget().resolve_for(victim.get()),
            seed: CURVE_EVAL_SEED,
            episode: EpisodeConfig { control_steps: p.eval_steps, end_on_fall: false, record: false },
        };
        let r = run_batch(&setup, p.eval_episodes, &|| {})?;
        let n = r.len().max(1) as f64;
        let mean =
            |f: &dyn Fn(&plant::episode::EpisodeResult) -> f64| (r.iter().map(f).sum::<f64>() / n) as f32;
        Ok((
            mean(&|e| e.summary.mean_reward_per_step),
            mean(&|e| e.summary.mean_forward_velocity),
            mean(&|e| e.summary.fall_rate_pct()),
        ))
    };
    let (clean_reward, clean_velocity, _) = run(AttackSpec::None)?;
    let (star_reward, star_velocity, star_fall_rate_pct) = run(AttackSpec::Star)?;
    Ok(CurveEval { clean_reward, star_reward, clean_velocity, star_velocity, star_fall_rate_pct })
}
