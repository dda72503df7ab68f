//! Bound propagation through a network of run-time shape ([`ShapedMlp`]; the shipped
//! victims run as one, [`crate::policy::victim_shape`]): interval bounds layer by layer,
//! and, for the linear relaxation, CROWN's backward pass for one unit at a time.
//!
//! **Interval bounds (IBP).** Layer `k`'s pre-activation `z = W h + b` over the box of its
//! input `h`: `sum_i min(w_i l_i, w_i u_i) + b` to `sum_i max(w_i l_i, w_i u_i) + b`; then
//! each activation, monotone, maps `[l, u]` to `[sigma(l), sigma(u)]`.
//!
//! **Backward bound (CROWN, Zhang et al. 2018).** For unit `o` of layer `k`, start from
//! `sign z_o = sign (w_o . h_{k-1} + b_o)` (`sign = +1` for its lower bound, `-1` for its
//! upper) and walk down: a coefficient `mu_i >= 0` of a hidden value `h_i = sigma(z_i)`
//! takes its relaxation's lower line, a negative one its upper line (so `mu_i h_i >=
//! mu_i (k_i z_i + c_i)` either way), then `z = W h + b` carries the coefficients one layer
//! down (`W^T nu`, the firmware's own [`kernel::dense_backward`]); at the input, each
//! coefficient takes the box end that minimises it. One pass per unit and side keeps the
//! scratch at two vectors of the layer width (no matrix), at the cost of one pass per unit
//! (for the victim: 280 passes and about 1.7 M multiply-accumulates for the full
//! relaxation, 24 passes and 0.5 M for the output layer alone).
//!
//! **Which units get the backward pass.** [`BoundMethod::Crown`]: every unit of every layer
//! after the first (the first layer's interval bound is already exact); the relaxation of
//! each layer then uses these tighter bounds. [`BoundMethod::CrownIbp`]: the output layer
//! only, over interval bounds of the hidden layers (24 passes for the victim). Each
//! backward bound is intersected with the interval bound of the same unit, so neither is
//! ever looser than IBP; how often IBP was the tighter side on an output is counted.
//!
//! **Rounding.** The firmware's forward pass computes each `z` with rounding; so does this
//! module. Both are modelled as the exact value plus an error `|e_o| <= gamma_n (|b_o| +
//! sum_i |w_oi| max|h_i|)` ([`super::margin`]), which the interval bound adds outward and
//! the backward pass carries as `sum_o |nu_o| |e_o|`; the backward pass also adds the
//! rounding of its own products (`nu = mu k`), of `W^T nu` (`gamma sum_o |nu_o| sum_i
//! |w_oi| max|h_i|`) and of its running constant. So each bound holds for the exact
//! network and for the firmware's `f32` forward pass at every point of the input box.

use super::margin::{down, gamma, tiny, up, PRODUCT_REL};
use super::relax::{output_bounds, relax};
use super::work::{CertifyWork, State};
use super::{BoundMethod, CertifyError};
use crate::kernel;
use crate::shaped::{Layer, ShapedMlp, MAX_LAYERS};

/// A network's layers with each layer's parameter offset.
struct Net<'a> {
    layers: &'a [Layer],
    params: &'a [f32],
    starts: [usize; MAX_LAYERS],
}

impl<'a> Net<'a> {
    fn new(net: &'a ShapedMlp<'_>) -> Self {
        let layers = net.shape().layers();
        let mut starts = [0usize; MAX_LAYERS];
        let mut at = 0;
        for (s, l) in starts.iter_mut().zip(layers) {
            *s = at;
            at += l.param_len();
        }
        Self { layers, params: net.params(), starts }
    }

    /// Layer `k`'s input and output widths (0 past the last layer).
    fn widths(&self, k: usize) -> (usize, usize) {
        self.layers.get(k).map_or((0, 0), |l| (usize::from(l.inputs), usize::from(l.outputs)))
    }

    /// Layer `k`'s weights (row-major) and biases. [`ShapedMlp::new`] checked the length.
    fn weights(&self, k: usize) -> (&'a [f32], &'a [f32]) {
        let (n_in, n_out) = self.widths(k);
        let start = self.starts[k];
        let w = self.params.get(start..start + n_in * n_out).unwrap_or(&[]);
        let b = self.params.get(start + n_in * n_out..start + n_in * n_out + n_out).unwrap_or(&[]);
        (w, b)
    }
}

