//! Closed-loop properties of the three controllers on the nominal discrete plant.

mod common;

use exo_core::math::sgn;
use exo_core::prelude::*;
use nalgebra::Vector2;

const DT: f64 = 1e-3;

fn leg() -> LegParams {
    LegParams::paper_subject()
}

/// Runs `controller` on the nominal discrete plant from an initial error and returns the
/// sliding variables s(0..N) the controller reported.
fn sliding_path(
    mut controller: AnyController,
    steps: usize,
    initial_error: [f64; 4],
) -> Vec<Vector2<f64>> {
    let model = DiscreteModel::new(leg(), DT).unwrap();
    let reference = common::gait_reference(steps, DT);
    let r0 = reference[0].to_array();
    let mut x = State::from_array(core::array::from_fn(|i| r0[i] - initial_error[i]));
    let mut s = Vec::with_capacity(steps);
    for k in 0..steps {
        let out = controller.step(&x, &reference[k], &reference[k + 1]);
        s.push(out.s);
        x = model.step(&x, &out.tau);
    }
    s
}

fn assert_law(s: &[Vector2<f64>], law: impl Fn(&Vector2<f64>) -> Vector2<f64>, what: &str) {
    for k in 0..s.len() - 1 {
        let want = law(&s[k]);
        let err = (s[k + 1] - want).amax();
        assert!(
            err < 1e-9 * (1.0 + s[k].amax()),
            "{what}: step {k}: s(k+1) = {} want {want}",
            s[k + 1]
        );
    }
}

const E0: [f64; 4] = [0.02, 0.0529, -0.1, 0.3];

#[test]
fn csmc_obeys_gao_reaching_law() {
    let p = CsmcParams::default();
    let c = ControllerConfig::Csmc(p).build(leg(), DT).unwrap();
    let s = sliding_path(c, 1500, E0);
    assert_law(
        &s,
        |s| Vector2::from_fn(|i, _| (1.0 - p.q_c[i] * DT) * s[i] - p.eps[i] * DT * sgn(s[i])),
        "csmc",
    );
}

#[test]
fn consistent_ftsmc_obeys_gao_reaching_law() {
    let p = FtsmcParams::default();
    let c = ControllerConfig::Ftsmc(p).build(leg(), DT).unwrap();
    let s = sliding_path(c, 1500, E0);
    assert_law(
        &s,
        |s| Vector2::from_fn(|i, _| (1.0 - p.q_c[i] * DT) * s[i] - p.eps[i] * DT * sgn(s[i])),
        "ftsmc",
    );
}

#[test]
fn literal_ftsmc_is_anti_stable() {
    // errata item 12: eq. (51) as printed adds +c2|s|^α sgn s to Gao's law (and leaves
    // the surface's own terminal term at k+1 uncompensated), so |s| grows.
    let p = FtsmcParams {
        law: FtsmcLaw::Literal,
        ..Default::default()
    };
    let c = ControllerConfig::Ftsmc(p).build(leg(), DT).unwrap();
    let s = sliding_path(c, 200, E0);
    assert!(
        s[199].amax() > 10.0 * s[0].amax(),
        "|s| should grow: {} -> {}",
        s[0],
        s[199]
    );
    assert!(s.windows(2).skip(5).all(|w| w[1].amax() > w[0].amax()));
}

#[test]
fn afoftsmc_obeys_reaching_law_19() {
    for memory in [1, 100, 3000] {
        let p = AfoftsmcParams {
            memory,
            ..Default::default()
        };
        let reference = Afoftsmc::new(p, leg(), DT).unwrap();
        let c = ControllerConfig::Afoftsmc(p).build(leg(), DT).unwrap();
        let s = sliding_path(c, 1500, E0);
        assert_law(&s, |s| reference.reaching_law(s), "afoftsmc");
    }
}

#[test]
fn afoftsmc_obeys_reaching_law_19_with_active_adaptation() {
    // ε = 1, m = 1: P is far from 0 and σ, δ, α all shape s(k+1). The law is written out
    // here, independently of `Afoftsmc::reaching_law`.
    let p = AfoftsmcParams {
        eps: 1.0,
        m: 1.0,
        sigma: [0.6, 30.0],
        ..Default::default()
    };
    let c = ControllerConfig::Afoftsmc(p).build(leg(), DT).unwrap();
    let s = sliding_path(c, 1500, E0);
    assert_law(
        &s,
        |s| {
            Vector2::from_fn(|i, _| {
                let pi = 1.0 - (-(s[i] / p.eps).powi(2)).exp();
                let q = 1.0 - p.sigma[i] * DT;
                pi * q * s[i]
                    - DT * pi * p.delta * s[i].abs() * s[i].abs().powf(p.alpha) * sgn(s[i])
            })
        },
        "afoftsmc eps=1",
    );
    // The adaptation really acts: |s| shrinks by far more than dead-beat rounding.
    assert!(s[0].amax() > 0.1 && s[50].amax() < 0.5 * s[0].amax());
}

