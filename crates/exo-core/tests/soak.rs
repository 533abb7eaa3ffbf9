//! Soak: the gait looped for a long time under the paper's disturbance, every controller.
//!
//! CI runs `SOAK_STEPS_DEFAULT` (10^6) steps per controller. The full soak, 10^7 steps (about
//! 2.8 h of simulated walking), is
//! `EXO_SOAK_STEPS=10000000 cargo test --release -p exo-core --test soak -- --nocapture`.
//!
//! Checks: every state, torque and sliding variable finite; no heap allocation during
//! the loop; the error over the last stride no larger than over the second one (no slow
//! drift); AFOFTSMC's fractional term at the end equal to a direct GL sum over the
//! samples it should hold (after as many `push`/`replace_latest` pairs as steps); and a
//! standalone operator's ring equal to the direct sum after as many wraps.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use exo_core::fractional::{GlOperator, gl_weights};
use exo_core::math::spow;
use exo_core::prelude::*;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const SOAK_STEPS_DEFAULT: usize = 1_000_000;

fn soak_steps() -> usize {
    std::env::var("EXO_SOAK_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(SOAK_STEPS_DEFAULT)
}

#[test]
fn long_runs_stay_finite_bounded_and_allocation_free() {
    let steps = soak_steps();
    let dt = PAPER_DT;
    let stride = (1.2333 / dt) as usize;
    let leg = LegParams::paper_subject();
    let plant = PlantModel::new(PlantKind::default(), leg, dt).unwrap();
    for cfg in common::paper_controllers() {
        let mut ctrl = cfg.build(leg, dt).unwrap();
        let mut x = common::gait_sample(0.0).0;
        x.q[1] -= 0.0529;
        let (mut second, mut last) = ([0.0f64; 2], [0.0f64; 2]);
        // The last L+1 measured terminal samples |e1|^β sgn e1, newest at `recent[k % n]`,
        // to rebuild AFOFTSMC's fractional term by the direct sum after the soak.
        let p = AfoftsmcParams::default();
        let n = p.memory + 1;
        let mut recent = vec![[0.0f64; 2]; n];
        let w = gl_weights(p.lambda, p.memory).unwrap();
        let before = ALLOCATIONS.with(Cell::get);
        let mut r_now = common::gait_sample(0.0).0;
        for k in 0..steps {
            let r_next = common::gait_sample((k + 1) as f64 * dt).0;
            let out = ctrl.step(&x, &r_now, &r_next);
            assert!(
                out.tau.iter().chain(out.s.iter()).all(|v| v.is_finite()),
                "{}: non-finite output at step {k}",
                cfg.name()
            );
            let e = r_now.q - x.q;
            recent[k % n] = [spow(e[0], p.beta), spow(e[1], p.beta)];
            let window = if (stride..2 * stride).contains(&k) {
                Some(&mut second)
            } else if k + stride >= steps {
                Some(&mut last)
            } else {
                None
            };
            if let Some(w) = window {
                *w = [w[0].max(e[0].abs()), w[1].max(e[1].abs())];
            }
            let x_before = x;
            x = plant.step(&x, &(out.tau + Disturbance::PAPER.at(k, dt)));
            assert!(
                x.is_finite(),
                "{}: non-finite state at step {k}",
                cfg.name()
            );
            if k + 1 == steps {
                if let AnyController::Afoftsmc(a) = &ctrl {
                    // The controller's operator holds the measured samples up to k and,
                    // newest, its prediction of e1(k+1) = q_d(k+1) − q_k − T q̇_k — after
                    // `steps` pushes and as many `replace_latest` corrections.
                    let x_prev = x_before;
                    let pred = r_next.q - (x_prev.q + x_prev.qd * dt);
                    let direct: [f64; 2] = core::array::from_fn(|c| {
                        let mut acc = w[0] * spow(pred[c], p.beta);
                        for j in 1..=p.memory.min(k + 1) {
                            acc += w[j] * recent[(k + 1 - j) % n][c];
                        }
                        acc * dt.powf(-p.lambda)
                    });
                    let v = a.fractional().value();
                    for c in 0..2 {
                        assert!(
                            (v[c] - direct[c]).abs() <= 1e-10 * direct[c].abs().max(1e-12),
                            "GL drift: {} vs {}",
                            v[c],
                            direct[c]
                        );
                    }
                }
            }
            r_now = r_next;
        }
        assert_eq!(
            ALLOCATIONS.with(Cell::get) - before,
            0,
            "{} allocated",
            cfg.name()
        );
        println!(
            "{}: max |e| second stride {second:?}, last stride {last:?}",
            cfg.name()
        );
        for j in 0..2 {
            // Steady state: the last stride may not be worse than the second one (by more
            // than rounding of the bound itself); a drift or slow instability would be.
            assert!(
                last[j] <= second[j] * 1.01 + 1e-9,
                "{}: joint {j} error grew from {} to {}",
                cfg.name(),
                second[j],
                last[j]
            );
        }
    }
}

#[test]
fn ring_buffer_does_not_drift_over_many_wraps() {
    let steps = soak_steps();
    let (lambda, memory, h) = (-1.7, 100, PAPER_DT);
    let mut op = GlOperator::<2>::new(lambda, memory, h).unwrap();
    let sample = |k: usize| {
        let t = k as f64 * h;
        [(7.0 * t).sin() * 0.05, (3.0 * t).cos() * 0.02]
    };
    let mut v = [0.0; 2];
    for k in 0..steps {
        v = op.push(sample(k));
    }
    let w = gl_weights(lambda, memory).unwrap();
    let scale = h.powf(-lambda);
    for (c, value) in v.iter().enumerate() {
        let direct: f64 = (0..=memory)
            .map(|j| w[j] * sample(steps - 1 - j)[c])
            .sum::<f64>()
            * scale;
        assert!(
            (value - direct).abs() <= 1e-12 * direct.abs().max(1e-9),
            "{value} vs {direct}"
        );
    }
}
