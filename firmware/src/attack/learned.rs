//! What the learned attacks share: a small network `34 -> 64 -> 64 -> 64 -> D` on the clean
//! normalised state with a Gaussian around its output (the optimal attack's perturbation
//! action, D = 34; PA-AD's director, D = 12), as a weights image body.
//!
//! The body's normaliser is applied to the victim-normalised state first (the trainers write
//! the identity: mean 0, variance 1); its `out_std` is the Gaussian's std in network output
//! units. The output affine (`out_offset`, `out_scale`) is unused.

use crate::mlp::{Mlp, Trace};
use crate::obs::{NormObs, OBS_DIM};
use crate::policy::{BodyError, NetBody};
use crate::rng::FirmwareRng;

/// Width of a learned attack network's hidden layers.
pub const HEAD_HIDDEN: usize = 64;
/// A learned attack network: 34 -> 64 -> 64 -> 64 -> D.
pub type HeadNet<const D: usize> = Mlp<OBS_DIM, HEAD_HIDDEN, D, 2>;
/// What a learned attack's weights image holds.
pub type HeadBody<const D: usize> = NetBody<OBS_DIM, HEAD_HIDDEN, D, 2>;
/// Hidden-layer outputs of one forward pass.
pub type HeadTrace = Trace<HEAD_HIDDEN, 2>;

/// How a learned attack turns its Gaussian into an action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadSampling {
    /// The mean (evaluation, the MCU).
    Mean,
    /// `mean + out_std * N(0, I)`: D Gaussian draws per tick (training).
    Sample,
}

/// A validated head network, borrowed (in flash on the MCU), with its normaliser's divisors.
#[derive(Clone, Debug)]
pub struct Head<'h, const D: usize> {
    body: &'h HeadBody<D>,
    input_std: [f32; OBS_DIM],
    sampling: HeadSampling,
    /// The last tick's action and the mean it was drawn around.
    last: Option<([f32; D], [f32; D])>,
}

impl<'h, const D: usize> Head<'h, D> {
    /// A head over a validated body.
    pub fn new(body: &'h HeadBody<D>, sampling: HeadSampling) -> Result<Self, BodyError> {
        body.validate()?;
        Ok(Self { body, input_std: body.input_std(), sampling, last: None })
    }

    /// The body.
    pub fn body(&self) -> &'h HeadBody<D> {
        self.body
    }

    /// The network's input at a clean normalised state (its own normaliser applied).
    pub fn input(&self, clean: &NormObs) -> [f32; OBS_DIM] {
        let mut x = [0.0f32; OBS_DIM];
        for i in 0..OBS_DIM {
            x[i] = (clean.0[i] - self.body.obs_mean[i]) / self.input_std[i];
        }
        x
    }

    /// The Gaussian's mean at a clean state.
    pub fn mean(&self, clean: &NormObs) -> [f32; D] {
        let mut y = [0.0f32; D];
        self.body.net.forward(&self.input(clean), &mut HeadTrace::default(), &mut y);
        y
    }

    /// This tick's action (mean, or a draw), remembered for [`Head::last`].
    pub fn act(&mut self, clean: &NormObs, rng: &mut FirmwareRng) -> [f32; D] {
        let mean = self.mean(clean);
        let mut a = mean;
        if self.sampling == HeadSampling::Sample {
            a.iter_mut().zip(&self.body.out_std).for_each(|(v, s)| *v += *s * rng.gaussian());
        }
        self.last = Some((a, mean));
        a
    }

    /// The action of the last tick (`None` before the first).
    pub fn last(&self) -> Option<&[f32; D]> {
        self.last.as_ref().map(|(a, _)| a)
    }

    /// The last tick's action and the mean it was drawn around (a trainer's log-probability
    /// needs both; `None` before the first tick).
    pub fn last_with_mean(&self) -> Option<&([f32; D], [f32; D])> {
        self.last.as_ref()
    }
}
