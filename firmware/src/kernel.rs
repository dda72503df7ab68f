//! The dense-layer kernels every network shares ([`crate::mlp`]'s fixed shapes and
//! [`crate::shaped`]'s run-time ones): the forward pass `leaky(W x + b)` (a slope of 1 is the
//! identity) and the input gradient `W^T dy`, four rows at a time.
//!
//! Both add in a fixed order (each row's products in index order; the rows in row order),
//! with each product rounded before it is added, so every target gives the same bits. On a
//! Cortex-M with an FPU (M4F, M7, M33, M55) the part of each row that fills whole groups of
//! eight runs in hand-written assembly: one VLDMIA brings eight inputs, one more each row's
//! eight weights, and VMUL then VADD do the arithmetic (the same two roundings as Rust's
//! `acc + w * x`; on the M4 they take 1 cycle each, VMLA 3, so LLVM itself splits it there),
//! and, when a row is whole groups of eight, the bias and the activation follow in the same
//! assembly. That is about 2.2 instructions per multiply-accumulate, against about 2.6 for
//! LLVM's VLDR-per-weight loop. The assembly is compiled for any ARM hard-float target
//! (`target_abi = "eabihf"`, stable toolchains included); elsewhere, and for the last
//! `len % 8` values of a row, the loops are Rust.
//!
//! ```
//! use firmware::kernel::{dense, dense_backward};
//!
//! // Two rows of ten weights: y = leaky(W x + b) with slope 0, then dx = W^T dy.
//! let w = [[0.5f32; 10], [-1.0; 10]].concat();
//! let mut y = [0.0f32; 2];
//! dense(&w, &[1.0, 2.0], &[1.0; 10], &mut y, 0.0);
//! assert_eq!(y, [6.0, -0.0]);
//! let mut dx = [0.0f32; 10];
//! dense_backward(&w, &[2.0, 1.0], &mut dx);
//! assert_eq!(dx, [0.0; 10]);
//! ```

/// A dense layer's forward pass with a LeakyReLU of `slope`: `y[o] = v > 0 ? v : slope * v`
/// with `v = w[o] . x + b[o]` (`slope = 1` is the identity, bit for bit: `1 * v = v`).
/// `w` is row-major with rows of `x.len()` weights; each row is summed in index order from
/// 0, then the bias is added, then the activation applied; four rows share each pass over
/// `x`. `w` holds `y.len()` rows; outputs beyond what `w` or `b` hold are left as they are
/// (never a panic).
///
/// Inlined into every layer, where the shapes are constants (the fastest code); with the
/// crate's `small` feature (the deployable board image) one copy serves every layer, at a
/// few dozen more instructions per group of four rows.
#[cfg_attr(feature = "small", inline(never))]
#[cfg_attr(not(feature = "small"), inline(always))]
pub fn dense(w: &[f32], b: &[f32], x: &[f32], y: &mut [f32], slope: f32) {
    let n = x.len().max(1);
    // The rows that `w`, `b` and `y` all hold (all of them, for a well-formed layer).
    let rows = y.len().min(b.len()).min(w.len() / n);
    // Always `Some` (`rows * n <= w.len()`); `get` where the optimiser cannot see that (an
    // imported policy's run-time widths), so that no length check can panic.
    let (Some(w), Some(b), Some(y)) = (w.get(..rows * n), b.get(..rows), y.get_mut(..rows)) else { return };
    let quads = w.chunks_exact(4 * n);
    let rest = quads.remainder();
    let (y_quads, y_rest) = y.as_chunks_mut::<4>();
    let (b_quads, b_rest) = b.as_chunks::<4>();
    for ((yq, bq), quad) in y_quads.iter_mut().zip(b_quads).zip(quads) {
        let (r0, r) = quad.split_at(n);
        let (r1, r) = r.split_at(n);
        let (r2, r3) = r.split_at(n);
        // Whole groups of eight and nothing after them: the assembly finishes the rows.
        if n.is_multiple_of(8) && arm::quad_finished(&[r0, r1, r2, r3], x, n / 8, bq, slope, yq) {
            continue;
        }
        let mut s = [0.0f32; 4];
        dot4([r0, r1, r2, r3], x, &mut s);
        for k in 0..4 {
            yq[k] = leaky(s[k] + bq[k], slope);
        }
    }
    for ((yo, bo), row) in y_rest.iter_mut().zip(b_rest).zip(rest.chunks_exact(n)) {
        let mut s = 0.0f32;
        for (wi, xi) in row.iter().zip(x) {
            s += wi * xi;
        }
        *yo = leaky(s + *bo, slope);
    }
}

