//! Perceptrons whose shape is read at run time (imported policies: legged_gym, rsl_rl,
//! Stable-Baselines3 actors), within fixed bounds and without allocation.
//!
//! A [`Shape`] is up to [`MAX_LAYERS`] dense layers of width up to [`MAX_WIDTH`], each with
//! its own [`Activation`]. [`ShapedMlp`] borrows the flat parameters (from a weights image,
//! in flash on the MCU): per layer, the weights row-major (`w[out][in]`), then the biases.
//! [`Workspace`] holds every layer's output for the backward pass; its size is fixed by the
//! bounds (16 KiB: six layer outputs and two gradient rows of 512 values), so it lives in a static on the MCU and costs no heap anywhere.
//!
//! The arithmetic is [`crate::mlp`]'s, in the same order (each row summed in index order,
//! then the bias; the input gradient adds rows in row order), so a LeakyReLU network of the
//! fixed shapes gives the same bits either way (tested).
//!
//! ```
//! use firmware::shaped::{Activation, Layer, Shape, ShapedMlp, Workspace};
//!
//! // 3 -> 4 (tanh) -> 2 (linear); parameters: 3*4 + 4, then 4*2 + 2.
//! let shape = Shape::new(&[
//!     Layer { inputs: 3, outputs: 4, activation: Activation::Tanh },
//!     Layer { inputs: 4, outputs: 2, activation: Activation::Identity },
//! ])
//! .unwrap();
//! let params = [0.1f32; 26];
//! let net = ShapedMlp::new(shape, &params).unwrap();
//! let mut work = Workspace::new();
//! let mut y = [0.0f32; 2];
//! net.forward(&[1.0, 2.0, 3.0], &mut work, &mut y).unwrap();
//! assert!(y.iter().all(|v| v.is_finite()));
//! ```

use crate::kernel;

/// Most layers of a network.
pub const MAX_LAYERS: usize = 6;
/// Widest layer input or output (legged_gym's 512-unit first layer).
pub const MAX_WIDTH: usize = 512;

/// The nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// None (an output layer).
    Identity,
    /// `max(x, 0)`.
    Relu,
    /// `x` for `x > 0`, else `slope * x`, with `slope >= 0`.
    LeakyRelu(f32),
    /// `x` for `x > 0`, else `alpha * (exp(x) - 1)`, with `alpha > 0`.
    Elu(f32),
    /// `tanh(x)`.
    Tanh,
}

impl Activation {
    /// The activation of a pre-activation value (the forward pass's own evaluation; the
    /// certified bounds of [`crate::certify`] evaluate it through this too).
    #[inline(always)]
    pub(crate) fn apply(self, v: f32) -> f32 {
        match self {
            Activation::Identity => v,
            Activation::Relu => {
                if v > 0.0 {
                    v
                } else {
                    0.0
                }
            }
            Activation::LeakyRelu(slope) => {
                if v > 0.0 {
                    v
                } else {
                    slope * v
                }
            }
            Activation::Elu(alpha) => {
                if v > 0.0 {
                    v
                } else {
                    alpha * libm::expm1f(v)
                }
            }
            Activation::Tanh => libm::tanhf(v),
        }
    }

    /// The derivative, read off the activation's *output* `y` (each of these is monotone, so
    /// the output determines it): ELU `y + alpha` below 0, tanh `1 - y^2`.
    #[inline(always)]
    fn derivative_at_output(self, y: f32) -> f32 {
        match self {
            Activation::Identity => 1.0,
            Activation::Relu => {
                if y > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::LeakyRelu(slope) => {
                if y > 0.0 {
                    1.0
                } else {
                    slope
                }
            }
            Activation::Elu(alpha) => {
                if y > 0.0 {
                    1.0
                } else {
                    y + alpha
                }
            }
            Activation::Tanh => 1.0 - y * y,
        }
    }

    fn is_valid(self) -> bool {
        match self {
            Activation::LeakyRelu(slope) => slope.is_finite() && slope >= 0.0,
            Activation::Elu(alpha) => alpha.is_finite() && alpha > 0.0,
            _ => true,
        }
    }
}

/// One dense layer of a [`Shape`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// Input width, in `1..=MAX_WIDTH`.
    pub inputs: u16,
    /// Output width, in `1..=MAX_WIDTH`.
    pub outputs: u16,
    /// The nonlinearity after it.
    pub activation: Activation,
}