#[test]
fn afoftsmc_current_step_variant_differs_by_fractional_increment() {
    // With D^λ at k the nominal closed loop obeys (19) plus c2 (D(k+1) − D(k)); D is
    // rebuilt here from the error series by the direct GL sum.
    let p = AfoftsmcParams {
        fractional_at: FractionalAt::Current,
        memory: 50,
        ..Default::default()
    };
    let law = Afoftsmc::new(p, leg(), DT).unwrap();
    let mut c = ControllerConfig::Afoftsmc(p).build(leg(), DT).unwrap();
    let model = DiscreteModel::new(leg(), DT).unwrap();
    let steps = 300;
    let reference = common::gait_reference(steps, DT);
    let r0 = reference[0].to_array();
    let mut x = State::from_array(core::array::from_fn(|i| r0[i] - E0[i]));
    let (mut s, mut phi) = (Vec::new(), Vec::new());
    for k in 0..steps {
        let e1 = reference[k].q - x.q;
        phi.push(e1.map(|e| exo_core::math::spow(e, p.beta)));
        let out = c.step(&x, &reference[k], &reference[k + 1]);
        s.push(out.s);
        x = model.step(&x, &out.tau);
    }
    let w = exo_core::fractional::gl_weights(p.lambda, p.memory).unwrap();
    let d = |k: usize| -> Vector2<f64> {
        (0..=p.memory.min(k))
            .map(|j| phi[k - j] * w[j])
            .sum::<Vector2<f64>>()
            * DT.powf(-p.lambda)
    };
    let mut largest: f64 = 0.0;
    for k in 0..steps - 1 {
        let increment = (d(k + 1) - d(k)).component_mul(&Vector2::from(p.c2));
        let want = law.reaching_law(&s[k]) + increment;
        assert!(
            (s[k + 1] - want).amax() < 1e-9,
            "step {k}: {} vs {want}",
            s[k + 1]
        );
        largest = largest.max(increment.amax());
    }
    assert!(
        largest > 1e-4,
        "the increment must be visible, got {largest}"
    );
}

#[test]
fn zero_initial_error_stays_near_zero() {
    // On the nominal discrete plant with s(0) = 0, CSMC and FTSMC keep |s| ≤ ε T, and the
    // position error is driven only by the Euler position update's reference residual
    // r = q_d(k+1) − q_d(k) − T q̇_d(k) ≈ T² q̈_d / 2, so e1 = (1 − cT) e1 + T s + r gives
    // |e1| ≤ ε T / c + T max|q̈_d| / (2c).
    let acc = common::max_reference_acceleration();
    let model = DiscreteModel::new(leg(), DT).unwrap();
    let steps = 3000;
    let reference = common::gait_reference(steps, DT);
    for cfg in common::paper_controllers() {
        let (c, eps) = match &cfg {
            ControllerConfig::Csmc(p) => (p.c, p.eps),
            ControllerConfig::Ftsmc(p) => (p.c1, p.eps),
            // AFOFTSMC's surface integrates the residual as well; its bound is stated
            // in tracking terms: within 1e-3 rad (0.06°).
            ControllerConfig::Afoftsmc(_) => ([f64::INFINITY; 2], [0.0; 2]),
        };
        let mut ctrl = cfg.build(leg(), DT).unwrap();
        let mut x = reference[0];
        let mut worst = [0.0f64; 2];
        for k in 0..steps {
            let out = ctrl.step(&x, &reference[k], &reference[k + 1]);
            x = model.step(&x, &out.tau);
            let e = reference[k + 1].q - x.q;
            worst = [worst[0].max(e[0].abs()), worst[1].max(e[1].abs())];
        }
        for j in 0..2 {
            let bound = if c[j].is_finite() {
                1.05 * (eps[j] * DT / c[j] + DT * acc[j] / (2.0 * c[j]))
            } else {
                1e-3
            };
            assert!(
                worst[j] <= bound,
                "{}: joint {j} max error {} > bound {bound}",
                cfg.name(),
                worst[j]
            );
        }
    }
}

#[test]
fn reset_restores_the_initial_behaviour() {
    let reference = common::gait_reference(50, DT);
    let mut x = reference[0];
    x.q[1] -= 0.05;
    for cfg in common::paper_controllers() {
        let mut c = cfg.build(leg(), DT).unwrap();
        let first = c.step(&x, &reference[0], &reference[1]);
        for k in 1..40 {
            c.step(&x, &reference[k], &reference[k + 1]);
        }
        c.reset();
        assert_eq!(
            c.step(&x, &reference[0], &reference[1]),
            first,
            "{}",
            cfg.name()
        );
    }
}