/// `v > 0 ? v : slope * v`.
#[inline(always)]
fn leaky(v: f32, slope: f32) -> f32 {
    if v > 0.0 {
        v
    } else {
        slope * v
    }
}

/// A dense layer's input gradient: `dx = W^T dy` (overwrites `dx`), `w` row-major with
/// rows of `dx.len()` weights. Rows are added in row order, four per pass over `dx`, so each
/// `dx[i]` sees the same additions in the same order as one row at a time. Inlined as
/// [`dense`] (not with the `small` feature).
#[cfg_attr(feature = "small", inline(never))]
#[cfg_attr(not(feature = "small"), inline(always))]
pub fn dense_backward(w: &[f32], dy: &[f32], dx: &mut [f32]) {
    dx.fill(0.0);
    let n = dx.len().max(1);
    let rows = dy.len().min(w.len() / n);
    // Always `Some` (`rows * n <= w.len()`); `get` where the optimiser cannot see that.
    let (Some(w), Some(dy)) = (w.get(..rows * n), dy.get(..rows)) else { return };
    let quads = w.chunks_exact(4 * n);
    let rest = quads.remainder();
    let (d_quads, d_rest) = dy.as_chunks::<4>();
    for (d, quad) in d_quads.iter().zip(quads) {
        let (r0, r) = quad.split_at(n);
        let (r1, r) = r.split_at(n);
        let (r2, r3) = r.split_at(n);
        axpy4(d, [r0, r1, r2, r3], dx);
    }
    for (row, d) in rest.chunks_exact(n).zip(d_rest) {
        for (xi, wi) in dx.iter_mut().zip(row) {
            *xi += d * wi;
        }
    }
}

/// `s[r] += rows[r] . x` for the four rows, summed in index order over the shortest of `x`
/// and the rows.
#[inline(always)]
fn dot4(rows: [&[f32]; 4], x: &[f32], s: &mut [f32; 4]) {
    let n = rows.iter().fold(x.len(), |n, r| n.min(r.len()));
    let done = arm::dot4_groups(&rows, x, n / 8, s);
    for i in done..n {
        let xi = x[i];
        s[0] += rows[0][i] * xi;
        s[1] += rows[1][i] * xi;
        s[2] += rows[2][i] * xi;
        s[3] += rows[3][i] * xi;
    }
}

/// `dx[i] += d[0] rows[0][i] + d[1] rows[1][i] + d[2] rows[2][i] + d[3] rows[3][i]`, added
/// in that order, for every `i` below the shortest length.
#[inline(always)]
fn axpy4(d: &[f32; 4], rows: [&[f32]; 4], dx: &mut [f32]) {
    let n = rows.iter().fold(dx.len(), |n, r| n.min(r.len()));
    let done = arm::axpy4_groups(d, &rows, dx, n / 8);
    // The tail by iterators over `done..n` of each (the same sums in the same order): no
    // index the optimiser has to prove in range for run-time widths.
    let [t0, t1, t2, t3] = rows.map(|r| r.get(done..n).unwrap_or(&[]));
    let dx = dx.get_mut(done..n).unwrap_or(&mut []);
    for ((((x, a), b), c), e) in dx.iter_mut().zip(t0).zip(t1).zip(t2).zip(t3) {
        let mut v = *x;
        v += d[0] * a;
        v += d[1] * b;
        v += d[2] * c;
        v += d[3] * e;
        *x = v;
    }
}

