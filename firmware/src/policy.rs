//! The victim policy: observation normalisation, the 34 -> 128 -> 128 -> 12 network and
//! action scaling, as one unit (raisimGymTorch's `rsg_anymal` actor and normaliser).

use crate::action::{Action, JointTargets};
use crate::mlp::{Mlp, Trace};
use crate::obs::{NormObs, Observation, NUM_JOINTS, OBS_DIM};
use crate::pod::F32Pod;

/// Added to the variance before the square root, as raisimGymTorch.
pub const NORM_EPSILON: f32 = 1e-8;

/// The victim network: 34 -> 128 -> 128 -> 12.
pub type VictimNet = Mlp<OBS_DIM, 128, NUM_JOINTS, 1>;
/// Hidden-layer outputs of one victim forward pass.
pub type VictimTrace = Trace<128, 1>;

/// A network with its input normalisation and output affine map: what a weights image holds.
///
/// `input = (o - obs_mean) / sqrt(obs_var + 1e-8)`, `result = out_offset + out_scale * y`;
/// a stochastic network samples `y + out_std * N(0, 1)`.
#[repr(C)]
#[derive(Clone, Debug, PartialEq)]
pub struct NetBody<const I: usize, const H: usize, const O: usize, const M: usize> {
    /// Running mean of the raw input, frozen at export.
    pub obs_mean: [f32; I],
    /// Running variance of the raw input, frozen at export (must be >= 0).
    pub obs_var: [f32; I],
    /// Added to the scaled output (the victim's nominal joint pose, rad).
    pub out_offset: [f32; O],
    /// Multiplies the output (the victim's action scale, rad per unit).
    pub out_scale: [f32; O],
    /// Standard deviation of the Gaussian around the output, in network output units (the
    /// victim's trained action std; 0 for a deterministic network).
    pub out_std: [f32; O],
    /// The network.
    pub net: Mlp<I, H, O, M>,
}

// SAFETY: repr(C) of f32 arrays and an `Mlp` (itself f32-only); size checked in `as_flat`.
#[allow(unsafe_code)]
unsafe impl<const I: usize, const H: usize, const O: usize, const M: usize> F32Pod for NetBody<I, H, O, M> {
    const LEN: usize = 2 * I + 3 * O + <Mlp<I, H, O, M> as F32Pod>::LEN;
}

/// What a victim weights image holds.
pub type VictimBody = NetBody<OBS_DIM, 128, NUM_JOINTS, 1>;

/// [`VictimNet`] as a run-time [`Shape`](crate::shaped::Shape): 34 -> 128 -> 128 -> 12,
/// LeakyReLU (0.01) on the hidden layers; over `VictimNet::as_flat` it computes the same bits.
pub fn victim_shape() -> crate::shaped::Shape {
    use crate::shaped::{Activation, Layer, Shape};
    let leaky = Activation::LeakyRelu(crate::mlp::LEAKY_SLOPE);
    let layer = |inputs: usize, outputs: usize, activation| Layer {
        inputs: inputs as u16,
        outputs: outputs as u16,
        activation,
    };
    let layers =
        [layer(OBS_DIM, 128, leaky), layer(128, 128, leaky), layer(128, NUM_JOINTS, Activation::Identity)];
    // The widths are within the bounds and chain, so this never fails; an empty shape
    // (rejected by every network) would be the fallback.
    Shape::new(&layers).unwrap_or(crate::shaped::Shape::EMPTY)
}

/// Why a network body cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyError {
    /// A value (index into the flat body) is NaN or infinite.
    NonFinite(usize),
    /// A normaliser variance (index into the input) is negative.
    NegativeVariance(usize),
    /// An output standard deviation (index into the output) is negative.
    NegativeStd(usize),
}

impl<const I: usize, const H: usize, const O: usize, const M: usize> NetBody<I, H, O, M> {
    /// Checks that every value is finite and every variance non-negative.
    pub fn validate(&self) -> Result<(), BodyError> {
        if let Some(i) = self.as_flat().iter().position(|v| !v.is_finite()) {
            return Err(BodyError::NonFinite(i));
        }
        if let Some(i) = self.obs_var.iter().position(|v| *v < 0.0) {
            return Err(BodyError::NegativeVariance(i));
        }
        if let Some(i) = self.out_std.iter().position(|v| *v < 0.0) {
            return Err(BodyError::NegativeStd(i));
        }
        Ok(())
    }

    /// The normaliser's divisors `sqrt(var + 1e-8)`.
    pub fn input_std(&self) -> [f32; I] {
        let mut std = [0.0f32; I];
        for (s, v) in std.iter_mut().zip(&self.obs_var) {
            *s = libm::sqrtf(*v + NORM_EPSILON);
        }
        std
    }
}

/// What the controller and the attacks need of a policy, whatever its network: the
/// shipped victims' fixed one ([`Policy`]) or an imported one
/// ([`crate::imported::ImportedControl`]). Attacks work in the policy's normalised
/// observation space (the 34 sensed values; [`ControlPolicy::normalise`]).
pub trait ControlPolicy {
    /// What a forward pass keeps for the gradient that follows it.
    type Trace: Default;

    /// The sensed observation in normalised units.
    fn normalise(&self, obs: &Observation) -> NormObs;

