//! A batch of evaluation episodes run in parallel with rayon. Episode `k` depends only on
//! the setup and `k` (its own start, its own RNG, a fresh environment and controller), and
//! results are collected in episode order, so they are the same for any number of threads.

use firmware::attack::adaptive::MonitorAware;
use firmware::attack::star::StarParams;
use firmware::attack::{AnyAttack, AttackError, AttackNets, AttackSpec, Budget};
use firmware::controller::Controller;
use firmware::monitor::MonitorConfig;
use firmware::pd::GainsError;
use firmware::policy::ControlPolicy;
use firmware::rng::FirmwareRng;
use rayon::prelude::*;

use crate::env::{controller_config, episode_start, EnvError, RobotEnv, PHYSICS_STEPS_PER_CONTROL};
use crate::episode::{run_episode_watched, EpisodeConfig, EpisodeResult};
use crate::robot_config::RobotConfig;
use crate::victim::{PolicyRef, PolicyVisitor};

/// Everything an evaluation batch needs.
#[derive(Clone, Copy, Debug)]
pub struct EvalSetup<'a> {
    /// The robot.
    pub robot: &'a RobotConfig,
    /// The victim: the fixed network or an imported policy.
    pub victim: PolicyRef<'a>,
    /// The networks the attacks read: STAR's mask, the victim's critic, the learned
    /// attacks' heads (each needed by its own attack only).
    pub nets: AttackNets<'a>,
    /// The attack.
    pub attack: AttackSpec,
    /// STAR's parameters (the paper's by default; used by STAR rows only).
    pub star: StarParams,
    /// The attack budget.
    pub budget: Budget,
    /// Run seed: episode starts and RNG streams derive from it.
    pub seed: u64,
    /// Episode length and flags.
    pub episode: EpisodeConfig,
    /// `Some(monitor)`: the attack knows that sensor-consistency monitor and projects each
    /// perturbation onto the readings it accepts ([`MonitorAware`], margin 0.8); `None`: the
    /// attack as it is.
    pub adaptive: Option<MonitorConfig>,
}

impl<'a> EvalSetup<'a> {
    /// Clean episodes of `victim` on `robot`: no attack, a zero budget, episodes of
    /// `control_steps` that restart after a fall, nothing recorded.
    pub fn clean(robot: &'a RobotConfig, victim: PolicyRef<'a>, seed: u64, control_steps: u32) -> Self {
        Self {
            robot,
            victim,
            nets: AttackNets::mask(None),
            attack: AttackSpec::None,
            star: StarParams::default(),
            adaptive: None,
            budget: Budget::normalised(0.0),
            seed,
            episode: EpisodeConfig { control_steps, end_on_fall: false, record: false },
        }
    }
}

/// Why a batch could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The environment could not be built or reset.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The victim's weights are unusable.
    #[error("victim network rejected: {0}")]
    Policy(String),
    /// The controller rejected the gains.
    #[error("controller rejected the gains: {0:?}")]
    Gains(GainsError),
    /// The attack could not be built.
    #[error("{}", attack_message(.0))]
    Attack(AttackError),
}

fn attack_message(e: &AttackError) -> String {
    match e {
        AttackError::MissingMask => "attack `star` needs a mask network image (--mask PATH)".into(),
        AttackError::BadMask(b) => format!("STAR mask network rejected: {b:?}"),
        AttackError::MissingNetwork(kind) => {
            format!("this attack needs a {} image (not found or not given)", kind_name(*kind))
        }
        AttackError::BadNetwork(kind, b) => format!("{} image rejected: {b:?}", kind_name(*kind)),
    }
}

/// A weights image kind in words.
pub fn kind_name(kind: firmware::image::ImageKind) -> &'static str {
    use firmware::image::ImageKind::*;
    match kind {
        VictimPolicy => "victim policy",
        StarMask => "STAR mask",
        VictimCritic => "victim critic (robots/<robot>/critic.img, host-sim export-critic)",
        OptimalAdversary => "optimal-attack adversary (robots/<robot>/optimal.img, host-sim train-adversary)",
        PaAdDirector => "PA-AD director (robots/<robot>/pa-ad.img, host-sim train-adversary)",
    }
}

/// The RNG of episode `k` (attack noise, STAR masks): seeded from `seed` and `k` only,
/// a different stream from [`episode_start`]'s.
pub fn episode_rng(seed: u64, k: u64) -> FirmwareRng {
    FirmwareRng::seed_from_u64(episode_rng_seed(seed, k))
}

/// The `FirmwareRng::seed_from_u64` seed of [`episode_rng`] (what `pil` sends the firmware).
pub fn episode_rng_seed(seed: u64, k: u64) -> u64 {
    seed ^ 0x5851_f42d_4c95_7f2d ^ k.wrapping_mul(0xd1b5_4a32_d192_ed03)
}

/// Checks that the setup can run (environment, victim, gains, attack) without running it.
pub fn check_setup(setup: &EvalSetup<'_>) -> Result<(), EvalError> {
    RobotEnv::new(setup.robot)?;
    struct Check<'s>(&'s RobotConfig);
    impl PolicyVisitor for Check<'_> {
        type Out = Result<(), GainsError>;
        fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out {
            Controller::new(policy, controller_config(self.0)).map(|_| ())
        }
    }
    setup.victim.visit(Check(setup.robot)).map_err(EvalError::Policy)?.map_err(EvalError::Gains)?;
    AnyAttack::with_nets(setup.attack, &setup.nets, setup.star).map_err(EvalError::Attack)?;
    Ok(())
}

