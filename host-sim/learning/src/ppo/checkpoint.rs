//! Checkpoints: the whole [`TrainState`] (robot, configuration, weights, std, Adam moments
//! and step, learning rate, normaliser, per-env RNG states and episode counters, iteration,
//! env steps, wall time, learning curve) as little-endian bytes with a CRC-32, written
//! atomically. Floats are stored as their bits, so a resumed run continues exactly.
//!
//! Format version 2 stores the robot (a u64 after the header: 0 none, 1 ANYmal, 2 Aliengo,
//! the weights-image tags); version 1, still read, names no robot.

use std::path::Path;

use firmware::crc32::crc32;
use firmware::image::RobotId;
use firmware::rng::FirmwareRng;

use super::adam::Adam;
use super::adaptive_lr::KlSchedule;
use super::config::PpoConfig;
use super::error::PpoError;
use super::model::ActorCritic;
use super::normalizer::RunningNorm;
use super::trainer::TrainState;
use crate::onpolicy::curves::FloatRow;
use crate::onpolicy::PpoHyper;

/// File magic.
pub const MAGIC: &[u8; 8] = b"STARPPOC";
/// Format version: 2 adds the robot after the header (version 1, still read, names none).
pub const VERSION: u32 = 2;

/// The robot as stored (the weights image's tag values).
pub(crate) fn robot_code(robot: RobotId) -> u64 {
    match robot {
        RobotId::Unspecified => 0,
        RobotId::Anymal => 1,
        RobotId::Aliengo => 2,
    }
}

/// [`robot_code`]'s inverse.
pub(crate) fn robot_from_code(code: u64) -> Res<RobotId> {
    match code {
        0 => Ok(RobotId::Unspecified),
        1 => Ok(RobotId::Anymal),
        2 => Ok(RobotId::Aliengo),
        c => Err(format!("robot code {c} (expected 0, 1 or 2)")),
    }
}

/// Little-endian byte writer (shared with the STAR mask trainer's checkpoints).
#[derive(Default)]
pub(crate) struct Writer(pub(crate) Vec<u8>);

impl Writer {
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.f32(*x));
    }
    /// File magic and format version.
    pub(crate) fn header(&mut self, magic: &[u8; 8], version: u32) {
        self.0.extend_from_slice(magic);
        self.0.extend_from_slice(&version.to_le_bytes());
    }
    /// Per-environment RNG states and episode counters, paired.
    pub(crate) fn env_streams(&mut self, rngs: &[FirmwareRng], episodes: &[u64]) {
        self.u64(rngs.len() as u64);
        for (rng, ep) in rngs.iter().zip(episodes) {
            self.0.extend_from_slice(&rng.state());
            self.u64(*ep);
        }
    }
    /// A count, then each row.
    pub(crate) fn rows<T>(&mut self, rows: &[T], write: impl Fn(&mut Self, &T)) {
        self.u64(rows.len() as u64);
        rows.iter().for_each(|row| write(self, row));
    }
}

/// Little-endian byte reader with typed truncation errors (shared with the STAR trainer).
pub(crate) struct Reader<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) pos: usize,
}

pub(crate) type Res<T> = Result<T, String>;

impl Reader<'_> {
    pub(crate) fn take<const N: usize>(&mut self) -> Res<[u8; N]> {
        let end = self.pos.checked_add(N).filter(|e| *e <= self.bytes.len()).ok_or("truncated")?;
        let mut out = [0u8; N];
        out.copy_from_slice(&self.bytes[self.pos..end]);
        self.pos = end;
        Ok(out)
    }
    pub(crate) fn u64(&mut self) -> Res<u64> {
        self.take::<8>().map(u64::from_le_bytes)
    }
    pub(crate) fn usize(&mut self) -> Res<usize> {
        usize::try_from(self.u64()?).map_err(|_| "count out of range".to_string())
    }
    pub(crate) fn f32(&mut self) -> Res<f32> {
        self.take::<4>().map(f32::from_le_bytes)
    }
    pub(crate) fn f64(&mut self) -> Res<f64> {
        self.take::<8>().map(f64::from_le_bytes)
    }
    pub(crate) fn f32s(&mut self, expected: usize, what: &str) -> Res<Vec<f32>> {
        let n = self.usize()?;
        if n != expected {
            return Err(format!("{what}: {n} values, expected {expected}"));
        }
        (0..n).map(|_| self.f32()).collect()
    }
    /// Checks the file magic and that the format version is one of `versions`; returns it.
    pub(crate) fn header_in(
        &mut self,
        magic: &[u8; 8],
        versions: std::ops::RangeInclusive<u32>,
        what: &str,
    ) -> Res<u32> {
        if &self.take::<8>()? != magic {
            return Err(format!("not a {what} (magic)"));
        }
        let found = u32::from_le_bytes(self.take::<4>()?);
        if !versions.contains(&found) {
            return Err(format!("version {found}, expected {}..={}", versions.start(), versions.end()));
        }
        Ok(found)
    }
    /// What [`Writer::env_streams`] wrote, for exactly `envs` environments.
    pub(crate) fn env_streams(&mut self, envs: usize) -> Res<(Vec<FirmwareRng>, Vec<u64>)> {
        let n = self.usize()?;
        if n != envs {
            return Err(format!("{n} env states for {envs} envs"));
        }
        let (mut rngs, mut episodes) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            rngs.push(FirmwareRng::from_state(self.take::<16>()?));
            episodes.push(self.u64()?);
        }
        Ok((rngs, episodes))
    }
    /// What [`Writer::rows`] wrote; `expected` rows when given.
    pub(crate) fn rows<T>(
        &mut self,
        expected: Option<u64>,
        read: impl Fn(&mut Self) -> Res<T>,
    ) -> Res<Vec<T>> {
        let n = self.usize()?;
        if let Some(e) = expected.filter(|e| *e != n as u64) {
            return Err(format!("{n} history rows for {e} iterations"));
        }
        (0..n).map(|_| read(self)).collect()
    }
}

