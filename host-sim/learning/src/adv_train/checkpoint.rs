//! Adversary-trainer checkpoints: the whole [`AdvTrainState`] (configuration with the kind,
//! victim digest, weights, Adam moments and step, per-env RNG states and episode counters,
//! iteration, env steps, wall time, learning curve) as little-endian bytes with a CRC-32,
//! written atomically, with the victim trainer's framing ([`crate::ppo::checkpoint`]).
//! Floats are stored as their bits, so a resumed run continues exactly.

use std::path::Path;

use super::config::AdvConfig;
use super::kind::AdversaryKind;
use super::trainer::{AdvIterationStats, AdvTrainState};
use super::update::AdvUpdateStats;
use crate::onpolicy::attacker::Format;
use crate::onpolicy::PpoHyper;
use crate::ppo::checkpoint::{decode_with, read_file, read_float_row, write_float_row, Reader, Res, Writer};
use crate::ppo::PpoError;
use crate::star_train::checkpoint::{unit_code, unit_from_code};

/// File magic.
pub const MAGIC: &[u8; 8] = b"STARADVC";
/// Format version.
pub const VERSION: u32 = 1;

/// The configuration's floats after the shared group's (the last two are reserved, 0).
const CONFIG_FLOATS: usize = 11;

fn write_config(w: &mut Writer, c: &AdvConfig) {
    w.u64(c.kind.code());
    w.u64(u64::from(c.realiser_steps));
    c.ppo.write(w);
    let f = [
        c.entropy_coef,
        c.value_coef,
        c.value_scale,
        c.lr,
        c.max_grad_norm,
        c.init_std,
        c.min_std,
        c.eps,
        c.fall_penalty,
        0.0,
        0.0,
    ];
    f.iter().for_each(|v| w.f32(*v));
    w.u64(unit_code(c.eps_unit));
    w.u64(c.seed);
}

fn read_config(r: &mut Reader<'_>, _version: u32) -> Res<AdvConfig> {
    let kind = AdversaryKind::from_code(r.u64()?).ok_or("unknown adversary kind")?;
    let realiser_steps = u32::try_from(r.u64()?).map_err(|_| "realiser steps out of range")?;
    let ppo = PpoHyper::read(r)?;
    let f: Vec<f32> = (0..CONFIG_FLOATS).map(|_| r.f32()).collect::<Res<_>>()?;
    Ok(AdvConfig {
        kind,
        realiser_steps,
        ppo,
        entropy_coef: f[0],
        value_coef: f[1],
        value_scale: f[2],
        lr: f[3],
        max_grad_norm: f[4],
        init_std: f[5],
        min_std: f[6],
        eps: f[7],
        fall_penalty: f[8],
        eps_unit: unit_from_code(r.u64()?)?,
        seed: r.u64()?,
    })
}

/// The learning curve's CSV header (units: velocity m/s, perturbation normalised units,
/// times s, rates per control step).
pub const HEADER: &str = "iteration,victim_reward,victim_velocity_mps,fall_rate,perturbation_linf,mean_std,env_steps_per_s,sim_s,update_s,surrogate,value_loss,grad_norm";

impl crate::onpolicy::rollout::OwnColumns for super::trainer::HeadFigures {
    const HEADER: &'static str = HEADER;
}

crate::columns!(AdvUpdateStats [surrogate, value_loss, grad_norm]);

/// The adversary trainer's checkpoints, in the core's envelope.
pub const FORMAT: Format<AdvConfig, AdvIterationStats> = Format {
    magic: MAGIC,
    version: VERSION,
    what: "adversary checkpoint",
    write_config,
    read_config,
    write_row: write_float_row,
    read_row: read_float_row,
};

/// The checkpoint bytes of `state`.
pub fn encode<const D: usize>(state: &AdvTrainState<D>) -> Vec<u8> {
    FORMAT.encode(state)
}

/// Parses checkpoint bytes (`path` names them in errors).
pub fn decode<const D: usize>(bytes: &[u8], path: &Path) -> Result<AdvTrainState<D>, PpoError> {
    FORMAT.decode(bytes, path)
}

/// The kind a checkpoint holds, read from its configuration (to pick the head's width).
pub fn kind_of(path: &Path) -> Result<AdversaryKind, PpoError> {
    let bytes = read_file(path)?;
    decode_with(&bytes, path, |r| {
        let kind = FORMAT.read_head(r)?.kind;
        // The CRC covered the rest (the state), which only `decode` reads.
        r.pos = r.bytes.len();
        Ok(kind)
    })
}

/// Reads a checkpoint.
pub fn load<const D: usize>(path: &Path) -> Result<AdvTrainState<D>, PpoError> {
    FORMAT.load(path)
}
