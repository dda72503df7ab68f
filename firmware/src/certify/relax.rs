//! Linear relaxations of the activations: for a pre-activation interval `[l, u]`, two lines
//! `lower(x) <= sigma(x) <= upper(x)` on all of `[l, u]`, what the backward (CROWN) bound
//! substitutes for each hidden unit.
//!
//! Every activation the firmware runs ([`Activation`]) is monotone non-decreasing (slopes
//! `>= 0`, alphas `> 0`), which gives the constant bounds `sigma(l) <= sigma(x) <= sigma(u)`
//! (the interval bound, and the fallback of every case below). The lines, and why each is
//! sound:
//!
//! | activation, interval | lower | upper |
//! |---|---|---|
//! | identity; LeakyReLU with `l >= 0` or `u <= 0` | itself (exact) | itself |
//! | LeakyReLU(s), `s <= 1`, `l < 0 < u` (convex) | `alpha x`, `alpha = 1` if `u >= -l` else `s` | chord |
//! | LeakyReLU(s), `s > 1`, `l < 0 < u` (concave) | chord | `alpha x`, as above |
//! | ELU(a), `u <= 0`, or `a <= 1` (convex on `[l, u]`) | tangent at the midpoint `m` (`x` itself if `m > 0`) | chord |
//! | ELU(a), `a > 1`, `l < 0 < u` | parallel lines (below) | parallel lines |
//! | tanh, `u <= 0` (convex) | tangent at the midpoint | chord |
//! | tanh, `l >= 0` (concave) | chord | tangent at the midpoint |
//! | tanh, `l < 0 < u` | parallel lines | parallel lines |
//!
//! - **`alpha x` (the adaptive ReLU slope).** For `x > 0`, `alpha x <= x` when `alpha <= 1`;
//!   for `x < 0`, `alpha x <= s x` when `alpha >= s`: so any `alpha` in `[s, 1]` is below a
//!   convex LeakyReLU everywhere, and any `alpha` in `[1, s]` is above a concave one. The
//!   choice of 1 or `s` by the larger side is CROWN's (Zhang et al. 2018).
//! - **Chord.** For a convex `sigma` and *any* slope `k`, `sigma(x) - k x` is convex, so
//!   its largest value on `[l, u]` is at an endpoint: `k x + max(sigma(l) - k l,
//!   sigma(u) - k u)` is above `sigma` on `[l, u]`. With `k` the chord's slope both endpoint
//!   terms agree (the chord); computing the intercept as their maximum makes the line sound
//!   whatever `k`'s rounding. For a concave `sigma`, the minimum gives a line below.
//! - **Tangent.** A convex function lies above each tangent: `sigma(x) >= sigma(m) +
//!   sigma'(m) (x - m)`. ELU with `a <= 1` is convex on the whole line (its derivative
//!   `a e^x <= a <= 1` left of 0 and 1 right of it never decreases), and then `x <= ELU(x)`
//!   (the tangent at any `m > 0`). ELU left of 0 and tanh left of 0 are convex; tanh right of
//!   0 is concave (a tangent there is above it).
//! - **Parallel lines**, the tighter (smaller gap) of two pairs. (1) DeepZ (Singh et al.
//!   2018): if `sigma' >= k` on `[l, u]`, then `sigma(x) - k x` is non-decreasing there, so
//!   `sigma(l) + k (x - l) <= sigma(x) <= sigma(u) + k (x - u)`. tanh's derivative
//!   `1 - tanh^2` rises to 0 and falls after it, and ELU's (`a e^x`, then 1) rises then is
//!   constant, so on an interval the smallest derivative is at an endpoint:
//!   `k = min(sigma'(l), sigma'(u))`. (2) The chord's slope `k`, with the intercepts the
//!   smallest and largest of `sigma(x) - k x` on `[l, u]`, bounded piece by piece: both
//!   activations are convex left of 0 and concave (or linear) right of it (`split_parallel`
//!   gives the argument). For a wide interval across 0, (1)'s slope is nearly 0 (the
//!   constant bounds), (2)'s is the chord's.
//!
//! **Rounding.** Each line's intercept is widened, outward, by (1) the error of its
//! construction: the slope is a rounded value and, for a tangent or parallel line, off the
//! exact derivative by at most `2^-18 (1 + |k|)` (an 8-ulp `tanhf` or `expf`), which moves
//! the line by at most that times `u - l`; the activation values and the products are
//! rounded ([`super::margin::LINE_REL`], with 4x slack); and (2) the error of the activation
//! value itself, the firmware's and this module's ([`super::margin::act_slack`]), so the
//! lines also hold for the firmware's computed `sigma(x)`. Exact lines (identity, `s x`,
//! `alpha x`) take only (2). A non-finite or empty case, and an interval narrower than
//! `2^-12 (1 + max(|l|, |u|))` on a curved piece, take the constant bounds.