/// The assembly groups of eight (ARM with an FPU); elsewhere they do nothing and the Rust
/// loops do all the work.
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
mod arm {
    /// S20-S27 = S8-S15 * S0-S7 (the eight weights times the eight inputs).
    macro_rules! mul8 {
        () => {
            concat!(
                "vmul.f32 s20, s8, s0\n",
                "vmul.f32 s21, s9, s1\n",
                "vmul.f32 s22, s10, s2\n",
                "vmul.f32 s23, s11, s3\n",
                "vmul.f32 s24, s12, s4\n",
                "vmul.f32 s25, s13, s5\n",
                "vmul.f32 s26, s14, s6\n",
                "vmul.f32 s27, s15, s7"
            )
        };
    }
    /// `acc += S20`, then S21, ..., S27: the products in index order.
    macro_rules! add8 {
        ($acc:literal) => {
            concat!(
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s20\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s21\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s22\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s23\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s24\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s25\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s26\n",
                "vadd.f32 ",
                $acc,
                ", ",
                $acc,
                ", s27"
            )
        };
    }
    /// S20-S27 = `d` * S8-S15 (one row's eight weights scaled by its cotangent).
    macro_rules! scale8 {
        ($d:literal) => {
            concat!(
                "vmul.f32 s20, ",
                $d,
                ", s8\n",
                "vmul.f32 s21, ",
                $d,
                ", s9\n",
                "vmul.f32 s22, ",
                $d,
                ", s10\n",
                "vmul.f32 s23, ",
                $d,
                ", s11\n",
                "vmul.f32 s24, ",
                $d,
                ", s12\n",
                "vmul.f32 s25, ",
                $d,
                ", s13\n",
                "vmul.f32 s26, ",
                $d,
                ", s14\n",
                "vmul.f32 s27, ",
                $d,
                ", s15"
            )
        };
    }
    /// S0-S7 += S20-S27.
    macro_rules! acc8 {
        () => {
            concat!(
                "vadd.f32 s0, s0, s20\n",
                "vadd.f32 s1, s1, s21\n",
                "vadd.f32 s2, s2, s22\n",
                "vadd.f32 s3, s3, s23\n",
                "vadd.f32 s4, s4, s24\n",
                "vadd.f32 s5, s5, s25\n",
                "vadd.f32 s6, s6, s26\n",
                "vadd.f32 s7, s7, s27"
            )
        };
    }
    /// The loop both forward blocks share: for each of `{n}` groups, eight inputs from
    /// `{x}` into S0-S7, then each row's eight weights from `{w0}`..`{w3}` into S8-S15,
    /// their products added in index order to that row's sum in S16-S19.
    macro_rules! dot4_loop {
        () => {
            concat!(
                "2:\n",
                "vldmia {x}!, {{s0-s7}}\n",
                "vldmia {w0}!, {{s8-s15}}\n",
                mul8!(),
                "\n",
                add8!("s16"),
                "\n",
                "vldmia {w1}!, {{s8-s15}}\n",
                mul8!(),
                "\n",
                add8!("s17"),
                "\n",
                "vldmia {w2}!, {{s8-s15}}\n",
                mul8!(),
                "\n",
                add8!("s18"),
                "\n",
                "vldmia {w3}!, {{s8-s15}}\n",
                mul8!(),
                "\n",
                add8!("s19"),
                "\n",
                "subs {n}, {n}, #1\n",
                "bne 2b"
            )
        };
    }
    /// The first `8 * groups` values of [`super::dot4`]; returns how many it did.
    #[inline(always)]
    pub(super) fn dot4_groups(rows: &[&[f32]; 4], x: &[f32], groups: usize, s: &mut [f32; 4]) -> usize {
        if groups == 0 {
            return 0;
        }
        // SAFETY: every slice holds at least `8 * groups` values (the caller's `n` is the
        // shortest length), and `s` four: the loop reads exactly those and writes only
        // `s`. It saves and restores the S registers it uses (S0-S27) on the stack, so it
        // clobbers none the compiler sees; only the flags (SUBS) and the pointer and count
        // registers, which are declared.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "vpush {{s0-s27}}",
                "vldmia {s}, {{s16-s19}}",
                dot4_loop!(),
                "vstmia {s}, {{s16-s19}}",
                "vpop {{s0-s27}}",
                x = inout(reg) x.as_ptr() => _,
                w0 = inout(reg) rows[0].as_ptr() => _,
                w1 = inout(reg) rows[1].as_ptr() => _,
                w2 = inout(reg) rows[2].as_ptr() => _,
                w3 = inout(reg) rows[3].as_ptr() => _,
                n = inout(reg) groups => _,
                s = in(reg) s.as_mut_ptr(),
            );
        }
        8 * groups
    }

    /// A whole group of four rows of `8 * groups` weights: sums from zero, adds `b`, applies
    /// [`super::leaky`] of `slope` and writes `y`; returns `true` (it always can here).
    #[inline(always)]
    pub(super) fn quad_finished(
        rows: &[&[f32]; 4],
        x: &[f32],
        groups: usize,
        b: &[f32; 4],
        slope: f32,
        y: &mut [f32; 4],
    ) -> bool {
        if groups == 0 || rows.iter().any(|r| r.len() < 8 * groups) || x.len() < 8 * groups {
            return false;
        }
        // SAFETY: every row and `x` hold at least `8 * groups` values (checked above), `b` and
        // `y` four: the loop reads exactly those, writes only `y`, and saves and restores the
        // S registers it uses (S0-S27); the flags, pointers and count are declared.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "vpush {{s0-s27}}",
                "vmov s16, {zero}",
                "vmov s17, {zero}",
                "vmov s18, {zero}",
                "vmov s19, {zero}",
                dot4_loop!(),
                // v = sum + b; t = slope * v; y = v > 0 ? v : t (as `leaky`).
                "vldmia {b}, {{s20-s23}}",
                "vadd.f32 s16, s16, s20",
                "vadd.f32 s17, s17, s21",
                "vadd.f32 s18, s18, s22",
                "vadd.f32 s19, s19, s23",
                "vmov s24, {slope}",
                "vmul.f32 s20, s24, s16",
                "vmul.f32 s21, s24, s17",
                "vmul.f32 s22, s24, s18",
                "vmul.f32 s23, s24, s19",
                "vcmp.f32 s16, #0",
                "vmrs APSR_nzcv, fpscr",
                "it gt",
                "vmovgt.f32 s20, s16",
                "vcmp.f32 s17, #0",
                "vmrs APSR_nzcv, fpscr",
                "it gt",
                "vmovgt.f32 s21, s17",
                "vcmp.f32 s18, #0",
                "vmrs APSR_nzcv, fpscr",
                "it gt",
                "vmovgt.f32 s22, s18",
                "vcmp.f32 s19, #0",
                "vmrs APSR_nzcv, fpscr",
                "it gt",
                "vmovgt.f32 s23, s19",
                "vstmia {y}, {{s20-s23}}",
                "vpop {{s0-s27}}",
                x = inout(reg) x.as_ptr() => _,
                w0 = inout(reg) rows[0].as_ptr() => _,
                w1 = inout(reg) rows[1].as_ptr() => _,
                w2 = inout(reg) rows[2].as_ptr() => _,
                w3 = inout(reg) rows[3].as_ptr() => _,
                n = inout(reg) groups => _,
                zero = in(reg) 0u32,
                slope = in(reg) slope.to_bits(),
                b = in(reg) b.as_ptr(),
                y = in(reg) y.as_mut_ptr(),
            );
        }
        true
    }

    /// The first `8 * groups` values of [`super::axpy4`]; returns how many it did.
    #[inline(always)]
    pub(super) fn axpy4_groups(d: &[f32; 4], rows: &[&[f32]; 4], dx: &mut [f32], groups: usize) -> usize {
        if groups == 0 {
            return 0;
        }
        // SAFETY: as `dot4_groups`: reads `8 * groups` values of each row and of `dx`, the
        // four of `d`, writes the same `8 * groups` values of `dx`; saves and restores S0-S27.
        #[allow(unsafe_code)]
        unsafe {
            core::arch::asm!(
                "vpush {{s0-s27}}",
                "vldmia {d}, {{s16-s19}}",
                "2:",
                "vldmia {v}, {{s0-s7}}",
                "vldmia {w0}!, {{s8-s15}}",
                scale8!("s16"), acc8!(),
                "vldmia {w1}!, {{s8-s15}}",
                scale8!("s17"), acc8!(),
                "vldmia {w2}!, {{s8-s15}}",
                scale8!("s18"), acc8!(),
                "vldmia {w3}!, {{s8-s15}}",
                scale8!("s19"), acc8!(),
                "vstmia {v}!, {{s0-s7}}",
                "subs {n}, {n}, #1",
                "bne 2b",
                "vpop {{s0-s27}}",
                v = inout(reg) dx.as_mut_ptr() => _,
                w0 = inout(reg) rows[0].as_ptr() => _,
                w1 = inout(reg) rows[1].as_ptr() => _,
                w2 = inout(reg) rows[2].as_ptr() => _,
                w3 = inout(reg) rows[3].as_ptr() => _,
                n = inout(reg) groups => _,
                d = in(reg) d.as_ptr(),
            );
        }
        8 * groups
    }
}