impl Layer {
    const NONE: Layer = Layer { inputs: 0, outputs: 0, activation: Activation::Identity };

    /// Weights and biases of the layer.
    pub fn param_len(&self) -> usize {
        usize::from(self.inputs) * usize::from(self.outputs) + usize::from(self.outputs)
    }
}

/// Why a shape, its parameters or a call's buffers are unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeError {
    /// No layers, or more than [`MAX_LAYERS`].
    LayerCount(usize),
    /// Layer `k` has a width of 0 or above [`MAX_WIDTH`].
    Width(usize),
    /// Layer `k`'s input width is not layer `k - 1`'s output width.
    Chain(usize),
    /// Layer `k`'s activation has a slope or alpha out of range.
    Activation(usize),
    /// The parameter slice has this length; the shape needs [`Shape::param_len`].
    ParamLen(usize),
    /// Parameter `i` is NaN or infinite.
    NonFinite(usize),
    /// An input, output or gradient buffer has a length other than the shape's.
    BufferLen,
}

/// A validated network shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    layers: [Layer; MAX_LAYERS],
    count: usize,
}

impl Shape {
    /// No layers: [`ShapedMlp::new`] accepts it only with no parameters, and every call
    /// with a non-empty buffer is a [`ShapeError::BufferLen`].
    pub const EMPTY: Shape = Shape { layers: [Layer::NONE; MAX_LAYERS], count: 0 };

    /// Checks `layers`: 1 to [`MAX_LAYERS`] of them, widths in `1..=MAX_WIDTH`, each input
    /// width the previous output width, slopes `>= 0` and alphas `> 0` (finite).
    pub fn new(layers: &[Layer]) -> Result<Self, ShapeError> {
        if layers.is_empty() || layers.len() > MAX_LAYERS {
            return Err(ShapeError::LayerCount(layers.len()));
        }
        let mut shape = Shape { layers: [Layer::NONE; MAX_LAYERS], count: layers.len() };
        for (k, l) in layers.iter().enumerate() {
            let ok = |w: u16| (1..=MAX_WIDTH).contains(&usize::from(w));
            if !ok(l.inputs) || !ok(l.outputs) {
                return Err(ShapeError::Width(k));
            }
            if k > 0 && layers[k - 1].outputs != l.inputs {
                return Err(ShapeError::Chain(k));
            }
            if !l.activation.is_valid() {
                return Err(ShapeError::Activation(k));
            }
            shape.layers[k] = *l;
        }
        Ok(shape)
    }

    /// The layers, input first.
    pub fn layers(&self) -> &[Layer] {
        &self.layers[..self.count.min(MAX_LAYERS)]
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers().first().map_or(0, |l| usize::from(l.inputs))
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers().last().map_or(0, |l| usize::from(l.outputs))
    }

    /// Number of parameters (weights and biases of every layer).
    pub fn param_len(&self) -> usize {
        self.layers().iter().map(Layer::param_len).sum()
    }

    /// Multiply-accumulates of one forward pass.
    pub fn macs(&self) -> usize {
        self.layers().iter().map(|l| usize::from(l.inputs) * usize::from(l.outputs)).sum()
    }
}

/// Every layer's output of one forward pass, kept for the backward pass, and the scratch the
/// backward pass needs: fixed size, whatever the shape.
#[derive(Clone, Debug)]
pub struct Workspace {
    outputs: [[f32; MAX_WIDTH]; MAX_LAYERS],
    grad: [[f32; MAX_WIDTH]; 2],
}

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