use super::margin::{act_slack, down, up, LINE_REL, TINY};
use crate::shaped::Activation;

/// A line `slope * x + intercept`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Line {
    /// Slope (output units per input unit).
    pub slope: f32,
    /// Value at 0 (output units).
    pub intercept: f32,
}

impl Line {
    const fn new(slope: f32, intercept: f32) -> Self {
        Self { slope, intercept }
    }

    fn is_finite(&self) -> bool {
        self.slope.is_finite() && self.intercept.is_finite()
    }
}

/// Two lines around an activation on an interval: `lower(x) <= sigma(x) <= upper(x)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Relaxation {
    /// Below the activation.
    pub lower: Line,
    /// Above the activation.
    pub upper: Line,
}

/// A line before its rounding margin, and whether it is exact (needs only the activation's
/// own error margin).
#[derive(Clone, Copy)]
struct Raw {
    line: Line,
    exact: bool,
}

const fn exact(slope: f32) -> Raw {
    Raw { line: Line::new(slope, 0.0), exact: true }
}

const fn built(slope: f32, intercept: f32) -> Raw {
    Raw { line: Line::new(slope, intercept), exact: false }
}

/// The derivative of a curved activation at `x` (ELU left of 0, tanh), evaluated as the
/// relaxation's slope.
fn derivative(act: Activation, x: f32) -> f32 {
    match act {
        Activation::Elu(alpha) if x <= 0.0 => alpha * libm::expf(x),
        Activation::Tanh => {
            let t = libm::tanhf(x);
            1.0 - t * t
        }
        _ => 1.0,
    }
}

/// Where a curved activation's derivative equals `k` within `[a, b]` (`a <= 0 <= b`, one
/// side of 0), clamped into it; `None` where no such point is needed (the piece is linear, or
/// its derivative never reaches `k`, so the piece's extremes are at its ends).
fn stationary(act: Activation, k: f32, a: f32, b: f32) -> Option<f32> {
    match act {
        // 1 - tanh^2(x) = k at x = +-atanh(sqrt(1 - k)).
        Activation::Tanh if k > 0.0 && k <= 1.0 => {
            let x = libm::atanhf(libm::sqrtf(1.0 - k));
            Some(if b > 0.0 { x.min(b) } else { (-x).max(a) })
        }
        // a e^x = k at x = ln(k / a), left of 0 only.
        Activation::Elu(alpha) if b <= 0.0 && k > 0.0 && k < alpha => Some(libm::logf(k / alpha).max(a)),
        _ => None,
    }
}

/// Parallel lines of slope `k` around an activation convex on `[l, 0]` and concave on
/// `[0, u]` (`l < 0 < u`: tanh; ELU with `alpha > 1`, whose right piece is linear): the
/// intercepts are the smallest and largest of `g(x) = sigma(x) - k x` on `[l, u]`. A convex
/// piece's largest `g` and a concave piece's smallest are at the piece's ends (`l`, 0, `u`);
/// a convex piece's smallest is at least `g(x0) + g'(x0) (x - x0)` at its worst end, for
/// any `x0` (the tangent of a convex function is below it), and a concave piece's largest at
/// most that at its best end; `x0` is where `sigma' = k`, so that term is nearly nothing.
fn split_parallel(act: Activation, l: f32, u: f32, sl: f32, su: f32, k: f32) -> (Raw, Raw) {
    let g = |x: f32| act.apply(x) - k * x;
    let ends = [sl - k * l, act.apply(0.0), su - k * u];
    let mut low = ends.iter().copied().fold(f32::INFINITY, f32::min);
    let mut high = ends.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if let Some(x) = stationary(act, k, l, 0.0) {
        let d = derivative(act, x) - k;
        low = low.min(g(x) + f32::min(d * (l - x), d * (0.0 - x)));
    }
    if let Some(x) = stationary(act, k, 0.0, u) {
        let d = derivative(act, x) - k;
        high = high.max(g(x) + f32::max(d * (0.0 - x), d * (u - x)));
    }
    (built(k, low), built(k, high))
}

