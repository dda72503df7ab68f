//! Input and parameter gradients of the fixed-size MLPs against central finite differences
//! computed in f64 on random networks and inputs.
//!
//! Bound: the f32 analytic gradient must match the f64 finite difference to a relative
//! error (L2 over the compared entries) below 1e-4: f32 rounding over 128-term sums is
//! ~1e-6 relative, while a wrong sign, slope or missing term is O(1).

use firmware::mlp::{Mlp, Trace};
use firmware::pod::F32Pod;
use firmware::rng::FirmwareRng;

const REL_TOL: f64 = 1e-4;

/// Reference forward pass in f64 over the flat parameter layout of `Mlp`.
fn forward_f64(params: &[f64], widths: &[usize], x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    let mut at = 0;
    for (k, pair) in widths.windows(2).enumerate() {
        let (i, o) = (pair[0], pair[1]);
        let (w, b) = (&params[at..at + i * o], &params[at + i * o..at + i * o + o]);
        at += i * o + o;
        let mut y: Vec<f64> =
            (0..o).map(|r| b[r] + (0..i).map(|c| w[r * i + c] * h[c]).sum::<f64>()).collect();
        if k + 2 < widths.len() {
            y.iter_mut().for_each(|v| *v = if *v > 0.0 { *v } else { 0.01 * *v });
        }
        h = y;
    }
    assert_eq!(at, params.len());
    h
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    let den: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    num / (den + 1e-12)
}

fn check<const I: usize, const H: usize, const O: usize, const M: usize>(seed: u64) {
    let widths: Vec<usize> = [I].into_iter().chain([H; 8].into_iter().take(M + 1)).chain([O]).collect();
    let mut rng = FirmwareRng::seed_from_u64(seed);
    let mut flat = vec![0.0f32; <Mlp<I, H, O, M> as F32Pod>::LEN];
    flat.iter_mut().for_each(|v| *v = 0.3 * rng.uniform_symmetric());
    let net = Mlp::<I, H, O, M>::from_flat(&flat).unwrap();
    let x: [f32; I] = core::array::from_fn(|_| 2.0 * rng.uniform_symmetric());
    let dy: [f32; O] = core::array::from_fn(|_| rng.uniform_symmetric());

    let mut trace = Trace::<H, M>::default();
    let mut y = [0.0f32; O];
    net.forward(&x, &mut trace, &mut y);
    let mut dx = [0.0f32; I];
    net.input_gradient(&trace, &dy, &mut dx);
    let mut grad_flat = vec![0.0f32; flat.len()];
    let mut dx2 = [0.0f32; I];
    net.accumulate_grad(&x, &trace, &dy, Mlp::from_flat_mut(&mut grad_flat).unwrap(), &mut dx2);
    assert_eq!(dx, dx2, "input gradient is the same from both entry points");

    let p64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let x64: Vec<f64> = x.iter().map(|v| *v as f64).collect();
    let dy64: Vec<f64> = dy.iter().map(|v| *v as f64).collect();
    let loss =
        |p: &[f64], x: &[f64]| forward_f64(p, &widths, x).iter().zip(&dy64).map(|(a, b)| a * b).sum::<f64>();
    let y64 = forward_f64(&p64, &widths, &x64);
    assert!(rel_err(&y.map(|v| v as f64), &y64) < 1e-5, "forward pass");

    let h = 1e-6;
    let fd_x: Vec<f64> = (0..I)
        .map(|i| {
            let (mut a, mut b) = (x64.clone(), x64.clone());
            a[i] += h;
            b[i] -= h;
            (loss(&p64, &a) - loss(&p64, &b)) / (2.0 * h)
        })
        .collect();
    let e = rel_err(&dx.map(|v| v as f64), &fd_x);
    assert!(e < REL_TOL, "input gradient relative error {e:e} (seed {seed})");

    // Every parameter of small nets; an even sample of 400 of large ones.
    let stride = (flat.len() / 400).max(1);
    let picked: Vec<usize> = (0..flat.len()).step_by(stride).collect();
    let fd_p: Vec<f64> = picked
        .iter()
        .map(|&k| {
            let (mut a, mut b) = (p64.clone(), p64.clone());
            a[k] += h;
            b[k] -= h;
            (loss(&a, &x64) - loss(&b, &x64)) / (2.0 * h)
        })
        .collect();
    let an_p: Vec<f64> = picked.iter().map(|&k| grad_flat[k] as f64).collect();
    let e = rel_err(&an_p, &fd_p);
    assert!(e < REL_TOL, "parameter gradient relative error {e:e} (seed {seed})");
}

#[test]
fn small_network_gradients_match_finite_differences() {
    for seed in 0..20 {
        check::<5, 7, 3, 2>(seed);
    }
}

#[test]
fn victim_shaped_network_gradients_match_finite_differences() {
    for seed in 0..3 {
        check::<34, 128, 12, 1>(100 + seed);
    }
}

#[test]
fn mask_shaped_network_gradients_match_finite_differences() {
    for seed in 0..3 {
        check::<34, 64, 34, 2>(200 + seed);
    }
}

#[test]
fn parameter_gradients_accumulate_over_a_batch() {
    let mut rng = FirmwareRng::seed_from_u64(9);
    let mut flat = vec![0.0f32; <Mlp<5, 7, 3, 1> as F32Pod>::LEN];
    flat.iter_mut().for_each(|v| *v = rng.uniform_symmetric());
    let net = Mlp::<5, 7, 3, 1>::from_flat(&flat).unwrap();
    let samples: Vec<([f32; 5], [f32; 3])> = (0..4)
        .map(|_| {
            (
                core::array::from_fn(|_| rng.uniform_symmetric()),
                core::array::from_fn(|_| rng.uniform_symmetric()),
            )
        })
        .collect();
    let mut batch = vec![0.0f32; flat.len()];
    let mut sum = vec![0.0f64; flat.len()];
    for (x, dy) in &samples {
        let mut t = Trace::default();
        net.forward(x, &mut t, &mut [0.0; 3]);
        net.accumulate_grad(x, &t, dy, Mlp::from_flat_mut(&mut batch).unwrap(), &mut [0.0; 5]);
        let mut single = vec![0.0f32; flat.len()];
        net.accumulate_grad(x, &t, dy, Mlp::from_flat_mut(&mut single).unwrap(), &mut [0.0; 5]);
        sum.iter_mut().zip(&single).for_each(|(s, v)| *s += *v as f64);
    }
    let b64: Vec<f64> = batch.iter().map(|v| *v as f64).collect();
    assert!(rel_err(&b64, &sum) < 1e-6);
}
