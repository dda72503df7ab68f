//! Running the rows of the attack tables: every attack of [`AttackSpec::TABLE`] on the same
//! victim, the same seeded episode starts (paired rows) and the same budget, through
//! [`run_batch`] (parallel episodes, results independent of the thread count).

use crate::victim::PolicyRef;
use firmware::attack::{AttackNets, AttackSpec, Budget, BudgetSpec};

use crate::batch::{run_batch, EvalError, EvalSetup};
use crate::episode::EpisodeConfig;
use crate::eval::metrics::{EpisodeMetrics, RowStats};
use crate::robot_config::RobotConfig;

/// What every row of one robot's table shares.
#[derive(Clone, Copy, Debug)]
pub struct Plan<'a> {
    /// The robot.
    pub robot: &'a RobotConfig,
    /// The victim (acts on its mean action: the firmware controller is deterministic).
    pub victim: PolicyRef<'a>,
    /// The attacks' networks: without STAR's mask the STAR row cannot run, and each learned
    /// row (critic, optimal, PA-AD) runs only with its network.
    pub nets: AttackNets<'a>,
    /// The L-infinity budget as stated (resolved against the victim's normaliser).
    pub budget: BudgetSpec,
    /// Episodes per row.
    pub episodes: u32,
    /// Control steps (10 ms) per episode.
    pub control_steps: u32,
    /// Run seed: episode starts and attack randomness.
    pub seed: u64,
}

impl Plan<'_> {
    /// The budget every row applies (per dimension, normalised units).
    pub fn applied_budget(&self) -> Budget {
        self.victim.budget(&self.budget)
    }
}

/// The rows the plan can run: the paper's 18 in its order (17 without a mask: STAR left
/// out), then the attacks beyond the paper ([`AttackSpec::BEYOND`]), then the learned ones
/// ([`AttackSpec::LEARNED`]) whose networks the plan has.
pub fn runnable_rows(plan: &Plan<'_>) -> Vec<AttackSpec> {
    let n = &plan.nets;
    let paper = AttackSpec::TABLE.iter().copied().filter(|s| *s != AttackSpec::Star || n.mask.is_some());
    let learned = AttackSpec::LEARNED.into_iter().filter(|s| match s {
        AttackSpec::Critic { .. } => n.critic.is_some(),
        AttackSpec::Optimal => n.adversary.is_some(),
        AttackSpec::PaAd { .. } => n.director.is_some(),
        _ => false,
    });
    paper.chain(AttackSpec::BEYOND).chain(learned).collect()
}

/// Whether a row is one of the paper's 18 (the rest are beyond the paper: ranked, compared
/// and reported apart from them).
pub fn is_paper_row(spec: AttackSpec) -> bool {
    AttackSpec::TABLE.contains(&spec)
}

/// The batch setup of one row (per-step records on: the perturbation sizes need them).
pub fn row_setup<'a>(plan: &Plan<'a>, spec: AttackSpec) -> EvalSetup<'a> {
    EvalSetup {
        robot: plan.robot,
        victim: plan.victim,
        nets: plan.nets,
        attack: spec,
        star: firmware::attack::star::StarParams::default(),
        adaptive: None,
        budget: plan.applied_budget(),
        seed: plan.seed,
        episode: EpisodeConfig { control_steps: plan.control_steps, end_on_fall: false, record: true },
    }
}

/// Runs one row on the current rayon pool, calling `progress` after each episode.
pub fn run_row(
    plan: &Plan<'_>,
    spec: AttackSpec,
    progress: &(dyn Fn() + Sync),
) -> Result<RowStats, EvalError> {
    let results = run_batch(&row_setup(plan, spec), plan.episodes, progress)?;
    Ok(RowStats::of(spec, results.iter().map(EpisodeMetrics::of).collect()))
}

/// Runs `specs` in order on the current rayon pool.
pub fn run_rows(
    plan: &Plan<'_>,
    specs: &[AttackSpec],
    progress: &(dyn Fn() + Sync),
    on_row: &dyn Fn(AttackSpec),
) -> Result<Vec<RowStats>, EvalError> {
    specs
        .iter()
        .map(|&spec| {
            on_row(spec);
            run_row(plan, spec, progress)
        })
        .collect()
}

/// Every row of every plan, plan by plan, in table order: what a sharded command splits.
pub fn plan_rows<'a>(plans: &[Plan<'a>]) -> Vec<(Plan<'a>, AttackSpec)> {
    plans.iter().flat_map(|p| runnable_rows(p).into_iter().map(move |s| (*p, s))).collect()
}

/// Runs the tasks of `rows` that `shard` owns, in parallel on the current rayon pool: each
/// episode's figures as a record. Returns them and the number of tasks in all.
pub fn run_shard_tasks(
    rows: &[(Plan<'_>, AttackSpec)],
    shard: crate::shard::Shard,
    progress: &(dyn Fn() + Sync),
) -> anyhow::Result<(Vec<crate::shard::TaskRecord>, usize)> {
    let setups: Vec<_> = rows.iter().map(|(plan, spec)| (row_setup(plan, *spec), plan.episodes)).collect();
    crate::batch::run_episode_tasks(&setups, shard, progress, &|_, r| EpisodeMetrics::of(r))
}

/// Every row's stats from all tasks' records (in task order), as the unsharded run builds
/// them.
pub fn rows_from_records(
    rows: &[(Plan<'_>, AttackSpec)],
    records: &[serde_json::Value],
) -> anyhow::Result<Vec<RowStats>> {
    let episodes = crate::batch::records_by_row(rows.iter().map(|(p, _)| p.episodes), records)?;
    Ok(rows.iter().zip(episodes).map(|((_, spec), e)| RowStats::of(*spec, e)).collect())
}

/// [`rows_from_records`] of [`plan_rows`], grouped back by plan.
pub fn plan_rows_from_records(
    plans: &[Plan<'_>],
    records: &[serde_json::Value],
) -> anyhow::Result<Vec<Vec<RowStats>>> {
    let mut flat = rows_from_records(&plan_rows(plans), records)?.into_iter();
    Ok(plans.iter().map(|p| flat.by_ref().take(runnable_rows(p).len()).collect()).collect())
}
