//! Checks the learners' tests share: a checkpoint codec refuses corrupt and truncated bytes,
//! an analytic gradient matches central finite differences of its loss, and a curve row
//! writes one CSV line with every column.

use std::path::Path;

use crate::ppo::PpoError;

/// `decode` refuses `bytes` (a checkpoint) with any of several bytes flipped, and cut short.
pub(crate) fn assert_corruption_refused<T>(
    bytes: &[u8],
    decode: impl Fn(&[u8], &Path) -> Result<T, PpoError>,
) {
    for i in [0, 9, 100, bytes.len() / 2, bytes.len() - 1] {
        let mut b = bytes.to_vec();
        b[i] ^= 0x10;
        assert!(decode(&b, Path::new("x")).is_err(), "flip at {i}");
    }
    for n in [0, 3, 12, bytes.len() - 1] {
        assert!(decode(&bytes[..n], Path::new("x")).is_err(), "truncated to {n}");
    }
}

/// At each parameter index of `picks`, the central difference (step 2e-3) of `loss` around
/// `model` matches the analytic gradient `grad` within 2e-3 + 3 %, and at least 7 of the
/// analytic values are not ~0. `flat_mut` gives a model's parameters.
pub(crate) fn assert_gradient_matches<M: Clone>(
    model: &M,
    flat_mut: impl Fn(&mut M) -> &mut [f32],
    (grad, picks): (&[f32], &[usize]),
    loss: impl Fn(&M) -> f64,
) {
    let mut nonzero = 0;
    for &k in picks {
        let h = 2e-3f32;
        let (mut p, mut q) = (model.clone(), model.clone());
        flat_mut(&mut p)[k] += h;
        flat_mut(&mut q)[k] -= h;
        let fd = (loss(&p) - loss(&q)) / (2.0 * h as f64);
        let an = grad[k] as f64;
        assert!((fd - an).abs() <= 2e-3 + 0.03 * an.abs(), "param {k}: fd {fd} vs analytic {an}");
        nonzero += usize::from(an.abs() > 1e-5);
    }
    assert!(nonzero >= 7, "too many zero gradients: {nonzero}");
}

/// Checks that the CSV of the single row `row` (iteration 1, first column 0.5) is the
/// header and that row, with every column of the header.
pub(crate) fn assert_one_csv_row<R: crate::onpolicy::curves::CurveRow>(row: R) {
    let c = crate::onpolicy::curves::csv(&[row]);
    assert_eq!(c.lines().count(), 2);
    let line = c.lines().nth(1).unwrap();
    assert!(line.starts_with("1,0.5,"), "{line}");
    assert_eq!(line.split(',').count(), R::HEADER.split(',').count());
}
