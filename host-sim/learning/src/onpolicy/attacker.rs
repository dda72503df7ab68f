//! A learner against a frozen victim (STAR's mask, the optimal and PA-AD heads): its state
//! ([`AttackerState`]: configuration, the victim's digest, model, Adam, per-env streams,
//! counters, wall time, curve) and that state's checkpoint envelope ([`Format`]: header,
//! configuration, counters, weights, Adam moments, streams, curve rows, CRC), one for every
//! such learner; each says how its configuration and rows are stored.

use std::path::{Path, PathBuf};

use firmware::rng::FirmwareRng;
use plant::env::RobotEnv;
use plant::robot_config::RobotConfig;
use plant::victim::{nominal_victim, PolicyImage, PolicyRef};

pub use super::session::Start;
use super::{count_iteration, gae_targets, with_streams, Clock, EnvStream, Times, Trajectory};
use crate::ppo::adam::Adam;
use crate::ppo::checkpoint::{decode_with, read_file, seal, write_file, Reader, Res, Writer};
use crate::ppo::gae::GaeParams;
use crate::ppo::PpoError;

/// One env's lasting state: its world, attack RNG (checkpointed) and episode counter
/// (checkpointed; episode start `k = episodes * envs + index`, unique over the run).
pub struct EnvSlot {
    /// The environment.
    pub env: RobotEnv,
    /// Attack RNG.
    pub rng: FirmwareRng,
    /// Episodes started so far.
    pub episodes: u64,
}

impl EnvStream for EnvSlot {
    fn stream(&mut self) -> (&mut FirmwareRng, &mut u64) {
        (&mut self.rng, &mut self.episodes)
    }
}

/// One slot per stream of `rngs`, each with a fresh env of `robot`.
pub fn env_slots(robot: &RobotConfig, rngs: &[FirmwareRng]) -> anyhow::Result<Vec<EnvSlot>> {
    use anyhow::Context as _;
    rngs.iter()
        .map(|rng| Ok(EnvSlot { env: RobotEnv::new(robot)?, rng: rng.clone(), episodes: 0 }))
        .collect::<Result<Vec<_>, plant::env::EnvError>>()
        .with_context(|| format!("building the {} environments", robot.name))
}

/// The default victim: the robot's shipped image.
pub fn default_victim(robot_dir: &Path) -> PathBuf {
    robot_dir.join("victim.img")
}

/// The victim named by `--victim` (or the robot's shipped one) and a label for reports.
pub fn resolve_victim(choice: Option<&str>, robot: &RobotConfig) -> anyhow::Result<(PolicyImage, String)> {
    let path = match choice {
        Some("nominal") => return Ok((PolicyImage::Fixed(nominal_victim(robot)), "nominal".into())),
        Some(p) => PathBuf::from(p),
        None => {
            let p = default_victim(robot.robot_dir());
            if !p.exists() {
                anyhow::bail!(
                    "{} has no shipped victim ({}): pass --victim PATH or --victim nominal",
                    robot.name,
                    p.display()
                );
            }
            p
        }
    };
    let body = plant::victim::load_for::<PolicyImage>(&path, robot)?;
    Ok((body, path.display().to_string()))
}

/// An attacker's robot and the frozen victim it trains against.
pub struct Frozen {
    /// The robot.
    pub robot: RobotConfig,
    /// The victim.
    pub victim: PolicyImage,
    /// The victim's label in reports (its path, or `nominal`).
    pub label: String,
}

impl Frozen {
    /// The robot named `robot` in the folder `robots` and the victim `victim` names
    /// ([`resolve_victim`]).
    pub fn load(robots: &Path, robot: &str, victim: Option<&str>) -> anyhow::Result<Self> {
        let robot = plant::robots::load_named_in(robots, robot)?;
        let (victim, label) = resolve_victim(victim, &robot)?;
        Ok(Self { robot, victim, label })
    }

    /// The victim's digest (a checkpoint records it).
    pub fn digest(&self) -> u64 {
        self.victim.as_ref().digest()
    }