fn write_config(w: &mut Writer, c: &PpoConfig) {
    c.ppo.write(w);
    let s = &c.schedule;
    let rest = [c.value_coef, c.max_grad_norm, c.lr, s.desired_kl, s.min_lr, s.max_lr, s.factor];
    for v in rest.into_iter().chain([c.init_std, c.min_std, c.terminal_reward]) {
        w.f32(v);
    }
    w.u64(c.seed);
}

fn read_config(r: &mut Reader<'_>) -> Res<PpoConfig> {
    let ppo = PpoHyper::read(r)?;
    let f: Vec<f32> = (0..10).map(|_| r.f32()).collect::<Res<_>>()?;
    let schedule = KlSchedule { desired_kl: f[3], min_lr: f[4], max_lr: f[5], factor: f[6] };
    Ok(PpoConfig {
        ppo,
        value_coef: f[0],
        max_grad_norm: f[1],
        lr: f[2],
        schedule,
        init_std: f[7],
        min_std: f[8],
        terminal_reward: f[9],
        seed: r.u64()?,
    })
}

/// A curve row as stored: its iteration, then its f32 columns.
pub(crate) fn write_float_row<R: FloatRow>(w: &mut Writer, row: &R) {
    w.u64(row.iteration());
    row.floats().iter().for_each(|v| w.f32(*v));
}

/// [`write_float_row`]'s inverse.
pub(crate) fn read_float_row<R: FloatRow>(r: &mut Reader<'_>) -> Res<R> {
    let iteration = r.u64()?;
    let f: Vec<f32> = (0..R::FLOATS).map(|_| r.f32()).collect::<Res<_>>()?;
    Ok(R::from_floats(iteration, &f))
}

/// The checkpoint bytes of `state`.
pub fn encode(state: &TrainState) -> Vec<u8> {
    let mut w = Writer::default();
    w.header(MAGIC, VERSION);
    w.u64(robot_code(state.robot));
    write_config(&mut w, &state.cfg);
    for v in [state.iteration, state.env_steps, state.adam.t] {
        w.u64(v);
    }
    w.f64(state.wall_s);
    w.f32(state.lr);
    w.f32s(state.model.flat());
    w.f32s(&state.adam.m);
    w.f32s(&state.adam.v);
    w.f64(state.norm.count);
    state.norm.mean.iter().chain(&state.norm.var).for_each(|v| w.f64(*v));
    w.env_streams(&state.rngs, &state.episodes);
    w.rows(&state.history, write_float_row);
    seal(w)
}

fn decode_body(r: &mut Reader<'_>) -> Res<TrainState> {
    let version = r.header_in(MAGIC, 1..=VERSION, "checkpoint")?;
    let robot = if version >= 2 { robot_from_code(r.u64()?)? } else { RobotId::Unspecified };
    let cfg = read_config(r)?;
    cfg.validate().map_err(|e| e.to_string())?;
    let (iteration, env_steps, adam_t) = (r.u64()?, r.u64()?, r.u64()?);
    let wall_s = r.f64()?;
    let lr = r.f32()?;
    let n = ActorCritic::LEN;
    let model = ActorCritic::from_flat(r.f32s(n, "weights")?).ok_or("weights length")?;
    let adam = Adam { m: r.f32s(n, "adam m")?, v: r.f32s(n, "adam v")?, t: adam_t };
    let count = r.f64()?;
    let mut norm = RunningNorm { count, ..RunningNorm::default() };
    for v in norm.mean.iter_mut().chain(norm.var.iter_mut()) {
        *v = r.f64()?;
    }
    let (rngs, episodes) = r.env_streams(cfg.ppo.envs)?;
    let history = r.rows(Some(iteration), read_float_row)?;
    Ok(TrainState {
        cfg,
        model,
        adam,
        lr,
        norm,
        rngs,
        episodes,
        iteration,
        env_steps,
        wall_s,
        history,
        robot,
    })
}

/// Parses checkpoint bytes (`path` names them in errors); checks CRC, magic, version,
/// lengths and the configuration.
pub fn decode(bytes: &[u8], path: &Path) -> Result<TrainState, PpoError> {
    decode_with(bytes, path, decode_body)
}