#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
mod arm {
    #[inline(always)]
    pub(super) fn dot4_groups(_: &[&[f32]; 4], _: &[f32], _: usize, _: &mut [f32; 4]) -> usize {
        0
    }
    #[inline(always)]
    pub(super) fn axpy4_groups(_: &[f32; 4], _: &[&[f32]; 4], _: &mut [f32], _: usize) -> usize {
        0
    }
    #[inline(always)]
    pub(super) fn quad_finished(
        _: &[&[f32]; 4],
        _: &[f32],
        _: usize,
        _: &[f32; 4],
        _: f32,
        _: &mut [f32; 4],
    ) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::FirmwareRng;

    fn values<const N: usize>(rng: &mut FirmwareRng) -> [f32; N] {
        core::array::from_fn(|_| rng.uniform_symmetric())
    }

    #[test]
    fn dot4_sums_each_row_in_index_order() {
        let mut rng = FirmwareRng::seed_from_u64(3);
        let x: [f32; 37] = values(&mut rng);
        let rows: [[f32; 37]; 4] = core::array::from_fn(|_| values(&mut rng));
        let mut s = [0.25f32, -1.0, 0.0, 3.0];
        let start = s;
        dot4([&rows[0], &rows[1], &rows[2], &rows[3]], &x, &mut s);
        for r in 0..4 {
            let mut want = start[r];
            for i in 0..37 {
                want += rows[r][i] * x[i];
            }
            assert_eq!(s[r].to_bits(), want.to_bits(), "row {r}");
        }
    }