impl Workspace {
    /// A zeroed workspace.
    pub const fn new() -> Self {
        Self { outputs: [[0.0; MAX_WIDTH]; MAX_LAYERS], grad: [[0.0; MAX_WIDTH]; 2] }
    }
}

/// A network of a [`Shape`] over borrowed parameters.
#[derive(Clone, Copy, Debug)]
pub struct ShapedMlp<'p> {
    shape: Shape,
    params: &'p [f32],
}

/// Layer `k`'s weights (row-major) and biases within the flat parameters.
#[inline(always)]
fn split_layer<'a>(params: &'a [f32], l: &Layer) -> (&'a [f32], &'a [f32], usize) {
    let (n_in, n_out) = (usize::from(l.inputs), usize::from(l.outputs));
    let (w, rest) = params.split_at_checked(n_in * n_out).unwrap_or((&[], &[]));
    let b = rest.get(..n_out).unwrap_or(&[]);
    (w, b, l.param_len())
}

impl<'p> ShapedMlp<'p> {
    /// A network of `shape` over `params` (every layer's `w` row-major, then `b`), checked:
    /// the length must be [`Shape::param_len`] and every value finite.
    pub fn new(shape: Shape, params: &'p [f32]) -> Result<Self, ShapeError> {
        if params.len() != shape.param_len() {
            return Err(ShapeError::ParamLen(params.len()));
        }
        if let Some(i) = params.iter().position(|v| !v.is_finite()) {
            return Err(ShapeError::NonFinite(i));
        }
        Ok(Self { shape, params })
    }

