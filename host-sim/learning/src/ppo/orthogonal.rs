//! Orthogonal initialisation (`torch.nn.init.orthogonal_`, gain sqrt 2 as raisimGymTorch's
//! `MLP`), by modified Gram-Schmidt in f64 on a seeded Gaussian matrix, and PyTorch's default
//! bias init `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`.

use firmware::mlp::Dense;
use firmware::rng::FirmwareRng;

/// raisimGymTorch's weight gain.
pub const GAIN: f64 = std::f64::consts::SQRT_2;

/// Orthonormalises the `k` columns of the column-major `n x k` matrix `a` (`n >= k`) in place
/// (modified Gram-Schmidt, two passes). Equals `Q` of a QR factorisation with `diag(R) > 0`.
/// A column that is (numerically) dependent is left as zero.
fn orthonormalise_columns(a: &mut [f64], n: usize, k: usize) {
    for j in 0..k {
        for _pass in 0..2 {
            for i in 0..j {
                let dot: f64 = (0..n).map(|r| a[i * n + r] * a[j * n + r]).sum();
                for r in 0..n {
                    a[j * n + r] -= dot * a[i * n + r];
                }
            }
        }
        let norm = (0..n).map(|r| a[j * n + r].powi(2)).sum::<f64>().sqrt();
        let inv = if norm > 1e-12 { 1.0 / norm } else { 0.0 };
        for r in 0..n {
            a[j * n + r] *= inv;
        }
    }
}

/// A `rows x cols` row-major matrix with orthonormal rows (when `rows <= cols`) or columns
/// (otherwise), times `gain`.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut FirmwareRng) -> Vec<f64> {
    let (n, k) = if rows >= cols { (rows, cols) } else { (cols, rows) };
    // k column vectors of length n (column-major storage of the tall matrix).
    let mut a: Vec<f64> = (0..n * k).map(|_| rng.gaussian() as f64).collect();
    orthonormalise_columns(&mut a, n, k);
    let mut out = vec![0.0; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // Tall (rows >= cols): element (r, c) is column c, entry r; wide: the transpose.
            let v = if rows >= cols { a[c * n + r] } else { a[r * n + c] };
            out[r * cols + c] = gain * v;
        }
    }
    out
}

/// Inits an MLP's layers in order with [`init_dense`]: input and hidden layers at gain
/// [`GAIN`], the output layer at `output_gain`, all drawn from `rng`.
pub fn init_mlp<const I: usize, const H: usize, const O: usize, const M: usize>(
    net: &mut firmware::mlp::Mlp<I, H, O, M>,
    output_gain: f64,
    rng: &mut FirmwareRng,
) {
    init_dense(&mut net.input, GAIN, rng);
    net.hidden.iter_mut().for_each(|l| init_dense(l, GAIN, rng));
    init_dense(&mut net.output, output_gain, rng);
}

/// Initialises a dense layer: orthogonal weights with `gain`, biases `U(+-1/sqrt(I))`.
pub fn init_dense<const I: usize, const O: usize>(layer: &mut Dense<I, O>, gain: f64, rng: &mut FirmwareRng) {
    let w = orthogonal(O, I, gain, rng);
    for (o, row) in layer.w.iter_mut().enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            *v = w[o * I + i] as f32;
        }
    }
    let bound = 1.0 / (I as f32).sqrt();
    for b in layer.b.iter_mut() {
        *b = bound * rng.uniform_symmetric();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gram(m: &[f64], rows: usize, cols: usize, by_rows: bool) -> Vec<f64> {
        let k = if by_rows { rows } else { cols };
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..k {
                g[a * k + b] = if by_rows {
                    (0..cols).map(|c| m[a * cols + c] * m[b * cols + c]).sum()
                } else {
                    (0..rows).map(|r| m[r * cols + a] * m[r * cols + b]).sum()
                };
            }
        }
        g
    }

    #[test]
    fn tall_wide_and_square_are_orthogonal_with_the_gain() {
        let mut rng = FirmwareRng::seed_from_u64(3);
        for (rows, cols) in [(8, 3), (3, 8), (6, 6), (128, 34)] {
            let m = orthogonal(rows, cols, GAIN, &mut rng);
            let by_rows = rows <= cols;
            let g = gram(&m, rows, cols, by_rows);
            let k = rows.min(cols);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { 2.0 } else { 0.0 };
                    assert!((g[a * k + b] - want).abs() < 1e-9, "{rows}x{cols} ({a},{b}) {}", g[a * k + b]);
                }
            }
        }
    }

    #[test]
    fn two_by_two_by_hand() {
        // Columns (3, 4) and (1, 0) -> q1 = (0.6, 0.8); (1,0) - 0.6 q1 = (0.64, -0.48) -> (0.8, -0.6).
        let mut a = vec![3.0, 4.0, 1.0, 0.0];
        orthonormalise_columns(&mut a, 2, 2);
        let want = [0.6, 0.8, 0.8, -0.6];
        for (x, w) in a.iter().zip(want) {
            assert!((x - w).abs() < 1e-12, "{a:?}");
        }
    }
}