    /// What the rollouts run against.
    pub fn setup(&self) -> Setup<'_> {
        Setup { robot: &self.robot, victim: self.victim.as_ref() }
    }
}

/// What an attacker's rollout runs against.
#[derive(Clone, Copy)]
pub struct Setup<'a> {
    /// The robot.
    pub robot: &'a RobotConfig,
    /// The frozen victim (the fixed network or an imported policy).
    pub victim: PolicyRef<'a>,
}

/// What the core needs of an attacker's configuration.
pub trait AttackConfig: Clone {
    /// Parallel environments.
    fn envs(&self) -> usize;
    /// The run's seed.
    fn seed(&self) -> u64;
    /// Checks every value's range.
    fn validate(&self) -> Result<(), PpoError>;
    /// GAE's discount and lambda.
    fn gae(&self) -> GaeParams;
    /// Control steps per env per iteration.
    fn steps(&self) -> usize;
    /// The adversary's reward for a fall (added to `-r_env`).
    fn fall_penalty(&self) -> f32;
    /// `V = value_scale * v`.
    fn value_scale(&self) -> f32;
    /// The attack budget as stated.
    fn budget(&self) -> firmware::attack::BudgetSpec;
}

/// Implements [`AttackConfig`] for a configuration with `ppo` ([`super::PpoHyper`]),
/// `seed`, `fall_penalty` and `value_scale` fields and inherent `validate`, `gae` and
/// `budget` methods.
#[macro_export]
macro_rules! attack_config {
    ($config:ty) => {
        impl $crate::onpolicy::attacker::AttackConfig for $config {
            fn envs(&self) -> usize {
                self.ppo.envs
            }
            fn seed(&self) -> u64 {
                self.seed
            }
            fn validate(&self) -> Result<(), $crate::ppo::PpoError> {
                <$config>::validate(self)
            }
            fn gae(&self) -> $crate::ppo::gae::GaeParams {
                <$config>::gae(self)
            }
            fn steps(&self) -> usize {
                self.ppo.steps
            }
            fn fall_penalty(&self) -> f32 {
                self.fall_penalty
            }
            fn value_scale(&self) -> f32 {
                self.value_scale
            }
            fn budget(&self) -> firmware::attack::BudgetSpec {
                <$config>::budget(self)
            }
        }
    };
}

/// An attacker's model (its policy and value function) under configuration `C`.
pub trait AttackModel<C>: Sized {
    /// Flat length.
    const LEN: usize;
    /// Mixed into the seeds of a fresh run's per-env streams.
    const STREAM_SALT: u64;
    /// Whether the model's shape fits `cfg` (a message if not).
    fn fits(cfg: &C) -> Result<(), String>;
    /// A fresh run's weights.
    fn fresh(cfg: &C) -> Self;
    /// The flat values.
    fn values(&self) -> &[f32];
    /// From flat values (`None` for a wrong length).
    fn from_values(flat: Vec<f32>) -> Option<Self>;
    /// `V(s) = scale * v(s)` at a clean normalised state (return units).
    fn value_of(&self, s: &[f32; firmware::obs::OBS_DIM], scale: f32) -> f32;
}

/// Everything that evolves while an attacker trains (all of it goes into a checkpoint).
#[derive(Clone, Debug, PartialEq)]
pub struct AttackerState<C, M, R> {
    /// The run's configuration.
    pub cfg: C,
    /// FNV-1a digest of the victim's weights (a resume must use the same victim).
    pub victim_digest: u64,
    /// The attacker's networks.
    pub model: M,
    /// Adam's moments.
    pub adam: Adam,
    /// Per-env attack RNGs.
    pub rngs: Vec<FirmwareRng>,
    /// Per-env episode counters.
    pub episodes: Vec<u64>,
    /// Iterations done.
    pub iteration: u64,
    /// Env control steps done.
    pub env_steps: u64,
    /// Wall time spent training so far, s (over all resumed parts).
    pub wall_s: f64,
    /// The learning curve so far.
    pub history: Vec<R>,
}

