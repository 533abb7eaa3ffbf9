//! The sum-of-exponentials GL operator against the exact finite-memory GL sum.
//!
//! Error measure: `|D̂ − D| / (h^(−λ) Σ_j |w_j x(k−j)|)`, the error relative to the
//! sum's own magnitude (for a positive input and λ < 0 it is `|D̂ − D| / |D|`). It is
//! checked at every sample of every run, through the filling of the window, the first
//! samples leaving at lag `L + 1` and at least one restart of the shadow states.
//!
//! The long runs (`L` up to 10⁶) use inputs made of a constant and sinusoids, for which
//! the exact sum at every step is `Re Σ_q a_q e^(iω_q k) P_q(min(k, L))` with prefix sums
//! `P_q(n) = Σ_{j≤n} w_j e^(−iω_q j)`, computed once in O(L). The grid of orders at
//! `L = 10⁶` takes about two seconds (the workspace optimises exo-core in test builds).

use exo_core::fractional::{GlOperator, SoeOperator, gl_weights};
use proptest::prelude::*;

/// The orders the issue names: both sides of −1, the paper's −1.7, and differentiators.
const ORDERS: [f64; 6] = [-1.9, -1.7, -1.0, -0.5, 0.3, 0.9];
const H: f64 = 1e-3;

/// Neumaier-compensated sum, for the references.
#[derive(Default, Clone, Copy)]
struct Sum {
    s: f64,
    c: f64,
}

impl Sum {
    fn add(&mut self, x: f64) {
        let t = self.s + x;
        if self.s.abs() >= x.abs() {
            self.c += (self.s - t) + x;
        } else {
            self.c += (x - t) + self.s;
        }
        self.s = t;
    }
    fn get(&self) -> f64 {
        self.s + self.c
    }
}

#[test]
fn weights_match_over_orders_and_memories() {
    // Relative weight error on a dense sample of lags (all of the first 1000 beyond the
    // window, 300 per decade after): the rule's error varies smoothly in ln j.
    let mut worst = 0.0f64;
    for &lambda in &[
        -1.999, -1.99, -1.9, -1.7, -1.5, -1.01, -1.0, -0.999, -0.9, -0.5, -1e-9, 0.0, 1e-9, 0.3,
        0.5, 0.9, 0.999,
    ] {
        let longest: &[usize] = if lambda == -1.7 || lambda == 0.999 {
            &[10_000_000]
        } else {
            &[]
        };
        for &memory in [40usize, 100, 1000, 10_000, 1_000_000]
            .iter()
            .chain(longest)
        {
            let op = SoeOperator::<1>::new(lambda, memory, H).unwrap();
            let w = gl_weights(lambda, memory).unwrap();
            let n0 = op.window();
            let mut lags: Vec<usize> = (0..n0 + 1000).filter(|&j| j <= memory).collect();
            let decades = (memory as f64 / n0 as f64).log10();
            let count = (300.0 * decades) as usize;
            lags.extend((0..=count).map(|i| {
                (n0 as f64 * 10f64.powf(decades * i as f64 / count as f64)).round() as usize
            }));
            lags.push(memory);
            for j in lags.into_iter().filter(|&j| j <= memory) {
                let err = (op.weight(j) - w[j]).abs();
                let rel = if w[j] == 0.0 { err } else { err / w[j].abs() };
                worst = worst.max(rel);
                assert!(
                    rel < 2e-9,
                    "λ={lambda} L={memory} j={j}: {} vs {} ({rel:e})",
                    op.weight(j),
                    w[j]
                );
            }
            assert_eq!(op.weight(memory + 1), 0.0);
            // One node per step h ≥ 0.35 of ln t over [10⁻³/L, 36/n₀].
            let bound = 1.0 + (36e3 * memory as f64 / n0 as f64).ln() / 0.35;
            assert!(
                op.exponentials() as f64 <= bound,
                "λ={lambda} L={memory}: {}",
                op.exponentials()
            );
        }
    }
    println!("worst relative weight error: {worst:e}");
    for memory in [100, 1000, 1_000_000] {
        let m = SoeOperator::<1>::new(-1.7, memory, H)
            .unwrap()
            .exponentials();
        println!("λ=-1.7 L={memory}: {m} exponentials");
    }
}

#[test]
fn every_weight_matches_for_the_paper_order() {
    let op = SoeOperator::<2>::new(-1.7, 50_000, H).unwrap();
    let e = op.max_weight_error();
    assert!(e < 1e-9, "{e}");
}