    #[test]
    fn axpy4_adds_the_rows_in_row_order() {
        let mut rng = FirmwareRng::seed_from_u64(4);
        let d: [f32; 4] = values(&mut rng);
        let rows: [[f32; 21]; 4] = core::array::from_fn(|_| values(&mut rng));
        let mut dx: [f32; 21] = values(&mut rng);
        let start = dx;
        axpy4(&d, [&rows[0], &rows[1], &rows[2], &rows[3]], &mut dx);
        for i in 0..21 {
            let mut want = start[i];
            for r in 0..4 {
                want += d[r] * rows[r][i];
            }
            assert_eq!(dx[i].to_bits(), want.to_bits(), "dx[{i}]");
        }
    }

    #[test]
    fn dense_is_the_sum_then_the_bias_then_the_activation_for_any_width() {
        let mut rng = FirmwareRng::seed_from_u64(5);
        // Widths with and without a tail after the groups of eight; 6 rows (a group of four
        // and two more).
        for n in [3usize, 8, 16, 34] {
            let w: [f32; 6 * 34] = values(&mut rng);
            let (b, x): ([f32; 6], [f32; 34]) = (values(&mut rng), values(&mut rng));
            for slope in [1.0f32, 0.01, 0.0] {
                let mut y = [7.0f32; 6];
                dense(&w[..6 * n], &b, &x[..n], &mut y, slope);
                for o in 0..6 {
                    let mut v = 0.0f32;
                    for i in 0..n {
                        v += w[o * n + i] * x[i];
                    }
                    v += b[o];
                    let want = if v > 0.0 { v } else { slope * v };
                    assert_eq!(y[o].to_bits(), want.to_bits(), "n {n} slope {slope} row {o}");
                }
            }
        }
        // Fewer weights than outputs: the rows it has, the rest untouched, no panic.
        let mut y = [7.0f32; 6];
        dense(&[1.0; 8], &[0.0; 6], &[1.0; 4], &mut y, 1.0);
        assert_eq!(y, [4.0, 4.0, 7.0, 7.0, 7.0, 7.0]);
    }

    #[test]
    fn a_short_row_ends_the_sums_early() {
        let x = [1.0f32; 16];
        let (long, short) = ([1.0f32; 16], [1.0f32; 9]);
        let mut s = [0.0f32; 4];
        dot4([&long, &short, &long, &long], &x, &mut s);
        assert_eq!(s, [9.0; 4]);
    }
}