/// Appends the CRC-32 of everything written so far and returns the bytes.
pub(crate) fn seal(mut w: Writer) -> Vec<u8> {
    let crc = crc32(&w.0);
    w.0.extend_from_slice(&crc.to_le_bytes());
    w.0
}

/// Checks the trailing CRC-32 of `bytes`, parses the body with `parse` and checks that it
/// used every byte; errors name `path`.
pub(crate) fn decode_with<T>(
    bytes: &[u8],
    path: &Path,
    parse: impl FnOnce(&mut Reader<'_>) -> Res<T>,
) -> Result<T, PpoError> {
    let err = |problem: String| PpoError::Checkpoint { path: path.into(), problem };
    let body_len = bytes.len().checked_sub(4).ok_or_else(|| err("truncated".into()))?;
    let (body, crc) = bytes.split_at(body_len);
    let mut c = [0u8; 4];
    c.copy_from_slice(crc);
    if crc32(body) != u32::from_le_bytes(c) {
        return Err(err("CRC mismatch (corrupt or truncated)".into()));
    }
    let mut r = Reader { bytes: body, pos: 0 };
    let state = parse(&mut r).map_err(err)?;
    if r.pos != body.len() {
        return Err(err(format!("{} trailing bytes", body.len() - r.pos)));
    }
    Ok(state)
}

/// Writes checkpoint bytes atomically (temp file + rename).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), PpoError> {
    plant::image_io::write_atomic(path, bytes).map_err(|source| PpoError::Io { path: path.into(), source })
}

/// Reads checkpoint bytes.
pub fn read_file(path: &Path) -> Result<Vec<u8>, PpoError> {
    plant::image_io::read_input(path, plant::image_io::MAX_DATA_BYTES)
        .map_err(|source| PpoError::Io { path: path.into(), source })
}

/// Writes a checkpoint atomically (temp file + rename).
pub fn save(path: &Path, state: &TrainState) -> Result<(), PpoError> {
    write_file(path, &encode(state))
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<TrainState, PpoError> {
    decode(&read_file(path)?, path)
}

impl plant::victim::Artifact for TrainState {
    const WHAT: &'static str = "PPO checkpoint";

    fn read(path: &Path) -> anyhow::Result<(Self, RobotId)> {
        let state = load(path)?;
        let robot = state.robot;
        Ok((state, robot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::trainer::IterationStats;
    use firmware::obs::OBS_DIM;

    fn state() -> TrainState {
        let cfg = PpoConfig {
            ppo: PpoHyper { envs: 3, steps: 4, ..PpoConfig::default().ppo },
            ..PpoConfig::default()
        };
        let mut s = TrainState::new(cfg).unwrap();
        s.adam.m[5] = 0.25;
        s.adam.t = 7;
        s.norm.update(&[[0.5; OBS_DIM]]);
        s.episodes[1] = 9;
        s.rngs[2].gaussian();
        s.iteration = 1;
        s.history.push(IterationStats { iteration: 1, mean_reward: 0.3, ..IterationStats::default() });
        s
    }

    #[test]
    fn round_trip_is_exact() {
        let s = state();
        let back = decode(&encode(&s), Path::new("x")).unwrap();
        assert_eq!(back, s);
    }

    /// `bytes` (version 2) as version 1 wrote them: no robot after the header.
    fn as_version_1(bytes: &[u8]) -> Vec<u8> {
        let body = &bytes[..bytes.len() - 4];
        let mut w = Writer::default();
        w.header(MAGIC, 1);
        w.0.extend_from_slice(&body[20..]);
        seal(w)
    }

    #[test]
    fn checkpoints_record_their_robot() {
        let s = TrainState { robot: RobotId::Aliengo, ..state() };
        let bytes = encode(&s);
        assert_eq!(&bytes[8..12], &2u32.to_le_bytes());
        let back = decode(&bytes, Path::new("x")).unwrap();
        assert_eq!(back.robot, RobotId::Aliengo);
        assert_eq!(back, s);
    }

    #[test]
    fn version_1_checkpoints_still_load_and_name_no_robot() {
        let s = TrainState { robot: RobotId::Anymal, ..state() };
        let old = as_version_1(&encode(&s));
        let back = decode(&old, Path::new("v1")).unwrap();
        assert_eq!(back.robot, RobotId::Unspecified);
        assert_eq!(back, TrainState { robot: RobotId::Unspecified, ..s });
    }

    #[test]
    fn an_unknown_robot_code_is_an_error() {
        let mut w = Writer::default();
        w.header(MAGIC, VERSION);
        w.u64(7);
        let bytes = encode(&state());
        w.0.extend_from_slice(&bytes[20..bytes.len() - 4]);
        let e = decode(&seal(w), Path::new("x")).unwrap_err().to_string();
        assert!(e.contains("robot code 7"), "{e}");
    }

    #[test]
    fn corruption_and_truncation_are_errors() {
        crate::onpolicy::checks::assert_corruption_refused(&encode(&state()), decode);
    }
}