/// SOE against the direct sum on sign-changing inputs, every sample, two channels.
fn check_against_direct(lambda: f64, memory: usize, steps: usize, seed: u64) -> f64 {
    let w = gl_weights(lambda, memory).unwrap();
    let scale = H.powf(-lambda);
    let mut op = SoeOperator::<2>::new(lambda, memory, H).unwrap();
    // A deterministic mix of a slow wave, a fast wave and pseudo-random steps.
    let mut state = seed;
    let mut noise = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let xs: Vec<[f64; 2]> = (0..steps)
        .map(|k| {
            let t = k as f64;
            [
                (0.004 * t).sin() + 0.3 * (0.7 * t).cos() + 0.2 * noise(),
                0.5 - (0.011 * t + 1.0).cos() + 0.1 * noise(),
            ]
        })
        .collect();
    let mut worst = 0.0f64;
    for k in 0..steps {
        let v = op.push(xs[k]);
        for c in 0..2 {
            // Plain sums: their rounding (~1e-16 √L of the magnitude) is far below the bound.
            let (mut d, mut mag) = (0.0, 0.0);
            for j in 0..=memory.min(k) {
                let term = w[j] * xs[k - j][c];
                d += term;
                mag += term.abs();
            }
            let rel = (v[c] - scale * d).abs() / (scale * mag);
            worst = worst.max(rel);
            assert!(rel < 1e-8, "λ={lambda} L={memory} k={k} c={c}: rel {rel:e}");
        }
    }
    worst
}

#[test]
fn every_sample_matches_the_direct_sum() {
    for &lambda in &ORDERS {
        for (memory, steps) in [(100usize, 500usize), (1000, 2300)] {
            check_against_direct(lambda, memory, steps, 7);
        }
    }
}

/// SOE against the closed-form reference on a positive input, every sample; returns the
/// worst relative error.
fn check_long(lambda: f64, memory: usize, steps: usize) -> f64 {
    let w = gl_weights(lambda, memory).unwrap();
    let scale = H.powf(-lambda);
    // x(i) = a0 + Σ a_q cos(ω_q i + φ_q) > 0.
    let a0 = 1.5;
    let waves = [(1.0, 0.002, 0.3), (0.4, 0.9, 1.0)];
    let x = |i: usize| {
        a0 + waves
            .iter()
            .map(|&(a, om, ph)| a * (om * i as f64 + ph).cos())
            .sum::<f64>()
    };
    // Prefix sums P_0(n) = Σ w_j and P_q(n) = Σ w_j e^(−iω_q j).
    let mut p0 = Vec::with_capacity(memory + 1);
    let mut pq: Vec<Vec<(f64, f64)>> = vec![Vec::with_capacity(memory + 1); waves.len()];
    let mut s0 = Sum::default();
    let mut sq = vec![(Sum::default(), Sum::default()); waves.len()];
    for (j, &wj) in w.iter().enumerate() {
        s0.add(wj);
        p0.push(s0.get());
        for (q, &(_, om, _)) in waves.iter().enumerate() {
            let arg = om * j as f64;
            sq[q].0.add(wj * arg.cos());
            sq[q].1.add(-wj * arg.sin());
            pq[q].push((sq[q].0.get(), sq[q].1.get()));
        }
    }
    let mut op = SoeOperator::<1>::new(lambda, memory, H).unwrap();
    let mut worst = 0.0f64;
    for k in 0..steps {
        let v = op.push([x(k)])[0];
        let n = k.min(memory);
        let mut d = a0 * p0[n];
        for (q, &(a, om, ph)) in waves.iter().enumerate() {
            // Re[e^(i(ω k + φ)) (P_re + i P_im)]
            let arg = om * k as f64 + ph;
            let (re, im) = pq[q][n];
            d += a * (arg.cos() * re - arg.sin() * im);
        }
        // Σ|w_j| x(k−j): D itself for λ ≤ 0; 2 x(k) − D for 0 < λ < 1 (w_j < 0, j ≥ 1).
        let mag = if lambda > 0.0 { 2.0 * x(k) - d } else { d };
        let rel = (v - scale * d).abs() / (scale * mag);
        worst = worst.max(rel);
        assert!(rel < 1e-8, "λ={lambda} L={memory} k={k}: rel {rel:e}");
    }
    worst
}

#[test]
fn long_memory_every_sample() {
    // Past L + 1 (removal), through one restart of the shadow states.
    for &lambda in &ORDERS {
        check_long(lambda, 5_000, 11_000);
    }
}

#[test]
fn million_sample_memory_every_order() {
    for &lambda in &ORDERS {
        for memory in [100_000usize, 1_000_000] {
            let steps = memory + memory / 10 + 1000;
            let worst = check_long(lambda, memory, steps);
            let m = SoeOperator::<1>::new(lambda, memory, H)
                .unwrap()
                .exponentials();
            println!("λ={lambda} L={memory}: {m} exponentials, worst relative error {worst:e}");
        }
    }
}

#[test]
fn error_does_not_grow_over_many_memory_lengths() {
    // Twenty restarts of the shadow states with a sign-changing input.
    let worst = check_against_direct(-1.7, 300, 6300, 11);
    assert!(worst < 1e-9, "{worst:e}");
}