    /// The shape.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The flat parameters (every layer's `w` row-major, then `b`), as checked by
    /// [`ShapedMlp::new`].
    pub fn params(&self) -> &'p [f32] {
        self.params
    }

    /// Forward pass: `y` gets the output, `work` every layer's output. `x` and `y` must have
    /// the shape's input and output widths.
    pub fn forward(&self, x: &[f32], work: &mut Workspace, y: &mut [f32]) -> Result<(), ShapeError> {
        if x.len() != self.shape.inputs() || y.len() != self.shape.outputs() {
            return Err(ShapeError::BufferLen);
        }
        let mut params = self.params;
        for (k, l) in self.shape.layers().iter().enumerate() {
            let (w, b, len) = split_layer(params, l);
            params = params.get(len..).unwrap_or(&[]);
            let (done, rest) = work.outputs.split_at_mut(k.min(MAX_LAYERS));
            // `get` (every width is at most MAX_WIDTH, a checked shape's): no reachable panic.
            let input: &[f32] = match done.last() {
                Some(prev) => prev.get(..usize::from(l.inputs)).ok_or(ShapeError::BufferLen)?,
                None => x,
            };
            let out = rest
                .first_mut()
                .and_then(|r| r.get_mut(..usize::from(l.outputs)))
                .ok_or(ShapeError::BufferLen)?;
            // LeakyReLU and the identity run inside the kernel; the others after it.
            match l.activation {
                Activation::Identity => kernel::dense(w, b, input, out, 1.0),
                Activation::LeakyRelu(slope) => kernel::dense(w, b, input, out, slope),
                act => {
                    kernel::dense(w, b, input, out, 1.0);
                    out.iter_mut().for_each(|v| *v = act.apply(*v));
                }
            }
        }
        if let Some(last) = self.shape.count.checked_sub(1).and_then(|k| work.outputs.get(k)) {
            for (yi, v) in y.iter_mut().zip(last.iter()) {
                *yi = *v;
            }
        }
        Ok(())
    }

    /// Input gradient (vector-Jacobian product) at the point of the last [`forward`]
    /// (`work` as it left it): `dx = (dy/dx)^T dy`.
    ///
    /// [`forward`]: ShapedMlp::forward
    pub fn input_gradient(&self, work: &mut Workspace, dy: &[f32], dx: &mut [f32]) -> Result<(), ShapeError> {
        self.backward(work, dy, None, dx)
    }

    /// Adds the parameter gradient of `dy . y(x)` at the point of the last forward pass
    /// (input `x`) to `grad` (the parameters' layout), and writes the input gradient to `dx`.
    pub fn accumulate_grad(
        &self,
        x: &[f32],
        work: &mut Workspace,
        dy: &[f32],
        grad: &mut [f32],
        dx: &mut [f32],
    ) -> Result<(), ShapeError> {
        if grad.len() != self.params.len() || x.len() != self.shape.inputs() {
            return Err(ShapeError::BufferLen);
        }
        self.backward(work, dy, Some((grad, x)), dx)
    }

    fn backward(
        &self,
        work: &mut Workspace,
        dy: &[f32],
        mut grad: Option<(&mut [f32], &[f32])>,
        dx: &mut [f32],
    ) -> Result<(), ShapeError> {
        if dy.len() != self.shape.outputs() || dx.len() != self.shape.inputs() {
            return Err(ShapeError::BufferLen);
        }
        let layers = self.shape.layers();
        let [d, below] = &mut work.grad;
        let (mut d, mut below) = (d, below);
        // `get` throughout (a checked shape's widths are at most MAX_WIDTH and its
        // parameters exactly `params`): no reachable panic (the board's no-panic proof).
        let bad = ShapeError::BufferLen;
        for (di, v) in d.iter_mut().zip(dy) {
            *di = *v;
        }
        let mut end = self.params.len();
        for (k, l) in layers.iter().enumerate().rev() {
            let (n_in, n_out) = (usize::from(l.inputs), usize::from(l.outputs));
            let start = end.checked_sub(l.param_len()).ok_or(bad)?;
            let (w, _, _) = split_layer(self.params.get(start..end).ok_or(bad)?, l);
            // Through the activation, from the layer's output.
            let y = work.outputs.get(k).and_then(|o| o.get(..n_out)).ok_or(bad)?;
            for (di, yi) in d.iter_mut().zip(y) {
                *di *= l.activation.derivative_at_output(*yi);
            }
            let input: &[f32] = match k.checked_sub(1) {
                None => match &grad {
                    Some((_, x)) => x,
                    None => &[],
                },
                Some(j) => work.outputs.get(j).and_then(|o| o.get(..n_in)).ok_or(bad)?,
            };
            let dd = d.get(..n_out).ok_or(bad)?;
            if let Some((g, _)) = grad.as_mut() {
                let g = g.get_mut(start..end).ok_or(bad)?;
                let (gw, gb) = g.split_at_mut((n_in * n_out).min(g.len()));
                for ((row, gbo), dd) in gw.chunks_exact_mut(n_in.max(1)).zip(gb.iter_mut()).zip(dd) {
                    *gbo += *dd;
                    for (gi, xi) in row.iter_mut().zip(input) {
                        *gi += dd * xi;
                    }
                }
            }
            kernel::dense_backward(w, dd, below.get_mut(..n_in).ok_or(bad)?);
            core::mem::swap(&mut d, &mut below);
            end = start;
        }
        for (xi, v) in dx.iter_mut().zip(d.iter()) {
            *xi = *v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::mlp::{Mlp, Trace};
    use crate::pod::F32Pod;
    use crate::rng::FirmwareRng;

    fn random(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = FirmwareRng::seed_from_u64(seed);
        (0..n).map(|_| 0.4 * rng.uniform_symmetric()).collect()
    }

    fn shape(widths: &[u16], acts: &[Activation]) -> Shape {
        let layers: Vec<Layer> = widths
            .windows(2)
            .zip(acts)
            .map(|(w, a)| Layer { inputs: w[0], outputs: w[1], activation: *a })
            .collect();
        Shape::new(&layers).unwrap_or_else(|e| panic!("{e:?}"))
    }

    /// The f64 forward pass of the same network, for finite differences.
    fn forward_f64(s: &Shape, p: &[f32], x: &[f64]) -> Vec<f64> {
        let mut h: Vec<f64> = x.to_vec();
        let mut off = 0;
        for l in s.layers() {
            let (ni, no) = (usize::from(l.inputs), usize::from(l.outputs));
            let mut out = Vec::with_capacity(no);
            for o in 0..no {
                let mut acc = f64::from(p[off + ni * no + o]);
                for i in 0..ni {
                    acc += f64::from(p[off + o * ni + i]) * h[i];
                }
                out.push(match l.activation {
                    Activation::Identity => acc,
                    Activation::Relu => acc.max(0.0),
                    Activation::LeakyRelu(sl) => {
                        if acc > 0.0 {
                            acc
                        } else {
                            f64::from(sl) * acc
                        }
                    }
                    Activation::Elu(a) => {
                        if acc > 0.0 {
                            acc
                        } else {
                            f64::from(a) * acc.exp_m1()
                        }
                    }
                    Activation::Tanh => acc.tanh(),
                });
            }
            off += l.param_len();
            h = out;
        }
        h
    }

    #[test]
    fn gradients_of_every_activation_match_finite_differences() {
        for act in [Activation::Elu(1.0), Activation::Tanh, Activation::Relu, Activation::LeakyRelu(0.2)] {
            let s = shape(&[6, 9, 7, 3], &[act, act, Activation::Identity]);
            let p = random(s.param_len(), 11);
            let net = ShapedMlp::new(s, &p).unwrap_or_else(|e| panic!("{e:?}"));
            let x = random(6, 12);
            let dy = [0.7f32, -1.1, 0.4];
            let mut work = Workspace::new();
            let mut y = [0.0f32; 3];
            net.forward(&x, &mut work, &mut y).unwrap_or_else(|e| panic!("{e:?}"));
            let mut dx = [0.0f32; 6];
            let mut grad = std::vec![0.0f32; p.len()];
            net.accumulate_grad(&x, &mut work, &dy, &mut grad, &mut dx).unwrap_or_else(|e| panic!("{e:?}"));
            let loss = |xs: &[f64], ps: &[f32]| -> f64 {
                forward_f64(&s, ps, xs).iter().zip(&dy).map(|(a, b)| a * f64::from(*b)).sum()
            };
            let x64: Vec<f64> = x.iter().map(|v| f64::from(*v)).collect();
            let h = 1e-6;
            for i in 0..6 {
                let (mut up, mut down) = (x64.clone(), x64.clone());
                up[i] += h;
                down[i] -= h;
                let fd = (loss(&up, &p) - loss(&down, &p)) / (2.0 * h);
                assert!((fd - f64::from(dx[i])).abs() < 2e-4, "{act:?} dx[{i}]: {fd} vs {}", dx[i]);
            }
            // Parameters, in f64 by nudging a copy (f32 steps are too coarse: use 1e-3).
            for j in (0..p.len()).step_by(7) {
                let (mut up, mut down) = (p.clone(), p.clone());
                up[j] += 1e-3;
                down[j] -= 1e-3;
                let fd = (loss(&x64, &up) - loss(&x64, &down)) / (f64::from(up[j]) - f64::from(down[j]));
                assert!((fd - f64::from(grad[j])).abs() < 2e-3, "{act:?} grad[{j}]: {fd} vs {}", grad[j]);
            }
        }
    }

    #[test]
    fn leaky_relu_network_of_the_fixed_shape_gives_the_same_bits() {
        type Fixed = Mlp<5, 8, 3, 2>;
        let flat = random(<Fixed as F32Pod>::LEN, 5);
        let mut storage = std::vec![0.0f32; <Fixed as F32Pod>::LEN];
        storage.copy_from_slice(&flat);
        let fixed = Fixed::from_flat_mut(&mut storage).unwrap_or_else(|| panic!("length"));
        let leaky = Activation::LeakyRelu(crate::mlp::LEAKY_SLOPE);
        let s = shape(&[5, 8, 8, 8, 3], &[leaky, leaky, leaky, Activation::Identity]);
        let net = ShapedMlp::new(s, &flat).unwrap_or_else(|e| panic!("{e:?}"));
        let x = random(5, 6);
        let xa: [f32; 5] = x.clone().try_into().unwrap_or_default();
        let (mut trace, mut work) = (Trace::default(), Workspace::new());
        let (mut y1, mut y2) = ([0.0f32; 3], [0.0f32; 3]);
        fixed.forward(&xa, &mut trace, &mut y1);
        net.forward(&x, &mut work, &mut y2).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(y1.map(f32::to_bits), y2.map(f32::to_bits));
        let dy = [0.3f32, -0.9, 1.7];
        let (mut dx1, mut dx2) = ([0.0f32; 5], [0.0f32; 5]);
        let mut g1_store = std::vec![0.0f32; flat.len()];
        let g1 = Fixed::from_flat_mut(&mut g1_store).unwrap_or_else(|| panic!("length"));
        fixed.accumulate_grad(&xa, &trace, &dy, g1, &mut dx1);
        let mut g2 = std::vec![0.0f32; flat.len()];
        net.accumulate_grad(&x, &mut work, &dy, &mut g2, &mut dx2).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(dx1.map(f32::to_bits), dx2.map(f32::to_bits));
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&g1_store), bits(&g2));
    }

    #[test]
    fn the_victim_shape_is_the_victim_network() {
        use crate::policy::{victim_shape, VictimNet};
        let s = victim_shape();
        assert_eq!((s.param_len(), s.macs()), (<VictimNet as F32Pod>::LEN, VictimNet::MACS));
        assert_eq!((s.inputs(), s.outputs(), s.layers().len()), (34, 12, 3));
    }

    #[test]
    fn bad_shapes_parameters_and_buffers_are_errors() {
        let l = |i, o| Layer { inputs: i, outputs: o, activation: Activation::Relu };
        assert_eq!(Shape::new(&[]), Err(ShapeError::LayerCount(0)));
        assert_eq!(Shape::new(&[l(4, 4); 7]), Err(ShapeError::LayerCount(7)));
        assert_eq!(Shape::new(&[l(4, 513)]), Err(ShapeError::Width(0)));
        assert_eq!(Shape::new(&[l(4, 5), l(6, 2)]), Err(ShapeError::Chain(1)));
        let bad = Layer { activation: Activation::Elu(-1.0), ..l(2, 2) };
        assert_eq!(Shape::new(&[l(3, 2), bad]), Err(ShapeError::Activation(1)));
        let s = Shape::new(&[l(3, 2)]).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(ShapedMlp::new(s, &[0.0; 7]).err(), Some(ShapeError::ParamLen(7)));
        let mut p = [0.0f32; 8];
        p[5] = f32::NAN;
        assert_eq!(ShapedMlp::new(s, &p).err(), Some(ShapeError::NonFinite(5)));
        let net = ShapedMlp::new(s, &[0.5; 8]).unwrap_or_else(|e| panic!("{e:?}"));
        let mut w = Workspace::new();
        assert_eq!(net.forward(&[1.0; 4], &mut w, &mut [0.0; 2]), Err(ShapeError::BufferLen));
        assert_eq!(net.input_gradient(&mut w, &[1.0; 3], &mut [0.0; 3]), Err(ShapeError::BufferLen));
    }

    #[test]
    fn the_largest_shape_runs_in_the_fixed_workspace() {
        let e = Activation::Elu(1.0);
        let s = shape(&[512, 512, 512, 512, 512, 512, 12], &[e, e, e, e, e, Activation::Identity]);
        assert_eq!(s.macs(), 5 * 512 * 512 + 512 * 12);
        let p = random(s.param_len(), 2);
        let net = ShapedMlp::new(s, &p).unwrap_or_else(|e| panic!("{e:?}"));
        let mut work = Workspace::new();
        let mut y = [0.0f32; 12];
        net.forward(&random(512, 3), &mut work, &mut y).unwrap_or_else(|e| panic!("{e:?}"));
        let mut dx = std::vec![0.0f32; 512];
        net.input_gradient(&mut work, &[1.0; 12], &mut dx).unwrap_or_else(|e| panic!("{e:?}"));
        assert!(y.iter().chain(&dx).all(|v| v.is_finite()));
    }
}
