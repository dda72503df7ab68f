//! Mask-trainer checkpoints: the whole [`StarTrainState`] (configuration, victim digest,
//! weights, Adam moments and step, per-env RNG states and episode counters, iteration, env
//! steps, wall time, learning curve) as little-endian bytes with a CRC-32, written
//! atomically, in the on-policy core's envelope ([`crate::onpolicy::attacker::Format`]);
//! this file says how the configuration and the curve rows are stored. Floats are stored as their bits, so a resumed run continues
//! exactly.

use std::path::Path;

use firmware::attack::BudgetUnit;

use super::config::StarConfig;
use super::trainer::{StarIterationStats, StarTrainState};
use crate::onpolicy::attacker::Format;
use crate::onpolicy::PpoHyper;
use crate::ppo::checkpoint::{read_float_row, write_float_row, Reader, Res, Writer};
use crate::ppo::PpoError;

/// File magic.
pub const MAGIC: &[u8; 8] = b"STARMSKC";
/// Format version: 2 adds the budget unit after the seed (version 1, still read, was always
/// in normalised units).
pub const VERSION: u32 = 2;

/// The configuration's floats after the shared group's.
const CONFIG_FLOATS: usize = 10;

fn write_config(w: &mut Writer, c: &StarConfig) {
    c.ppo.write(w);
    let f = [
        c.alpha,
        c.value_coef,
        c.lr,
        c.max_grad_norm,
        c.eps,
        c.temperature,
        c.beta,
        c.noise_scale,
        c.fall_penalty,
        c.value_scale,
    ];
    f.iter().for_each(|v| w.f32(*v));
    w.u64(c.seed);
    w.u64(unit_code(c.eps_unit));
}

/// The budget unit as stored (0 normalised, 1 raw).
pub(crate) fn unit_code(unit: BudgetUnit) -> u64 {
    match unit {
        BudgetUnit::Normalised => 0,
        BudgetUnit::Raw => 1,
    }
}

/// [`unit_code`]'s inverse.
pub(crate) fn unit_from_code(code: u64) -> Res<BudgetUnit> {
    match code {
        0 => Ok(BudgetUnit::Normalised),
        1 => Ok(BudgetUnit::Raw),
        c => Err(format!("budget unit code {c} (expected 0 or 1)")),
    }
}

fn read_config(r: &mut Reader<'_>, version: u32) -> Res<StarConfig> {
    let ppo = PpoHyper::read(r)?;
    let f: Vec<f32> = (0..CONFIG_FLOATS).map(|_| r.f32()).collect::<Res<_>>()?;
    Ok(StarConfig {
        ppo,
        alpha: f[0],
        value_coef: f[1],
        lr: f[2],
        max_grad_norm: f[3],
        eps: f[4],
        temperature: f[5],
        beta: f[6],
        noise_scale: f[7],
        fall_penalty: f[8],
        value_scale: f[9],
        seed: r.u64()?,
        eps_unit: if version >= 2 { unit_from_code(r.u64()?)? } else { BudgetUnit::Normalised },
    })
}

/// The mask trainer's checkpoints, in the core's envelope.
pub const FORMAT: Format<StarConfig, StarIterationStats> = Format {
    magic: MAGIC,
    version: VERSION,
    what: "STAR mask checkpoint",
    write_config,
    read_config,
    write_row: write_float_row,
    read_row: read_float_row,
};

/// The checkpoint bytes of `state`.
pub fn encode(state: &StarTrainState) -> Vec<u8> {
    FORMAT.encode(state)
}

/// Parses checkpoint bytes (`path` names them in errors): CRC, magic, version, lengths and
/// the configuration are checked.
pub fn decode(bytes: &[u8], path: &Path) -> Result<StarTrainState, PpoError> {
    FORMAT.decode(bytes, path)
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<StarTrainState, PpoError> {
    FORMAT.load(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> StarTrainState {
        let cfg = StarConfig {
            ppo: PpoHyper { envs: 3, steps: 4, ..StarConfig::default().ppo },
            ..StarConfig::default()
        };
        let mut s = StarTrainState::new(cfg, 42).unwrap();
        s.adam.m[5] = 0.25;
        s.adam.t = 7;
        s.episodes[1] = 9;
        s.rngs[2].gaussian();
        s.iteration = 1;
        s.history.push(StarIterationStats {
            iteration: 1,
            victim_reward: 0.3,
            ..StarIterationStats::default()
        });
        s
    }

    #[test]
    fn round_trip_is_exact() {
        let s = state();
        assert_eq!(decode(&encode(&s), Path::new("x")).unwrap(), s);
    }

    #[test]
    fn corruption_and_truncation_are_errors() {
        crate::onpolicy::checks::assert_corruption_refused(&encode(&state()), decode);
    }
}