/// The rounding error bound of one pre-activation value (this module's evaluation and the
/// firmware's), for `n` inputs, bias `b` and reach `r = sum_i |w_i| max|h_i|`.
fn noise(n: usize, b: f32, r: f32) -> f32 {
    gamma(n) * (libm::fabsf(b) + r) + tiny(n)
}

/// Bounds of `net`'s outputs over the box in `work` (its input width filled), into `lo` and
/// `hi` (the output width). Returns how many output bounds (of `2 x outputs`) the interval
/// bound gave tighter than the backward one (0 for [`BoundMethod::Ibp`]).
pub(crate) fn propagate<const W: usize, const L: usize>(
    net: &ShapedMlp<'_>,
    method: BoundMethod,
    work: &mut CertifyWork<W, L>,
    lo: &mut [f32],
    hi: &mut [f32],
) -> Result<u32, CertifyError> {
    let view = Net::new(net);
    let layers = view.layers;
    let fits =
        layers.len() <= L && layers.iter().all(|l| usize::from(l.inputs) <= W && usize::from(l.outputs) <= W);
    if !fits {
        return Err(CertifyError::WorkspaceTooSmall);
    }
    // `min(L)` (a no-op after `fits`) lets the optimiser see every index below in range.
    let last = layers.len().min(L).checked_sub(1).ok_or(CertifyError::WorkspaceTooSmall)?;
    if lo.len() != net.shape().outputs() || hi.len() != lo.len() {
        return Err(CertifyError::WorkspaceTooSmall);
    }
    let CertifyWork { state, vec } = work;
    let mut ibp_tighter = 0u32;
    for k in 0..=last {
        let (n_in, n_out) = view.widths(k);
        let (n_in, n_out) = (n_in.min(W), n_out.min(W));
        let (w, b) = view.weights(k);
        // The layer's input bounds: the box, or the previous layer's activation bounds.
        let [h_lo, h_hi] = &mut *vec;
        if k == 0 {
            h_lo[..n_in].copy_from_slice(&state.input_lo[..n_in]);
            h_hi[..n_in].copy_from_slice(&state.input_hi[..n_in]);
        } else {
            let act = layers[k - 1].activation;
            for i in 0..n_in {
                (h_lo[i], h_hi[i]) = output_bounds(act, state.pre_lo[k - 1][i], state.pre_hi[k - 1][i]);
            }
        }
        interval_layer(w, b, (&h_lo[..n_in], &h_hi[..n_in]), state, k, n_out);
        let backward_here = match method {
            BoundMethod::Ibp => false,
            BoundMethod::CrownIbp => k == last && k > 0,
            BoundMethod::Crown => k > 0,
        };
        if backward_here {
            for o in 0..n_out {
                let low = backward(&view, k, o, 1.0, state, vec);
                let high = -backward(&view, k, o, -1.0, state, vec);
                if low > state.pre_lo[k][o] {
                    state.pre_lo[k][o] = low;
                } else if k == last {
                    ibp_tighter += 1;
                }
                if high < state.pre_hi[k][o] {
                    state.pre_hi[k][o] = high;
                } else if k == last {
                    ibp_tighter += 1;
                }
            }
        }
        let finite = |v: &[f32]| v[..n_out].iter().all(|x| x.is_finite());
        if !(finite(&state.pre_lo[k]) && finite(&state.pre_hi[k])) {
            return Err(CertifyError::NonFiniteBound);
        }
        if k < last && method != BoundMethod::Ibp {
            let act = layers[k].activation;
            for o in 0..n_out {
                state.relax[k][o] = relax(act, state.pre_lo[k][o], state.pre_hi[k][o]);
            }
        }
    }
    let act = layers[last].activation;
    for (o, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
        (*l, *h) = output_bounds(act, state.pre_lo[last][o], state.pre_hi[last][o]);
    }
    if lo.iter().chain(hi.iter()).all(|v| v.is_finite()) {
        Ok(ibp_tighter)
    } else {
        Err(CertifyError::NonFiniteBound)
    }
}