/// The lines for `[l, u]` (`l < u`, finite), before margins; `None` for the constant bounds.
fn raw_lines(act: Activation, l: f32, u: f32, sl: f32, su: f32) -> Option<(Raw, Raw)> {
    let chord = (su - sl) / (u - l);
    // Above a convex / below a concave sigma, with any slope (module doc).
    let chord_above = built(chord, f32::max(sl - chord * l, su - chord * u));
    let chord_below = built(chord, f32::min(sl - chord * l, su - chord * u));
    let mid = 0.5 * l + 0.5 * u;
    let tangent = || {
        let k = derivative(act, mid);
        built(k, act.apply(mid) - k * mid)
    };
    let parallel = || {
        let k = f32::min(derivative(act, l), derivative(act, u));
        let deepz = (built(k, sl - k * l), built(k, su - k * u));
        let split = split_parallel(act, l, u, sl, su, chord);
        let gap = |p: &(Raw, Raw)| p.1.line.intercept - p.0.line.intercept;
        if gap(&split) < gap(&deepz) {
            split
        } else {
            deepz
        }
    };
    let narrow = u - l <= libm::ldexpf(1.0 + f32::max(libm::fabsf(l), libm::fabsf(u)), -12);
    Some(match act {
        Activation::Identity => (exact(1.0), exact(1.0)),
        Activation::Relu | Activation::LeakyRelu(_) => {
            let s = if let Activation::LeakyRelu(s) = act { s } else { 0.0 };
            if l >= 0.0 {
                (exact(1.0), exact(1.0))
            } else if u <= 0.0 {
                (exact(s), exact(s))
            } else {
                let alpha = if u >= -l { 1.0 } else { s };
                if s <= 1.0 {
                    (exact(alpha), chord_above)
                } else {
                    (chord_below, exact(alpha))
                }
            }
        }
        Activation::Elu(_) if l >= 0.0 => (exact(1.0), exact(1.0)),
        _ if narrow => return None,
        Activation::Elu(alpha) if u <= 0.0 || alpha <= 1.0 => {
            let lower = if mid > 0.0 { exact(1.0) } else { tangent() };
            (lower, chord_above)
        }
        Activation::Elu(_) => parallel(),
        Activation::Tanh if u <= 0.0 => (tangent(), chord_above),
        Activation::Tanh if l >= 0.0 => (chord_below, tangent()),
        Activation::Tanh => parallel(),
    })
}

/// Sound lines around `act` on `[l, u]` (pre-activation units), for the exact activation
/// and for the firmware's evaluation of it (module doc). `l > u`, or a NaN, gives the
/// constant bounds of `[l, u]`'s values, which the caller's finiteness check catches.
pub fn relax(act: Activation, l: f32, u: f32) -> Relaxation {
    let (sl, su) = (act.apply(l), act.apply(u));
    let rho = match act {
        Activation::Identity => 0.0,
        _ => act_slack(f32::max(libm::fabsf(sl), libm::fabsf(su))),
    };
    let constant = Relaxation { lower: Line::new(0.0, down(sl, rho)), upper: Line::new(0.0, up(su, rho)) };
    if !(l < u && l.is_finite() && u.is_finite()) {
        return constant;
    }
    let Some((lower, upper)) = raw_lines(act, l, u, sl, su) else {
        return constant;
    };
    let span = u - l;
    let reach = f32::max(libm::fabsf(l), libm::fabsf(u));
    let margin = |r: &Raw| {
        if r.exact {
            rho
        } else {
            let k = libm::fabsf(r.line.slope);
            let built = LINE_REL * ((1.0 + k) * span + libm::fabsf(sl) + libm::fabsf(su))
                + LINE_REL * libm::fabsf(r.line.intercept)
                + libm::ldexpf(k * reach, -22)
                + TINY;
            built + rho
        }
    };
    let out = Relaxation {
        lower: Line::new(lower.line.slope, down(lower.line.intercept, margin(&lower))),
        upper: Line::new(upper.line.slope, up(upper.line.intercept, margin(&upper))),
    };
    if out.lower.is_finite() && out.upper.is_finite() {
        out
    } else {
        constant
    }
}

