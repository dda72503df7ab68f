//! The diagonal Gaussian policy of raisimGymTorch (`MultivariateGaussianDiagonalCovariance`):
//! a state-independent std parameter `sigma` (raw, not log), in network output units.

/// `0.5 ln(2 pi)`, as raisimGymTorch writes it.
pub const HALF_LN_2PI: f32 = 0.918_938_5;

/// `ln N(a; mu, diag(sigma^2)) = -sum(noise^2 / 2 + ln sigma) - n 0.9189385`,
/// `noise = (a - mu) / sigma`.
pub fn log_prob(a: &[f32], mu: &[f32], sigma: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for ((a, m), sg) in a.iter().zip(mu).zip(sigma) {
        let noise = (a - m) / sg;
        s += noise * noise / 2.0 + sg.ln();
    }
    -s - a.len() as f32 * HALF_LN_2PI
}

/// Adds `scale * d log_prob / d mu` to `d_mu` and `scale * d log_prob / d sigma` to `d_sigma`:
/// `d/d mu_j = noise_j / sigma_j`, `d/d sigma_j = (noise_j^2 - 1) / sigma_j`.
pub fn log_prob_grad(
    a: &[f32],
    mu: &[f32],
    sigma: &[f32],
    scale: f32,
    d_mu: &mut [f32],
    d_sigma: &mut [f32],
) {
    for ((((a, m), sg), dm), ds) in a.iter().zip(mu).zip(sigma).zip(d_mu.iter_mut()).zip(d_sigma.iter_mut()) {
        let noise = (a - m) / sg;
        *dm += scale * noise / sg;
        *ds += scale * (noise * noise - 1.0) / sg;
    }
}

/// raisimGymTorch's KL estimate between the rollout policy (`mu_old`, `sigma_old`) and the
/// current one: `sum_j ln(sigma/sigma_old + 1e-5) + (sigma_old^2 + (mu_old - mu)^2) /
/// (2 sigma^2) - 0.5`.
pub fn kl(mu_old: &[f32], sigma_old: &[f32], mu: &[f32], sigma: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for (((mo, so), m), sg) in mu_old.iter().zip(sigma_old).zip(mu).zip(sigma) {
        let d = mo - m;
        s += (sg / so + 1e-5).ln() + (so * so + d * d) / (2.0 * sg * sg) - 0.5;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_prob_of_standard_normal() {
        // One dimension at the mean with sigma 1: -0.9189385.
        assert!((log_prob(&[0.0], &[0.0], &[1.0]) + 0.918_938_5).abs() < 1e-6);
        // a = 1, mu = 0, sigma = 2: noise 0.5 -> -(0.125 + ln 2) - 0.9189385.
        let want = -(0.125 + 2f32.ln()) - 0.918_938_5;
        assert!((log_prob(&[1.0], &[0.0], &[2.0]) - want).abs() < 1e-6);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let a = [0.3, -1.2, 0.7];
        let mu = [0.1, -0.5, 1.0];
        let sg = [0.8, 1.3, 0.4];
        let (mut dm, mut ds) = ([0.0; 3], [0.0; 3]);
        log_prob_grad(&a, &mu, &sg, 1.0, &mut dm, &mut ds);
        let h = 1e-3f64;
        let lp = |mu: &[f64; 3], sg: &[f64; 3]| -> f64 {
            (0..3).map(|j| -((a[j] as f64 - mu[j]).powi(2) / (2.0 * sg[j] * sg[j]) + sg[j].ln())).sum()
        };
        let mu64 = mu.map(|v| v as f64);
        let sg64 = sg.map(|v| v as f64);
        for j in 0..3 {
            let (mut p, mut m) = (mu64, mu64);
            p[j] += h;
            m[j] -= h;
            let fd = (lp(&p, &sg64) - lp(&m, &sg64)) / (2.0 * h);
            assert!((fd - dm[j] as f64).abs() < 1e-3, "mu {j}: {fd} vs {}", dm[j]);
            let (mut p, mut m) = (sg64, sg64);
            p[j] += h;
            m[j] -= h;
            let fd = (lp(&mu64, &p) - lp(&mu64, &m)) / (2.0 * h);
            assert!((fd - ds[j] as f64).abs() < 1e-3, "sigma {j}: {fd} vs {}", ds[j]);
        }
    }

    #[test]
    fn kl_by_hand() {
        // Same policy: ln(1 + 1e-5) per dimension (about 1e-5).
        assert!((kl(&[0.5], &[1.0], &[0.5], &[1.0]) - 1e-5).abs() < 1e-6);
        // mu shift 1, sigma 1 -> 1: ln(1+1e-5) + (1 + 1)/2 - 0.5 = 0.5 + 1e-5.
        assert!((kl(&[1.0], &[1.0], &[0.0], &[1.0]) - 0.500_01).abs() < 1e-6);
        // sigma_old 1, sigma 2, same mu: ln 2.00001 + 1/8 - 0.5.
        let want = (2.0f32 + 1e-5).ln() + 0.125 - 0.5;
        assert!((kl(&[0.0], &[1.0], &[0.0], &[2.0]) - want).abs() < 1e-6);
    }
}
