//! The certifier's scratch: fixed-size arrays sized by a widest layer `W` and a layer count
//! `L`, provided by the caller (a static on the MCU), so a bound allocates nothing.
//!
//! [`ShapedCertifyWork`] fits every network [`crate::shaped`] accepts ([`MAX_WIDTH`] wide,
//! [`MAX_LAYERS`] deep: 92 KiB); [`VictimCertifyWork`] fits the shipped victims'
//! 34 -> 128 -> 128 -> 12 (12.5 KiB).

use super::relax::Relaxation;
use crate::shaped::{MAX_LAYERS, MAX_WIDTH};

/// Scratch for networks at most `W` wide (every layer's inputs and outputs) and `L` layers
/// deep.
#[derive(Clone, Debug)]
pub struct CertifyWork<const W: usize, const L: usize> {
    /// The bounds found so far.
    pub(crate) state: State<W, L>,
    /// Two vectors of the backward pass (and a layer's input bounds in its interval pass).
    pub(crate) vec: [[f32; W]; 2],
}

/// The bounds a propagation keeps from layer to layer.
#[derive(Clone, Debug)]
pub(crate) struct State<const W: usize, const L: usize> {
    /// The input box (network input units).
    pub(crate) input_lo: [f32; W],
    pub(crate) input_hi: [f32; W],
    /// Each layer's pre-activation bounds.
    pub(crate) pre_lo: [[f32; W]; L],
    pub(crate) pre_hi: [[f32; W]; L],
    /// Per layer and output `o`: `sum_i |w[o][i]| max|h_i|` over the layer's input bounds,
    /// which scales the rounding error of that output and of a backward step through it.
    pub(crate) reach: [[f32; W]; L],
    /// Each layer's activation relaxations (layers that feed another).
    pub(crate) relax: [[Relaxation; W]; L],
}

/// Scratch for any shaped network (imported policies).
pub type ShapedCertifyWork = CertifyWork<MAX_WIDTH, MAX_LAYERS>;

/// Scratch for the shipped victims' network.
pub type VictimCertifyWork = CertifyWork<128, 3>;

impl<const W: usize, const L: usize> Default for CertifyWork<W, L> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize, const L: usize> CertifyWork<W, L> {
    /// Zeroed scratch.
    pub const fn new() -> Self {
        const R: Relaxation = Relaxation {
            lower: super::relax::Line { slope: 0.0, intercept: 0.0 },
            upper: super::relax::Line { slope: 0.0, intercept: 0.0 },
        };
        Self {
            state: State {
                input_lo: [0.0; W],
                input_hi: [0.0; W],
                pre_lo: [[0.0; W]; L],
                pre_hi: [[0.0; W]; L],
                reach: [[0.0; W]; L],
                relax: [[R; W]; L],
            },
            vec: [[0.0; W]; 2],
        }
    }

    /// The widest layer this scratch holds.
    pub const WIDTH: usize = W;
    /// The most layers this scratch holds.
    pub const LAYERS: usize = L;
}