proptest! {
    // Fewer cases than the default 256: each case runs hundreds of steps.
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn replace_latest_equals_fresh_push(
        lambda in -1.99f64..0.99,
        memory in 1usize..400,
        xs in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 1..600),
    ) {
        let mut a = SoeOperator::<2>::new(lambda, memory, 1e-2).unwrap();
        let mut b = a.clone();
        for &(wrong, right) in &xs {
            a.push([wrong, -wrong]);
            let va = a.replace_latest([right, 2.0 * right]);
            let vb = b.push([right, 2.0 * right]);
            for c in 0..2 {
                prop_assert!((va[c] - vb[c]).abs() <= 1e-9 * (1.0 + vb[c].abs()));
            }
        }
    }

    #[test]
    fn is_linear_and_resets(
        lambda in -1.99f64..0.99,
        memory in 1usize..400,
        a in -3.0f64..3.0,
        xs in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 1..500),
    ) {
        let mut op = SoeOperator::<3>::new(lambda, memory, 1e-2).unwrap();
        let mut first = None;
        for &(x, y) in &xs {
            let v = op.push([x, y, a * x + y]);
            first.get_or_insert(v);
            prop_assert!((v[2] - (a * v[0] + v[1])).abs() <= 1e-9 * (1.0 + v[2].abs()));
        }
        op.reset();
        prop_assert_eq!(op.value(), [0.0; 3]);
        prop_assert_eq!(Some(op.push([xs[0].0, xs[0].1, a * xs[0].0 + xs[0].1])), first);
    }

    #[test]
    fn matches_exact_operator_on_short_memories(
        lambda in -1.99f64..0.99,
        memory in 1usize..200,
        xs in prop::collection::vec(-1.0f64..1.0, 1..500),
    ) {
        let mut soe = SoeOperator::<1>::new(lambda, memory, 1e-2).unwrap();
        let mut gl = GlOperator::<1>::new(lambda, memory, 1e-2).unwrap();
        let w = gl_weights(lambda, memory).unwrap();
        for k in 0..xs.len() {
            let (a, b) = (soe.push([xs[k]])[0], gl.push([xs[k]])[0]);
            let mag: f64 = (0..=memory.min(k)).map(|j| (w[j] * xs[k - j]).abs()).sum::<f64>()
                * 1e-2f64.powf(-lambda);
            prop_assert!((a - b).abs() <= 1e-8 * mag + 1e-300, "k={} {} vs {}", k, a, b);
        }
    }
}

/// The number of exponentials is the kernel's cost per step; the step rule in `ln t` is
/// chosen as the largest that keeps the weights accurate. These counts are the ones
/// BENCHMARKS.md shows (`--test soe -- --nocapture` prints them): a change to the rule
/// that keeps the accuracy but costs more exponentials must be a deliberate one.
#[test]
fn exponential_counts_are_the_documented_ones() {
    let documented = [
        (-1.9, 100_000, 42),
        (-1.9, 1_000_000, 47),
        (-1.7, 100, 26),
        (-1.7, 1000, 31),
        (-1.7, 100_000, 42),
        (-1.7, 1_000_000, 47),
        (-1.0, 100_000, 0),
        (-0.5, 100_000, 44),
        (-0.5, 1_000_000, 49),
        (0.3, 100_000, 48),
        (0.3, 1_000_000, 54),
        (0.9, 100_000, 53),
        (0.9, 1_000_000, 59),
    ];
    for (lambda, memory, count) in documented {
        let op = SoeOperator::<1>::new(lambda, memory, H).unwrap();
        assert_eq!(op.exponentials(), count, "λ={lambda} L={memory}");
    }
}

/// `value` is what the latest `push` returned, and `max_weight_error` is the worst
/// relative error of the compressed weights, recomputed here from `weight` and the exact
/// GL weights (0 with no compressed lag).
#[test]
fn value_and_weight_error_report_the_operator() {
    let mut op = SoeOperator::<2>::new(-0.7, 500, H).unwrap();
    let mut last = [0.0; 2];
    for k in 0..600 {
        last = op.push([k as f64 * 1e-3, 1.0]);
    }
    assert!(last[0] != 0.0 && last[1] != 0.0);
    assert_eq!(op.value(), last);
    let n0 = exo_core::fractional::DEFAULT_SOE_WINDOW;
    for (lambda, memory) in [(-0.7, 500), (0.3, 2000), (-1.7, n0), (-0.7, n0 + 1)] {
        let op = SoeOperator::<1>::new(lambda, memory, H).unwrap();
        let w = gl_weights(lambda, memory).unwrap();
        let want = (op.window()..=memory)
            .map(|j| (op.weight(j) - w[j]).abs() / w[j].abs())
            .fold(0.0, f64::max);
        println!("λ={lambda} L={memory}: {want:e}");
        assert!(want > 0.0, "λ={lambda} L={memory}");
        assert_eq!(op.max_weight_error(), want, "λ={lambda} L={memory}");
    }
    let short = SoeOperator::<1>::new(-0.7, n0 - 1, H).unwrap();
    assert_eq!(short.max_weight_error(), 0.0);
}
