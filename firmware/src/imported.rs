//! An imported policy: a network of run-time shape ([`crate::shaped`]) read from a shaped
//! image ([`crate::shaped_image`]), with its observation layout ([`crate::layout`]), input
//! normaliser and action map. What [`crate::policy::Policy`] is for the shipped victims.
//!
//! One control step: `x = layout(obs, nominal, last action)`, `s = (x - mean) / sqrt(var +
//! 1e-8)`, `a = net(s)`, `target = offset + scale * a`. Gradients are taken with respect
//! to the *sensed observation* (raw sensor units): an attacker on the sensors cannot touch
//! the policy's last action or its command.
//!
//! ```
//! use firmware::action::Action;
//! use firmware::imported::ImportedPolicy;
//! use firmware::layout::Layout;
//! use firmware::obs::Observation;
//! use firmware::shaped::{Activation, Layer, Shape, Workspace};
//! use firmware::shaped_image::ShapedParts;
//!
//! let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
//! let shape = Shape::new(&[l(34, 8, Activation::Elu(1.0)), l(8, 12, Activation::Identity)]).unwrap();
//! let params = vec![0.01f32; shape.param_len()];
//! let (ones, zeros) = (vec![1.0f32; 34], vec![0.0f32; 34]);
//! let parts = ShapedParts {
//!     shape,
//!     layout: Layout::victim(),
//!     obs_mean: &zeros,
//!     obs_var: &ones,
//!     out_offset: &zeros[..12],
//!     out_scale: &ones[..12],
//!     out_std: &ones[..12],
//!     params: &params,
//! };
//! let policy = ImportedPolicy::new(&parts).unwrap();
//! let mut work = Workspace::new();
//! let a = policy.act(&Observation::default(), &Action::default(), &mut work).unwrap();
//! assert!(a.0.iter().all(|v| v.is_finite()));
//! ```

use crate::action::{Action, JointTargets};
use crate::obs::{NormObs, Observation, NUM_JOINTS, OBS_DIM};
use crate::policy::{ControlPolicy, NORM_EPSILON};
use crate::shaped::{ShapeError, ShapedMlp, Workspace, MAX_WIDTH};
use crate::shaped_image::ShapedParts;

/// Why a shaped policy cannot drive the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImportError {
    /// The network or its parameters are invalid.
    Shape(ShapeError),
    /// The network has this many outputs; the robot has [`NUM_JOINTS`] joints.
    Outputs(usize),
    /// The layout builds this many values; the network takes another number.
    LayoutWidth(usize),
    /// A normaliser, offset, scale or std part has the wrong length, a NaN, a negative
    /// variance or a negative std.
    Statistics,
}

impl core::fmt::Display for ImportError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Shape(e) => write!(f, "network: {e:?}"),
            Self::Outputs(n) => write!(f, "the network has {n} outputs, the robot {NUM_JOINTS} joints"),
            Self::LayoutWidth(n) => write!(f, "the layout builds {n} values, not the network's input width"),
            Self::Statistics => f.write_str("normaliser or action statistics of the wrong length or value"),
        }
    }
}

impl core::error::Error for ImportError {}

/// Marks an input that reads no sensor (a last action or a command).
const NO_SENSOR: u8 = u8::MAX;

/// A deployed imported policy: borrows its image (in flash on the MCU) and keeps the
/// normaliser divisors and the input-to-sensor map in RAM (about 4.6 KiB).
#[derive(Clone, Debug)]
pub struct ImportedPolicy<'w> {
    parts: ShapedParts<'w>,
    net: ShapedMlp<'w>,
    /// `sqrt(var + 1e-8)` per network input.
    in_std: [f32; MAX_WIDTH],
    /// The observation dimension each input reads ([`NO_SENSOR`] for none).
    sensor: [u8; MAX_WIDTH],
    /// `d s_k / d obs_j` for that input: the source's scale over `in_std`.
    d_input: [f32; MAX_WIDTH],
    /// The output offset as an array (the nominal pose relative joint angles read).
    nominal: [f32; NUM_JOINTS],
}