/// Bounds of the activation's value (the exact one and the firmware's) over pre-activation
/// values in `[l, u]`: `sigma(l)` and `sigma(u)`, widened by their error (the identity
/// exactly).
pub fn output_bounds(act: Activation, l: f32, u: f32) -> (f32, f32) {
    match act {
        Activation::Identity => (l, u),
        _ => {
            let (sl, su) = (act.apply(l), act.apply(u));
            (down(sl, act_slack(sl)), up(su, act_slack(su)))
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::rng::FirmwareRng;

    fn exact(act: Activation, x: f64) -> f64 {
        match act {
            Activation::Identity => x,
            Activation::Relu => x.max(0.0),
            Activation::LeakyRelu(s) => {
                if x > 0.0 {
                    x
                } else {
                    f64::from(s) * x
                }
            }
            Activation::Elu(a) => {
                if x > 0.0 {
                    x
                } else {
                    f64::from(a) * x.exp_m1()
                }
            }
            Activation::Tanh => x.tanh(),
        }
    }

    const ACTS: [Activation; 9] = [
        Activation::Identity,
        Activation::Relu,
        Activation::LeakyRelu(0.01),
        Activation::LeakyRelu(0.2),
        Activation::LeakyRelu(3.0),
        Activation::Elu(1.0),
        Activation::Elu(0.3),
        Activation::Elu(2.5),
        Activation::Tanh,
    ];

    /// Random intervals of every kind (crossing, one-sided, wide, narrow, far out), each
    /// sampled densely with its endpoints: both lines hold for the f64 activation and the
    /// firmware's f32 one at every sample.
    #[test]
    fn every_relaxation_is_sound_on_its_interval() {
        let mut rng = FirmwareRng::seed_from_u64(7);
        for act in ACTS {
            for case in 0..4000 {
                let scale = [0.001f32, 0.1, 1.0, 4.0, 30.0][case % 5];
                let c = scale * 2.0 * rng.uniform_symmetric();
                let r = scale * rng.uniform();
                let (l, u) = (c - r, c + r);
                let rel = relax(act, l, u);
                for k in 0..=64 {
                    let x = if k == 64 { u } else { l + (u - l) * (k as f32 / 64.0) };
                    let x = x.clamp(l, u);
                    let xd = f64::from(x);
                    let lo = f64::from(rel.lower.slope) * xd + f64::from(rel.lower.intercept);
                    let hi = f64::from(rel.upper.slope) * xd + f64::from(rel.upper.intercept);
                    for y in [exact(act, xd), f64::from(act.apply(x))] {
                        assert!(lo <= y && y <= hi, "{act:?} on [{l}, {u}] at {x}: {lo} <= {y} <= {hi}");
                    }
                }
                let (ol, oh) = output_bounds(act, l, u);
                assert!(
                    f64::from(ol) <= exact(act, f64::from(l)) && exact(act, f64::from(u)) <= f64::from(oh)
                );
            }
        }
    }

    /// The lines are tighter than the constant bounds where they should be: a crossing
    /// ReLU's upper line is the chord, a one-sided tanh's lines have the slope between the
    /// endpoint derivatives.
    #[test]
    fn lines_are_the_documented_ones() {
        let r = relax(Activation::Relu, -1.0, 3.0);
        assert_eq!(r.lower.slope, 1.0);
        assert!((r.upper.slope - 0.75).abs() < 1e-6 && (r.upper.intercept - 0.75).abs() < 1e-3);
        let r = relax(Activation::LeakyRelu(0.01), -3.0, 1.0);
        assert_eq!(r.lower.slope, 0.01);
        let t = relax(Activation::Tanh, 0.5, 1.5);
        let (d0, d1) = (1.0 - 0.5f32.tanh().powi(2), 1.0 - 1.5f32.tanh().powi(2));
        assert!(t.upper.slope < d0 && t.upper.slope > d1);
        let c = relax(Activation::Tanh, 2.0, 2.0);
        assert_eq!((c.lower.slope, c.upper.slope), (0.0, 0.0));
        let n = relax(Activation::Tanh, f32::NAN, 1.0);
        assert!(n.lower.intercept.is_nan() || n.upper.intercept.is_nan());
    }
}