impl<C: AttackConfig, M: AttackModel<C>, R> AttackerState<C, M, R> {
    /// A fresh run: weights from the seed, per-env RNGs from the seed, the model's salt and
    /// the env index.
    pub fn new(cfg: C, victim_digest: u64) -> Result<Self, PpoError> {
        cfg.validate()?;
        M::fits(&cfg).map_err(PpoError::Config)?;
        Ok(Self {
            victim_digest,
            model: M::fresh(&cfg),
            adam: Adam::new(M::LEN),
            rngs: super::stream_rngs(cfg.seed(), M::STREAM_SALT, cfg.envs()),
            episodes: vec![0; cfg.envs()],
            iteration: 0,
            env_steps: 0,
            wall_s: 0.0,
            history: Vec::new(),
            cfg,
        })
    }

    /// One iteration: `collect` a rollout with the state's streams lent to `slots`, GAE,
    /// then `update` with the advantages and returns; counts it. Returns the rollout, the
    /// update's figures and the times; the learner makes its curve row of them.
    pub fn iterate<T: Trajectory, U>(
        &mut self,
        slots: &mut [EnvSlot],
        collect: impl FnOnce(&C, &M, &mut [EnvSlot]) -> Result<T, PpoError>,
        update: impl FnOnce(&C, &mut M, &mut Adam, &T, (&[f32], &[f32])) -> Result<U, PpoError>,
    ) -> Result<(T, U, Times), PpoError> {
        let mut clock = Clock::start();
        let (cfg, model) = (&self.cfg, &self.model);
        let rollout = with_streams(&mut self.rngs, &mut self.episodes, slots, |s| collect(cfg, model, s))?;
        clock.rollout_done();
        let (adv, ret) = gae_targets(self.cfg.gae(), &rollout)?;
        let up = update(&self.cfg, &mut self.model, &mut self.adam, &rollout, (&adv, &ret))?;
        let times = clock.finish();
        let samples = rollout.gae_input().rewards.len();
        count_iteration((&mut self.iteration, &mut self.env_steps, &mut self.wall_s), samples, &times);
        Ok((rollout, up, times))
    }
}

impl<C, M, R: super::curves::CurveRow> super::session::Progress for AttackerState<C, M, R> {
    type Row = R;
    fn iteration(&self) -> u64 {
        self.iteration
    }
    fn history(&self) -> &[R] {
        &self.history
    }
}