impl<'w> ImportedPolicy<'w> {
    /// Checks `parts` (a parsed image's, or built by hand): 12 outputs, a layout as wide as
    /// the network's input, statistics of the right lengths, finite, variances and stds
    /// non-negative.
    pub fn new(parts: &ShapedParts<'w>) -> Result<Self, ImportError> {
        let net = ShapedMlp::new(parts.shape, parts.params).map_err(ImportError::Shape)?;
        let (n_in, n_out) = (parts.shape.inputs(), parts.shape.outputs());
        if n_out != NUM_JOINTS {
            return Err(ImportError::Outputs(n_out));
        }
        if parts.layout.width() != n_in {
            return Err(ImportError::LayoutWidth(parts.layout.width()));
        }
        let lengths = [parts.obs_mean.len(), parts.obs_var.len()] == [n_in; 2]
            && [parts.out_offset, parts.out_scale, parts.out_std].iter().all(|v| v.len() == n_out);
        let all = [parts.obs_mean, parts.obs_var, parts.out_offset, parts.out_scale, parts.out_std];
        let finite = all.iter().all(|v| v.iter().all(|x| x.is_finite()));
        let signs = parts.obs_var.iter().chain(parts.out_std).all(|v| *v >= 0.0);
        if !(lengths && finite && signs) {
            return Err(ImportError::Statistics);
        }
        let mut policy = Self {
            parts: *parts,
            net,
            in_std: [1.0; MAX_WIDTH],
            sensor: [NO_SENSOR; MAX_WIDTH],
            d_input: [0.0; MAX_WIDTH],
            nominal: [0.0; NUM_JOINTS],
        };
        // Element by element (lengths checked above), so that no length check can panic.
        for (n, v) in policy.nominal.iter_mut().zip(parts.out_offset) {
            *n = *v;
        }
        let per_input = policy.in_std.iter_mut().zip(policy.sensor.iter_mut()).zip(policy.d_input.iter_mut());
        for (k, (((in_std, sensor), d_input), var)) in per_input.zip(parts.obs_var).enumerate() {
            let std = libm::sqrtf(*var + NORM_EPSILON);
            *in_std = std;
            if let Some((j, scale)) = parts.layout.sensor_of(k) {
                *sensor = j as u8;
                *d_input = scale / std;
            }
        }
        Ok(policy)
    }

    /// The image's parts.
    pub fn parts(&self) -> &ShapedParts<'w> {
        &self.parts
    }

    /// The network, over the image's parameters.
    pub fn network(&self) -> &ShapedMlp<'w> {
        &self.net
    }

    /// The nominal pose (rad): the output offset, which relative joint angles are taken from.
    pub fn nominal(&self) -> [f32; NUM_JOINTS] {
        self.nominal
    }

    /// The normalised network input for `obs` after `last`, into `s` (the input width).
    pub fn input(&self, obs: &Observation, last: &Action, s: &mut [f32]) -> Result<(), ShapeError> {
        self.parts.layout.build(obs, &self.nominal, last, s).map_err(|_| ShapeError::BufferLen)?;
        self.normalise(s);
        Ok(())
    }

    /// `(x - mean) / sqrt(var + 1e-8)` in place.
    fn normalise(&self, s: &mut [f32]) {
        for ((si, m), d) in s.iter_mut().zip(self.parts.obs_mean).zip(&self.in_std) {
            *si = (*si - *m) / *d;
        }
    }

    /// The deterministic (mean) action at the layout's values `x` as the training framework
    /// feeds them to the network (the input width, layout order, before the normaliser);
    /// `work` keeps the pass for a following [`ImportedPolicy::layout_gradient`].
    pub fn act_layout(&self, x: &[f32], work: &mut Workspace) -> Result<Action, ShapeError> {
        let n = self.parts.shape.inputs();
        if x.len() != n {
            return Err(ShapeError::BufferLen);
        }
        let mut s = [0.0f32; MAX_WIDTH];
        let s = &mut s[..n];
        s.copy_from_slice(x);
        self.normalise(s);
        let mut a = Action::default();
        self.net.forward(s, work, &mut a.0)?;
        Ok(a)
    }

    /// Vector-Jacobian product with respect to the layout's values (what
    /// [`ImportedPolicy::act_layout`] takes): `dx = (d mu / d x)^T da` at the point of the
    /// last pass, into `dx` (the input width).
    pub fn layout_gradient(
        &self,
        work: &mut Workspace,
        da: &Action,
        dx: &mut [f32],
    ) -> Result<(), ShapeError> {
        self.net.input_gradient(work, &da.0, dx)?;
        for (g, d) in dx.iter_mut().zip(&self.in_std) {
            *g /= *d;
        }
        Ok(())
    }

    /// The deterministic (mean) action at `obs` after the action `last`; `work` keeps the
    /// pass for a following [`ImportedPolicy::obs_gradient`].
    pub fn act(&self, obs: &Observation, last: &Action, work: &mut Workspace) -> Result<Action, ShapeError> {
        let mut s = [0.0f32; MAX_WIDTH];
        let s = s.get_mut(..self.parts.shape.inputs()).ok_or(ShapeError::BufferLen)?;
        self.input(obs, last, s)?;
        let mut a = Action::default();
        self.net.forward(s, work, &mut a.0)?;
        Ok(a)
    }

    /// `target = offset + scale * action` (rad).
    pub fn targets(&self, a: &Action) -> JointTargets {
        let mut t = [0.0f32; NUM_JOINTS];
        for (((ti, ai), off), sc) in
            t.iter_mut().zip(&a.0).zip(self.parts.out_offset).zip(self.parts.out_scale)
        {
            *ti = *off + *sc * *ai;
        }
        JointTargets(t)
    }

    /// Vector-Jacobian product with respect to the sensed observation (raw units): for an
    /// action cotangent `da`, `(d mu / d obs)^T da` at the point of the last
    /// [`ImportedPolicy::act`]. Dimensions the layout does not read get 0.
    pub fn obs_gradient(&self, work: &mut Workspace, da: &Action) -> Result<[f32; OBS_DIM], ShapeError> {
        let n = self.parts.shape.inputs();
        let mut ds = [0.0f32; MAX_WIDTH];
        self.net.input_gradient(work, &da.0, ds.get_mut(..n).ok_or(ShapeError::BufferLen)?)?;
        let mut g = [0.0f32; OBS_DIM];
        for ((dsk, sensor), d) in ds.iter().zip(&self.sensor).zip(&self.d_input).take(n) {
            if let Some(gj) = g.get_mut(usize::from(*sensor)) {
                *gj += dsk * d;
            }
        }
        Ok(g)
    }

    /// Raw units per network-input unit of each observation dimension, from the first input
    /// that reads it (`sqrt(var + 1e-8) / |scale|`); 1 for dimensions no input reads. What a
    /// budget in normalised units means for this policy.
    pub fn obs_std(&self) -> [f32; OBS_DIM] {
        let mut std = [0.0f32; OBS_DIM];
        let n = self.parts.shape.inputs().min(MAX_WIDTH);
        let inputs = self.sensor.iter().zip(&self.d_input).take(n);
        // Last input first, so that the first input that reads a dimension sets it.
        for (sensor, d) in inputs.rev() {
            if let Some(sj) = std.get_mut(usize::from(*sensor)) {
                *sj = libm::fabsf(1.0 / *d);
            }
        }
        std.iter_mut().filter(|v| !(v.is_finite() && **v > 0.0)).for_each(|v| *v = 1.0);
        std
    }
}

