//! Defense checkpoints: the defense settings, wall time, mask weights and learning curve,
//! then the whole PPO checkpoint ([`crate::ppo::checkpoint::encode`]) as an embedded block,
//! little-endian with a CRC-32, written atomically. Floats are stored as their bits, and the
//! attack RNGs are re-derived per iteration from the seed, so a resumed run continues
//! exactly.

use std::path::Path;

use firmware::attack::star::MaskBody;
use firmware::attack::BudgetUnit;
use firmware::pod::F32Pod;

use super::state::{CurveEval, DefendMethod, DefendParams, DefendState, DefendStats};
use crate::ppo::checkpoint::{
    self as ppo_ckpt, decode_with, read_file, read_float_row, seal, write_file, write_float_row, Reader, Res,
    Writer,
};
use crate::ppo::PpoError;
use crate::star_train::checkpoint::{unit_code, unit_from_code};
use plant::params::Params;

/// File magic.
pub const MAGIC: &[u8; 8] = b"STARDEFC";
/// Format version: 2 adds the budget unit after eps (version 1, still read, was always in
/// normalised units); 3 adds the method (STAR or SA-PPO with its kappa and steps) after the
/// curve settings and each curve row's regulariser KL (version 2, still read, was STAR).
pub const VERSION: u32 = 3;

fn write_row(w: &mut Writer, s: &DefendStats) {
    w.u64(s.iteration);
    w.u64(u64::from(s.attacked));
    w.f32(s.perturbation_linf);
    write_float_row(w, &s.ppo);
    match &s.eval {
        Some(e) => {
            w.u64(1);
            for v in [e.clean_reward, e.star_reward, e.clean_velocity, e.star_velocity, e.star_fall_rate_pct]
            {
                w.f32(v);
            }
        }
        None => w.u64(0),
    }
    w.f32(s.smoothness_kl);
}

fn read_row(r: &mut Reader<'_>, version: u32) -> Res<DefendStats> {
    let iteration = r.u64()?;
    let attacked = r.u64()? == 1;
    let perturbation_linf = r.f32()?;
    let ppo = read_float_row(r)?;
    let eval = match r.u64()? {
        0 => None,
        1 => {
            let f: Vec<f32> = (0..5).map(|_| r.f32()).collect::<Res<_>>()?;
            Some(CurveEval {
                clean_reward: f[0],
                star_reward: f[1],
                clean_velocity: f[2],
                star_velocity: f[3],
                star_fall_rate_pct: f[4],
            })
        }
        v => return Err(format!("curve evaluation flag {v}")),
    };
    let smoothness_kl = if version >= 3 { r.f32()? } else { 0.0 };
    Ok(DefendStats { iteration, attacked, perturbation_linf, ppo, eval, smoothness_kl })
}

/// The checkpoint bytes of `state`.
pub fn encode(state: &DefendState) -> Vec<u8> {
    let mut w = Writer::default();
    w.header(MAGIC, VERSION);
    let p = &state.params;
    w.f32(p.eps);
    w.u64(unit_code(p.eps_unit));
    w.u64(p.victim_digest);
    for v in [p.warmup, p.seed, p.start_iteration, u64::from(p.eval_episodes), u64::from(p.eval_steps)] {
        w.u64(v);
    }
    let (code, kappa, steps) = match p.method {
        DefendMethod::Star => (0, 0.0, 0),
        DefendMethod::SaPpo { kappa, steps } => (1, kappa, steps),
    };
    w.u64(code);
    w.f32(kappa);
    w.u64(u64::from(steps));
    w.f64(state.wall_s);
    w.f32s(state.mask.flat());
    w.rows(&state.history, write_row);
    let ppo = ppo_ckpt::encode(&state.ppo);
    w.u64(ppo.len() as u64);
    w.0.extend_from_slice(&ppo);
    seal(w)
}

fn decode_body(r: &mut Reader<'_>, path: &Path) -> Res<DefendState> {
    let version = r.header_in(MAGIC, 1..=VERSION, "defense checkpoint")?;
    let eps = r.f32()?;
    let (eps_unit, victim_digest) =
        if version >= 2 { (unit_from_code(r.u64()?)?, r.u64()?) } else { (BudgetUnit::Normalised, 0) };
    let (warmup, seed, start_iteration) = (r.u64()?, r.u64()?, r.u64()?);
    let count = |v: u64| u32::try_from(v).map_err(|_| "count out of range".to_string());
    let (eval_episodes, eval_steps) = (count(r.u64()?)?, count(r.u64()?)?);
    let method = if version >= 3 {
        let (code, kappa, steps) = (r.u64()?, r.f32()?, count(r.u64()?)?);
        match code {
            0 => DefendMethod::Star,
            1 => DefendMethod::SaPpo { kappa, steps },
            c => return Err(format!("defense method code {c} (expected 0 or 1)")),
        }
    } else {
        DefendMethod::Star
    };
    let params = DefendParams {
        method,
        eps,
        eps_unit,
        victim_digest,
        warmup,
        seed,
        start_iteration,
        eval_episodes,
        eval_steps,
    };
    let wall_s = r.f64()?;
    let mask = Params::from_flat(r.f32s(<MaskBody as F32Pod>::LEN, "mask")?).ok_or("mask length")?;
    let history = r.rows(None, |r| read_row(r, version))?;
    let rows = history.len();
    let len = r.usize()?;
    let end = r.pos.checked_add(len).filter(|e| *e <= r.bytes.len()).ok_or("truncated PPO block")?;
    let ppo = ppo_ckpt::decode(&r.bytes[r.pos..end], path).map_err(|e| e.to_string())?;
    r.pos = end;
    if ppo.iteration < start_iteration || ppo.iteration - start_iteration != rows as u64 {
        return Err(format!("{rows} curve rows for PPO iterations {start_iteration}..{}", ppo.iteration));
    }
    Ok(DefendState { ppo, params, mask, wall_s, history })
}

/// Parses checkpoint bytes (`path` names them in errors).
pub fn decode(bytes: &[u8], path: &Path) -> Result<DefendState, PpoError> {
    decode_with(bytes, path, |r| decode_body(r, path))
}

/// Writes a checkpoint atomically (temp file + rename).
pub fn save(path: &Path, state: &DefendState) -> Result<(), PpoError> {
    write_file(path, &encode(state))
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<DefendState, PpoError> {
    decode(&read_file(path)?, path)
}

impl plant::victim::Artifact for DefendState {
    const WHAT: &'static str = "defense checkpoint";

    /// The robot is the embedded PPO checkpoint's.
    fn read(path: &Path) -> anyhow::Result<(Self, firmware::image::RobotId)> {
        let state = load(path)?;
        let robot = state.ppo.robot;
        Ok((state, robot))
    }
}