/// How one attacker's checkpoints are stored: magic, version, and its configuration's and
/// curve rows' codecs; the rest of the envelope is shared.
pub struct Format<C, R> {
    /// File magic.
    pub magic: &'static [u8; 8],
    /// Current format version (versions from 1 are read).
    pub version: u32,
    /// What the file is, in errors.
    pub what: &'static str,
    /// Writes the configuration.
    pub(crate) write_config: fn(&mut Writer, &C),
    /// Reads the configuration of a file of the given version.
    pub(crate) read_config: fn(&mut Reader<'_>, u32) -> Res<C>,
    /// Writes one curve row.
    pub(crate) write_row: fn(&mut Writer, &R),
    /// Reads one curve row.
    pub(crate) read_row: fn(&mut Reader<'_>) -> Res<R>,
}

impl<C: AttackConfig, R> Format<C, R> {
    /// The checkpoint bytes of `state`.
    pub fn encode<M: AttackModel<C>>(&self, state: &AttackerState<C, M, R>) -> Vec<u8> {
        let mut w = Writer::default();
        w.header(self.magic, self.version);
        (self.write_config)(&mut w, &state.cfg);
        for v in [state.victim_digest, state.iteration, state.env_steps, state.adam.t] {
            w.u64(v);
        }
        w.f64(state.wall_s);
        w.f32s(state.model.values());
        w.f32s(&state.adam.m);
        w.f32s(&state.adam.v);
        w.env_streams(&state.rngs, &state.episodes);
        w.rows(&state.history, self.write_row);
        seal(w)
    }

    /// Reads the header and configuration (checked).
    pub(crate) fn read_head(&self, r: &mut Reader<'_>) -> Res<C> {
        let version = r.header_in(self.magic, 1..=self.version, self.what)?;
        let cfg = (self.read_config)(r, version)?;
        cfg.validate().map_err(|e| e.to_string())?;
        Ok(cfg)
    }

    fn decode_body<M: AttackModel<C>>(&self, r: &mut Reader<'_>) -> Res<AttackerState<C, M, R>> {
        let cfg = self.read_head(r)?;
        M::fits(&cfg)?;
        let (victim_digest, iteration, env_steps, adam_t) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
        let wall_s = r.f64()?;
        let n = M::LEN;
        let model = M::from_values(r.f32s(n, "weights")?).ok_or("weights length")?;
        let adam = Adam { m: r.f32s(n, "adam m")?, v: r.f32s(n, "adam v")?, t: adam_t };
        let (rngs, episodes) = r.env_streams(cfg.envs())?;
        let history = r.rows(Some(iteration), self.read_row)?;
        Ok(AttackerState {
            cfg,
            victim_digest,
            model,
            adam,
            rngs,
            episodes,
            iteration,
            env_steps,
            wall_s,
            history,
        })
    }

    /// Parses checkpoint bytes (`path` names them in errors): CRC, magic, version, lengths
    /// and the configuration are checked.
    pub fn decode<M: AttackModel<C>>(
        &self,
        bytes: &[u8],
        path: &Path,
    ) -> Result<AttackerState<C, M, R>, PpoError> {
        decode_with(bytes, path, |r| self.decode_body(r))
    }

    /// Writes a checkpoint atomically (temp file + rename).
    pub fn save<M: AttackModel<C>>(
        &self,
        path: &Path,
        state: &AttackerState<C, M, R>,
    ) -> Result<(), PpoError> {
        write_file(path, &self.encode(state))
    }

    /// Reads a checkpoint.
    pub fn load<M: AttackModel<C>>(&self, path: &Path) -> Result<AttackerState<C, M, R>, PpoError> {
        self.decode(&read_file(path)?, path)
    }
}

/// The state `start` gives against the victim of digest `digest`: `None` for a fresh run
/// (the trainer builds it from its options), else the checkpoint resumed ([`resume_against`])
/// or adapted ([`adapt_against`]).
pub fn start_state<C: AttackConfig, M: AttackModel<C>, R>(
    start: Start<'_>,
    digest: u64,
    load: impl FnOnce(&Path) -> Result<AttackerState<C, M, R>, PpoError>,
) -> Option<anyhow::Result<AttackerState<C, M, R>>> {
    match start {
        Start::Fresh => None,
        Start::Resume(p) => Some(resume_against(p, digest, load)),
        Start::Adapt(p) => Some(adapt_against(p, digest, load)),
    }
}

/// A fresh run against the victim of digest `digest` whose settings and networks are those
/// of the checkpoint at `path` (any victim's): [`Start::Adapt`].
pub fn adapt_against<C: AttackConfig, M: AttackModel<C>, R>(
    path: &Path,
    digest: u64,
    load: impl FnOnce(&Path) -> Result<AttackerState<C, M, R>, PpoError>,
) -> anyhow::Result<AttackerState<C, M, R>> {
    let trained = load(path)?;
    let mut fresh = AttackerState::new(trained.cfg, digest)?;
    fresh.model = trained.model;
    Ok(fresh)
}

/// Loads the checkpoint at `path` with `load` and checks that it was trained against the
/// victim of digest `digest`.
pub fn resume_against<C, M, R>(
    path: &Path,
    digest: u64,
    load: impl FnOnce(&Path) -> Result<AttackerState<C, M, R>, PpoError>,
) -> anyhow::Result<AttackerState<C, M, R>> {
    let s = load(path)?;
    if s.victim_digest != digest {
        anyhow::bail!("{}: the checkpoint was trained against another victim", path.display());
    }
    Ok(s)
}