/// Layer `k`'s interval bounds (with the rounding of both evaluations outward) and reach,
/// from its input bounds `h`.
fn interval_layer<const W: usize, const L: usize>(
    w: &[f32],
    b: &[f32],
    h: (&[f32], &[f32]),
    state: &mut State<W, L>,
    k: usize,
    n_out: usize,
) {
    let (h_lo, h_hi) = h;
    let n_in = h_lo.len();
    for (o, (row, bias)) in w.chunks_exact(n_in.max(1)).zip(b).take(n_out).enumerate() {
        let (mut low, mut high, mut reach) = (*bias, *bias, 0.0f32);
        for ((wi, l), u) in row.iter().zip(h_lo).zip(h_hi) {
            let (a, c) = (wi * l, wi * u);
            let (tl, th) = if *wi >= 0.0 { (a, c) } else { (c, a) };
            low += tl;
            high += th;
            reach += libm::fabsf(*wi) * f32::max(libm::fabsf(*l), libm::fabsf(*u));
        }
        let m = noise(n_in, *bias, reach);
        state.pre_lo[k][o] = down(low, m);
        state.pre_hi[k][o] = up(high, m);
        state.reach[k][o] = reach;
    }
}

/// A lower bound of `sign * z_o` for unit `o` of layer `k` (`k >= 1`) over the input box,
/// through the relaxations of layers `k - 1` down to 0 (module doc).
fn backward<const W: usize, const L: usize>(
    net: &Net<'_>,
    k: usize,
    o: usize,
    sign: f32,
    state: &State<W, L>,
    vec: &mut [[f32; W]; 2],
) -> f32 {
    // Out of range only if `propagate`'s checks did not hold: the bound is then no bound.
    if k >= L || o >= W {
        return f32::NEG_INFINITY;
    }
    let [mu, nu] = vec;
    let (n, _) = net.widths(k);
    let (w, b) = net.weights(k);
    let row = w.get(o * n..(o + 1) * n).unwrap_or(&[]);
    for (m, wi) in mu.iter_mut().zip(row) {
        *m = sign * *wi;
    }
    let bias = b.get(o).copied().unwrap_or(0.0);
    // The running constant, the sum of its terms' magnitudes and their count, and the
    // rounding error bound carried so far.
    let mut c = sign * bias;
    let mut terms = libm::fabsf(bias);
    let mut count = 1usize;
    let mut err = noise(n, bias, state.reach[k][o]);
    for j in (0..k).rev() {
        let (j_in, j_out) = net.widths(j);
        let (j_in, j_out) = (j_in.min(W), j_out.min(W));
        // Through layer j's activation: mu . h >= nu . z + (constant).
        for i in 0..j_out {
            let m = mu[i];
            let r = &state.relax[j][i];
            let line = if m >= 0.0 { r.lower } else { r.upper };
            let p = m * line.intercept;
            c += p;
            terms += libm::fabsf(p);
            let v = m * line.slope;
            nu[i] = v;
            let z = f32::max(libm::fabsf(state.pre_lo[j][i]), libm::fabsf(state.pre_hi[j][i]));
            err += libm::fabsf(v) * z * PRODUCT_REL;
        }
        // Through layer j's affine map: nu . z = (W^T nu) . h + nu . b + nu . e.
        let (wj, bj) = net.weights(j);
        for (i, bias) in bj.iter().enumerate().take(j_out) {
            let v = nu[i];
            let p = v * *bias;
            c += p;
            terms += libm::fabsf(p);
            let reach = state.reach[j][i];
            err += libm::fabsf(v) * (noise(j_in, *bias, reach) + gamma(j_out) * reach);
        }
        count += 2 * j_out;
        kernel::dense_backward(wj, &nu[..j_out], &mut mu[..j_in]);
    }
    let (n0, _) = net.widths(0);
    for i in 0..n0.min(W) {
        let m = mu[i];
        let p = if m >= 0.0 { m * state.input_lo[i] } else { m * state.input_hi[i] };
        c += p;
        terms += libm::fabsf(p);
    }
    count += n0;
    let err = err + libm::ldexpf(err, -10);
    down(c, err + gamma(count) * terms + tiny(count))
}
