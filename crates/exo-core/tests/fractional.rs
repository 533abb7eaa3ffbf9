//! The Grünwald–Letnikov operator against closed forms and the direct sum.

use exo_core::fractional::{GlOperator, gl_weights};
use proptest::prelude::*;

/// Direct O(k·L) evaluation of eq. (13) with zero history before sample 0.
fn direct(xs: &[f64], k: usize, lambda: f64, memory: usize, h: f64) -> f64 {
    let w = gl_weights(lambda, memory).unwrap();
    let mut acc = 0.0;
    for j in 0..=memory.min(k) {
        acc += w[j] * xs[k - j];
    }
    acc * h.powf(-lambda)
}

#[test]
fn weight_sum_matches_gamma_identity_eq14() {
    for lambda in [-1.7, -0.5, 0.3, 0.5, 0.9, 1.5] {
        for memory in [1usize, 5, 40, 150] {
            let sum: f64 = gl_weights(lambda, memory).unwrap().iter().sum();
            let closed = libm::tgamma(memory as f64 + 1.0 - lambda)
                / (libm::tgamma(1.0 - lambda) * libm::tgamma(memory as f64 + 1.0));
            assert!(
                (sum - closed).abs() <= 1e-11 * closed.abs().max(1.0),
                "λ={lambda} L={memory}: {sum} vs {closed}"
            );
        }
    }
}

#[test]
fn power_law_matches_closed_form() {
    // D^λ t^p = Γ(p+1)/Γ(p+1−λ) t^(p−λ); GL is first order in h, so the relative error
    // must be small and halve with h.
    for &(lambda, p) in &[
        (-1.7, 1.0),
        (-0.5, 2.0),
        (0.5, 2.0),
        (0.7, 1.5),
        (-1.0, 0.5),
    ] {
        let exact = libm::tgamma(p + 1.0) / libm::tgamma(p + 1.0 - lambda);
        let rel_err = |h: f64| {
            let n = (1.0 / h).round() as usize;
            let mut op = GlOperator::<1>::new(lambda, n, h).unwrap();
            let mut v = 0.0;
            for k in 0..=n {
                v = op.push([(k as f64 * h).powf(p)])[0];
            }
            (v - exact).abs() / exact.abs()
        };
        let (e1, e2) = (rel_err(1e-3), rel_err(5e-4));
        assert!(e1 < 5e-3, "λ={lambda} p={p}: rel err {e1}");
        let ratio = e1 / e2;
        assert!(
            (1.6..2.4).contains(&ratio),
            "λ={lambda} p={p}: ratio {ratio}"
        );
    }
}

#[test]
fn every_sample_equals_direct_sum_after_many_wraps() {
    let (lambda, memory, h) = (-1.7, 37, 1e-3);
    let xs: Vec<f64> = (0..2000)
        .map(|k| (0.013 * k as f64).sin() + 0.1 * (k % 7) as f64)
        .collect();
    let mut op = GlOperator::<2>::new(lambda, memory, h).unwrap();
    for k in 0..xs.len() {
        let v = op.push([xs[k], 2.0 * xs[k]]);
        let d = direct(&xs, k, lambda, memory, h);
        assert!(
            (v[0] - d).abs() <= 1e-12 * d.abs().max(1e-6),
            "k={k}: {} vs {d}",
            v[0]
        );
        assert!((v[1] - 2.0 * d).abs() <= 2e-12 * d.abs().max(1e-6));
    }
}

proptest! {
    #[test]
    fn ring_equals_direct_sum(
        lambda in -2.0f64..1.0,
        memory in 1usize..60,
        xs in prop::collection::vec(-1.0f64..1.0, 1..300),
    ) {
        let h = 1e-2;
        let mut op = GlOperator::<1>::new(lambda, memory, h).unwrap();
        for k in 0..xs.len() {
            let v = op.push([xs[k]])[0];
            let d = direct(&xs, k, lambda, memory, h);
            prop_assert!((v - d).abs() <= 1e-10 * (1.0 + d.abs()));
        }
    }

    #[test]
    fn operator_is_linear(
        lambda in -2.0f64..1.0,
        memory in 1usize..40,
        a in -3.0f64..3.0,
        b in -3.0f64..3.0,
        xs in prop::collection::vec(-1.0f64..1.0, 80),
        ys in prop::collection::vec(-1.0f64..1.0, 80),
    ) {
        let h = 1e-2;
        let mut op = GlOperator::<3>::new(lambda, memory, h).unwrap();
        for k in 0..xs.len() {
            let v = op.push([xs[k], ys[k], a * xs[k] + b * ys[k]]);
            prop_assert!((v[2] - (a * v[0] + b * v[1])).abs() <= 1e-9 * (1.0 + v[2].abs()));
        }
    }
}

proptest! {
    /// The two-channel SIMD path with `replace_latest` interleaved, against the direct sum,
    /// for memories on both sides of the 8-lane chunking.
    #[test]
    fn two_channels_with_replacements_equal_direct_sum(
        lambda in -2.0f64..1.0,
        memory in 1usize..80,
        xs in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 1..200),
    ) {
        let h = 1e-2;
        let mut op = GlOperator::<2>::new(lambda, memory, h).unwrap();
        let hip: Vec<f64> = xs.iter().map(|t| t.0).collect();
        let knee: Vec<f64> = xs.iter().map(|t| t.1).collect();
        for k in 0..xs.len() {
            // Push a wrong value first, then correct it, as AFOFTSMC does.
            op.push([xs[k].2, -xs[k].2]);
            let v = op.replace_latest([hip[k], knee[k]]);
            let d = [direct(&hip, k, lambda, memory, h), direct(&knee, k, lambda, memory, h)];
            for c in 0..2 {
                prop_assert!((v[c] - d[c]).abs() <= 1e-10 * (1.0 + d[c].abs()), "c={c} k={k}");
            }
            prop_assert_eq!(op.window(0)[0], hip[k]);
            prop_assert_eq!(op.window(1)[memory.min(k)], knee[k - memory.min(k)]);
        }
    }
}