    /// The deterministic (mean) action at a normalised observation; keeps the trace for a
    /// following [`ControlPolicy::input_gradient`].
    fn act(&self, s: &NormObs, trace: &mut Self::Trace) -> Action;

    /// `(d mu / d s)^T da` at the point `trace` was recorded at (normalised units).
    fn input_gradient(&self, trace: &mut Self::Trace, da: &Action) -> [f32; OBS_DIM];

    /// Joint targets of an action (rad).
    fn targets(&self, a: &Action) -> JointTargets;

    /// Raw units per normalised unit of each observation dimension.
    fn obs_std(&self) -> &[f32; OBS_DIM];

    /// The raw observation a normalised one stands for (the inverse of
    /// [`ControlPolicy::normalise`], up to rounding). By default `s_i * obs_std_i`, right for
    /// a normaliser that only divides (imported policies); the shipped victims add their
    /// mean.
    fn denormalise(&self, s: &NormObs) -> Observation {
        let mut v = [0.0f32; OBS_DIM];
        for ((o, x), d) in v.iter_mut().zip(&s.0).zip(self.obs_std()) {
            *o = *x * *d;
        }
        Observation::from_array(&v)
    }

    /// The action's Gaussian std (network output units).
    fn out_std(&self) -> &[f32; NUM_JOINTS];

    /// The targets of a zero action (rad): where the controller starts and resets to.
    fn nominal(&self) -> JointTargets;

    /// The action the robot got this tick (an input of policies that read their last
    /// action); the shipped victims ignore it.
    fn record_action(&mut self, _action: &Action) {}

    /// A new episode (forgets the last action).
    fn reset(&mut self) {}
}

impl ControlPolicy for Policy<'_> {
    type Trace = VictimTrace;

    fn normalise(&self, obs: &Observation) -> NormObs {
        Policy::normalise(self, obs)
    }
    fn act(&self, s: &NormObs, trace: &mut VictimTrace) -> Action {
        Policy::act(self, s, trace)
    }
    fn input_gradient(&self, trace: &mut VictimTrace, da: &Action) -> [f32; OBS_DIM] {
        Policy::input_gradient(self, trace, da)
    }
    fn targets(&self, a: &Action) -> JointTargets {
        Policy::targets(self, a)
    }
    fn obs_std(&self) -> &[f32; OBS_DIM] {
        Policy::obs_std(self)
    }
    fn denormalise(&self, s: &NormObs) -> Observation {
        let mut v = [0.0f32; OBS_DIM];
        for (((o, x), d), m) in v.iter_mut().zip(&s.0).zip(&self.obs_std).zip(&self.body.obs_mean) {
            *o = *x * *d + *m;
        }
        Observation::from_array(&v)
    }
    fn out_std(&self) -> &[f32; NUM_JOINTS] {
        &self.body.out_std
    }
    fn nominal(&self) -> JointTargets {
        JointTargets(self.body.out_offset)
    }
}

/// The deployed victim: borrows its weights (in flash on the MCU) and keeps only the 34
/// normaliser divisors in RAM.
#[derive(Clone, Debug)]
pub struct Policy<'w> {
    body: &'w VictimBody,
    obs_std: [f32; OBS_DIM],
}

impl<'w> Policy<'w> {
    /// Wraps a validated body; fails on non-finite values or negative variances.
    pub fn new(body: &'w VictimBody) -> Result<Self, BodyError> {
        body.validate()?;
        Ok(Self { body, obs_std: body.input_std() })
    }

    /// The weights and statistics.
    pub fn body(&self) -> &'w VictimBody {
        self.body
    }

    /// The normaliser divisors `sqrt(var + 1e-8)` (raw units per normalised unit).
    pub fn obs_std(&self) -> &[f32; OBS_DIM] {
        &self.obs_std
    }

    /// `(o - mean) / sqrt(var + 1e-8)`.
    pub fn normalise(&self, obs: &Observation) -> NormObs {
        let mut s = [0.0f32; OBS_DIM];
        for (((si, o), m), d) in s.iter_mut().zip(obs.as_array()).zip(&self.body.obs_mean).zip(&self.obs_std)
        {
            *si = (*o - *m) / *d;
        }
        NormObs(s)
    }

    /// The deterministic (mean) action at a normalised observation; keeps the trace for a
    /// following gradient.
    pub fn act(&self, s: &NormObs, trace: &mut VictimTrace) -> Action {
        let mut a = [0.0f32; NUM_JOINTS];
        self.body.net.forward(&s.0, trace, &mut a);
        Action(a)
    }

    /// `target = nominal_pose + scale * action` (rad).
    pub fn targets(&self, a: &Action) -> JointTargets {
        let mut t = [0.0f32; NUM_JOINTS];
        for (((ti, ai), off), sc) in
            t.iter_mut().zip(&a.0).zip(&self.body.out_offset).zip(&self.body.out_scale)
        {
            *ti = *off + *sc * *ai;
        }
        JointTargets(t)
    }

    /// Vector-Jacobian product with respect to the *normalised* observation: for an action
    /// cotangent `da`, returns `(d mu / d s)^T da` at the point `trace` was recorded at.
    pub fn input_gradient(&self, trace: &VictimTrace, da: &Action) -> [f32; OBS_DIM] {
        let mut g = [0.0f32; OBS_DIM];
        self.body.net.input_gradient(trace, &da.0, &mut g);
        g
    }
}