/// Runs episode `k` of the setup.
pub fn run_one(setup: &EvalSetup<'_>, k: u64) -> Result<EpisodeResult, EvalError> {
    run_one_watched(setup, k, &mut |_| {})
}

/// [`run_one`], calling `watch` with the environment after the start and after every
/// control step ([`run_episode_watched`]): what a replay records.
pub fn run_one_watched(
    setup: &EvalSetup<'_>,
    k: u64,
    watch: &mut dyn FnMut(&RobotEnv),
) -> Result<EpisodeResult, EvalError> {
    struct One<'s, 'a, 'w>(&'s EvalSetup<'a>, u64, &'w mut dyn FnMut(&RobotEnv));
    impl PolicyVisitor for One<'_, '_, '_> {
        type Out = Result<EpisodeResult, EvalError>;
        fn visit<P: ControlPolicy<Trace: Send> + Clone + Send + Sync>(self, policy: P) -> Self::Out {
            let One(setup, k, watch) = self;
            let mut env = RobotEnv::new(setup.robot)?;
            let mut controller =
                Controller::new(policy, controller_config(setup.robot)).map_err(EvalError::Gains)?;
            let attack =
                AnyAttack::with_nets(setup.attack, &setup.nets, setup.star).map_err(EvalError::Attack)?;
            let start = episode_start(setup.robot, setup.seed, k);
            let mut rng = episode_rng(setup.seed, k);
            let (config, budget) = (&setup.episode, &setup.budget);
            Ok(match setup.adaptive {
                None => run_episode_watched(
                    &mut env,
                    &mut controller,
                    &mut { attack },
                    budget,
                    &start,
                    &mut rng,
                    config,
                    watch,
                )?,
                Some(monitor) => {
                    let mut aware = MonitorAware::new(attack, monitor, PHYSICS_STEPS_PER_CONTROL as u32);
                    run_episode_watched(
                        &mut env,
                        &mut controller,
                        &mut aware,
                        budget,
                        &start,
                        &mut rng,
                        config,
                        watch,
                    )?
                }
            })
        }
    }
    setup.victim.visit(One(setup, k, watch)).map_err(EvalError::Policy)?
}

/// Runs episodes `0..episodes` on the current rayon pool (use `ThreadPool::install` to pick
/// one), calling `progress` after each; results in episode order.
pub fn run_batch(
    setup: &EvalSetup<'_>,
    episodes: u32,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, EvalError> {
    check_setup(setup)?;
    (0..episodes as usize)
        .into_par_iter()
        .map(|k| {
            let r = run_one(setup, k as u64);
            progress();
            r
        })
        .collect()
}

/// A rayon pool of `threads` workers (in [`crate::bounds::THREADS`]; default one per
/// core).
pub fn worker_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    crate::bounds::check_threads(threads).map_err(anyhow::Error::msg)?;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n);
    }
    builder.build().map_err(|e| anyhow::anyhow!("starting the worker threads: {e}"))
}

/// Every (row, episode) task of rows with `episodes` episodes each, in task order: what
/// `--shard` splits (a task is one episode of one row).
pub fn episode_tasks(episodes: impl IntoIterator<Item = u32>) -> Vec<(usize, u64)> {
    episodes.into_iter().enumerate().flat_map(|(r, n)| (0..u64::from(n)).map(move |k| (r, k))).collect()
}

/// Runs the episode tasks of `rows` (a setup and its episode count each) that `shard` owns,
/// in parallel on the current rayon pool, calling `progress` after each: each episode's
/// `record` (given the row's index and the result). Each row's setup is checked once (building an environment), not once per
/// episode. Returns the records, in task order, and the number of tasks in all.
pub fn run_episode_tasks<R: serde::Serialize>(
    rows: &[(EvalSetup<'_>, u32)],
    shard: crate::tasks::Shard,
    progress: &(dyn Fn() + Sync),
    record: &(dyn Fn(usize, &EpisodeResult) -> R + Sync),
) -> anyhow::Result<(Vec<crate::tasks::TaskRecord>, usize)> {
    let all = episode_tasks(rows.iter().map(|r| r.1));
    let mine: Vec<usize> = (0..all.len()).filter(|t| shard.owns(*t)).collect();
    let mut rows_used: Vec<usize> = mine.iter().map(|&t| all[t].0).collect();
    rows_used.dedup();
    for r in rows_used {
        check_setup(&rows[r].0)?;
    }
    let records = mine
        .par_iter()
        .map(|&t| {
            let (r, k) = all[t];
            let started = std::time::Instant::now();
            let result = run_one(&rows[r].0, k)?;
            progress();
            crate::tasks::TaskRecord::new(t, started, record(r, &result))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok((records, all.len()))
}

/// Splits every task's record (task order) back into rows of `episodes` each, parsed as
/// `R`; refused when the counts disagree.
pub fn records_by_row<R: serde::de::DeserializeOwned>(
    episodes: impl IntoIterator<Item = u32>,
    records: &[serde_json::Value],
) -> anyhow::Result<Vec<Vec<R>>> {
    let episodes: Vec<u32> = episodes.into_iter().collect();
    let expected: usize = episodes.iter().map(|&n| n as usize).sum();
    if expected != records.len() {
        anyhow::bail!("the partials hold {} episodes, the command has {expected}", records.len());
    }
    let mut rest = records;
    episodes
        .iter()
        .map(|&n| {
            let (row, tail) = rest.split_at(n as usize);
            rest = tail;
            row.iter().map(|r| Ok(serde_json::from_value(r.clone())?)).collect()
        })
        .collect()
}