/// An imported policy as the controller runs it ([`ControlPolicy`]): it keeps the last
/// action its layout may read, and works in normalised sensor units `s = obs / obs_std`
/// ([`ImportedPolicy::obs_std`]: what the network sees of each sensed value), so every
/// attack, STAR mask and budget of the shipped victims applies to it unchanged.
#[derive(Clone, Debug)]
pub struct ImportedControl<'w> {
    policy: ImportedPolicy<'w>,
    obs_std: [f32; OBS_DIM],
    last: Action,
}

impl<'w> ImportedControl<'w> {
    /// Wraps a checked imported policy; the last action starts at zero.
    pub fn new(policy: ImportedPolicy<'w>) -> Self {
        let obs_std = policy.obs_std();
        Self { policy, obs_std, last: Action::default() }
    }

    /// The imported policy.
    pub fn policy(&self) -> &ImportedPolicy<'w> {
        &self.policy
    }

    /// The last action the policy recorded (an input of layouts that read it; zero after
    /// [`ControlPolicy::reset`]).
    pub fn last_action(&self) -> &Action {
        &self.last
    }

    /// The sensed observation (raw units) of normalised sensor values `s`: `s * obs_std`,
    /// what [`ControlPolicy::act`] feeds the policy.
    pub fn observation(&self, s: &NormObs) -> Observation {
        let mut raw = [0.0f32; OBS_DIM];
        for ((r, v), d) in raw.iter_mut().zip(&s.0).zip(&self.obs_std) {
            *r = *v * *d;
        }
        Observation::from_array(&raw)
    }
}

impl ControlPolicy for ImportedControl<'_> {
    type Trace = Workspace;

    fn normalise(&self, obs: &Observation) -> NormObs {
        let mut s = [0.0f32; OBS_DIM];
        for ((si, o), d) in s.iter_mut().zip(obs.as_array()).zip(&self.obs_std) {
            *si = *o / *d;
        }
        NormObs(s)
    }

    /// A non-finite action on a buffer error (never with the policy's own buffers): the
    /// controller's NaN check then enters safe mode.
    fn act(&self, s: &NormObs, work: &mut Workspace) -> Action {
        self.policy.act(&self.observation(s), &self.last, work).unwrap_or(Action([f32::NAN; NUM_JOINTS]))
    }

    fn input_gradient(&self, work: &mut Workspace, da: &Action) -> [f32; OBS_DIM] {
        let mut g = self.policy.obs_gradient(work, da).unwrap_or([0.0; OBS_DIM]);
        for (gj, d) in g.iter_mut().zip(&self.obs_std) {
            *gj *= *d;
        }
        g
    }

    fn targets(&self, a: &Action) -> JointTargets {
        self.policy.targets(a)
    }

    fn obs_std(&self) -> &[f32; OBS_DIM] {
        &self.obs_std
    }

    fn out_std(&self) -> &[f32; NUM_JOINTS] {
        // The policy checked that out_std has NUM_JOINTS values.
        <&[f32; NUM_JOINTS]>::try_from(self.policy.parts.out_std).unwrap_or(&[0.0; NUM_JOINTS])
    }

    fn nominal(&self) -> JointTargets {
        JointTargets(self.policy.nominal())
    }

    fn record_action(&mut self, action: &Action) {
        self.last = *action;
    }

    fn reset(&mut self) {
        self.last = Action::default();
    }
}
