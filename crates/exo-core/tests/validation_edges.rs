//! The edges of the safety and validation rules, found by mutation testing
//! (`scripts/mutants.sh`, `docs/testing.md`): each test fails for a mutant that
//! cargo-mutants showed surviving the rest of the suite.

mod common;

use exo_core::math::spow;
use exo_core::prelude::*;
use nalgebra::Vector2;

const DT: f64 = 1e-3;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

#[test]
fn exoskeleton_profile_is_the_documented_one() {
    let r = JointRange::EXOSKELETON;
    let deg = |v: f64| v.to_degrees();
    assert!(close(deg(r.min[0]), -40.0), "hip min {}", deg(r.min[0]));
    assert!(close(deg(r.min[1]), -120.0), "knee min {}", deg(r.min[1]));
    assert!(close(deg(r.max[0]), 120.0), "hip max {}", deg(r.max[0]));
    assert!(close(deg(r.max[1]), 10.0), "knee max {}", deg(r.max[1]));
    let a = ActuatorLimits::EXOSKELETON;
    assert_eq!(a.max_torque, [100.0, 100.0]);
    assert_eq!(a.max_rate, [1e4, 1e4]);
}

fn limited_afoftsmc() -> Limited<AnyController> {
    let inner = ControllerConfig::Afoftsmc(AfoftsmcParams::default())
        .build(LegParams::paper_subject(), DT)
        .unwrap();
    Limited::new(inner, ActuatorLimits::EXOSKELETON, DT).unwrap()
}

#[test]
fn reset_of_limited_forgets_the_previous_torque() {
    let x = State::from_array([0.0, 0.0, 0.0, 0.0]);
    let r = State::from_array([0.5, -0.5, 0.0, 0.0]);
    let mut used = limited_afoftsmc();
    for _ in 0..50 {
        used.step(&x, &r, &r);
    }
    assert_eq!(
        used.step(&x, &r, &r).tau.amax(),
        100.0,
        "saturated before reset"
    );
    used.reset();
    let mut fresh = limited_afoftsmc();
    let after = used.step(&x, &r, &r);
    let want = fresh.step(&x, &r, &r);
    assert_eq!(
        after.tau, want.tau,
        "a reset controller starts from zero torque"
    );
    // From zero torque the rate limit allows at most max_rate * T in the first step.
    assert!(after.tau.amax() <= 1e4 * DT + 1e-12);
}

/// Every two-joint parameter is checked in both joints, by the name of its field.
#[test]
fn each_joint_of_each_vector_parameter_is_validated() {
    type Case = (&'static str, f64, fn(&mut ControllerConfig, usize, f64));
    let csmc = ControllerConfig::Csmc(CsmcParams::default());
    let ftsmc = ControllerConfig::Ftsmc(FtsmcParams::default());
    let afo = ControllerConfig::Afoftsmc(AfoftsmcParams::default());
    let cases: [(ControllerConfig, &[Case]); 3] = [
        (
            csmc,
            &[
                ("c", 0.0, |c, j, v| {
                    if let ControllerConfig::Csmc(p) = c {
                        p.c[j] = v;
                    }
                }),
                ("q_c", 0.0, |c, j, v| {
                    if let ControllerConfig::Csmc(p) = c {
                        p.q_c[j] = v;
                    }
                }),
                ("eps", -1e-9, |c, j, v| {
                    if let ControllerConfig::Csmc(p) = c {
                        p.eps[j] = v;
                    }
                }),
            ],
        ),
        (
            ftsmc,
            &[
                ("c1", 0.0, |c, j, v| {
                    if let ControllerConfig::Ftsmc(p) = c {
                        p.c1[j] = v;
                    }
                }),
                ("c2", 0.0, |c, j, v| {
                    if let ControllerConfig::Ftsmc(p) = c {
                        p.c2[j] = v;
                    }
                }),
                ("q_c", 0.0, |c, j, v| {
                    if let ControllerConfig::Ftsmc(p) = c {
                        p.q_c[j] = v;
                    }
                }),
                ("eps", -1e-9, |c, j, v| {
                    if let ControllerConfig::Ftsmc(p) = c {
                        p.eps[j] = v;
                    }
                }),
            ],
        ),
        (
            afo,
            &[
                ("c1", 0.0, |c, j, v| {
                    if let ControllerConfig::Afoftsmc(p) = c {
                        p.c1[j] = v;
                    }
                }),
                ("c2", 0.0, |c, j, v| {
                    if let ControllerConfig::Afoftsmc(p) = c {
                        p.c2[j] = v;
                    }
                }),
                ("sigma", 0.0, |c, j, v| {
                    if let ControllerConfig::Afoftsmc(p) = c {
                        p.sigma[j] = v;
                    }
                }),
            ],
        ),
    ];
    for (base, fields) in cases {
        assert!(base.validate(DT).is_ok(), "{base:?}");
        for &(field, bad, set) in fields {
            for joint in 0..2 {
                let mut c = base.clone();
                set(&mut c, joint, bad);
                match c.validate(DT) {
                    Err(Error::InvalidParam { name, value, .. }) => {
                        assert_eq!(name, field, "{c:?}");
                        assert_eq!(value, bad);
                    }
                    other => panic!("{field}[{joint}] = {bad}: {other:?}"),
                }
            }
        }
    }
}

#[test]
fn ftsmc_scalar_parameters_are_validated() {
    for alpha in [0.0, 1.0, f64::NAN] {
        let p = FtsmcParams {
            alpha,
            ..FtsmcParams::default()
        };
        assert!(
            matches!(
                p.validate(DT),
                Err(Error::InvalidParam { name: "alpha", .. })
            ),
            "alpha = {alpha}"
        );
    }
    // Zero switching gain is allowed (a pure linear reaching law).
    let p = FtsmcParams {
        eps: [0.0, 0.0],
        ..FtsmcParams::default()
    };
    assert!(p.validate(DT).is_ok());
}

/// A reaching factor `1 − rT` must lie strictly inside (0, 1): both ends are refused.
#[test]
fn reaching_rate_bounds_are_open() {
    // T = 1/4 s makes `1 − rT` exact, so the ends are hit exactly.
    let dt = 0.25;
    for (rate, ok) in [(0.0, false), (4.0, false), (1e-9, true), (3.999, true)] {
        let csmc = CsmcParams {
            q_c: [0.6, rate],
            ..CsmcParams::default()
        };
        assert_eq!(csmc.validate(dt).is_ok(), ok, "csmc q_c = {rate}");
        let afo = AfoftsmcParams {
            sigma: [rate, 0.6],
            ..AfoftsmcParams::default()
        };
        assert_eq!(afo.validate(dt).is_ok(), ok, "afoftsmc sigma = {rate}");
    }
    assert!(
        CsmcParams {
            q_c: [f64::INFINITY, 0.6],
            ..CsmcParams::default()
        }
        .validate(dt)
        .is_err()
    );
}

/// With a period so small that `1 − rT` rounds to 1, the message blames the period,
/// not a rate that lies inside `(0, 1/T)`; outside it the message gives the range.
#[test]
fn a_reaching_factor_lost_to_rounding_blames_the_period() {
    let message = |rate: f64, dt: f64| match (AfoftsmcParams {
        sigma: [rate, 0.6],
        ..AfoftsmcParams::default()
    })
    .validate(dt)
    {
        Err(Error::InvalidParam {
            name: "sigma",
            expected,
            ..
        }) => expected,
        other => panic!("rate {rate}, dt {dt}: {other:?}"),
    };
    assert!(message(0.6, 1e-300).contains("the period dt is too small"));
    assert!(message(0.6, 1e-320).contains("the period dt is too small")); // rT underflows
    assert!(message(2.0, 1e-300).contains("the period dt is too small")); // r > 1, rT tiny
    assert!(message(0.0, 1e-300).contains("0 < rate < 1/dt")); // a zero rate is the rate's fault
    assert!(message(4.0, 0.25).contains("0 < rate < 1/dt"));
    assert!(message(-1.0, 1e-300).contains("0 < rate < 1/dt"));
}

#[test]
fn beta_must_be_a_ratio_of_odd_integers_below_one() {
    assert_eq!(AfoftsmcParams::beta_from_odd_ratio(3, 5).unwrap(), 0.6);
    assert_eq!(
        AfoftsmcParams::beta_from_odd_ratio(1, 3).unwrap(),
        1.0 / 3.0
    );
    for (q, p) in [(3, 3), (5, 3), (2, 5), (3, 4), (0, 5)] {
        // The message reports the ratio that was refused.
        match AfoftsmcParams::beta_from_odd_ratio(q, p) {
            Err(Error::InvalidParam {
                name: "beta",
                value,
                ..
            }) => assert_eq!(value, f64::from(q) / f64::from(p), "{q}/{p}"),
            other => panic!("{q}/{p} gave {other:?}"),
        }
    }
}

/// The literal law (51) on the nominal model: the linear part of the surface at k+1
/// is Gao's law plus `c2 |s|^α sgn s` exactly, so its terminal term is pinned.
#[test]
fn literal_ftsmc_law_adds_the_printed_terminal_term() {
    let p = FtsmcParams {
        law: FtsmcLaw::Literal,
        c2: [0.3, 0.7],
        alpha: 0.4,
        ..FtsmcParams::default()
    };
    let leg = LegParams::paper_subject();
    let mut c = ControllerConfig::Ftsmc(p).build(leg, DT).unwrap();
    let model = DiscreteModel::new(leg, DT).unwrap();
    let reference = common::gait_reference(2, DT);
    let x = State::from_array([0.05, -0.4, 0.2, -0.1]);
    let out = c.step(&x, &reference[0], &reference[1]);
    let next = model.step(&x, &out.tau);
    let e1 = reference[1].q - next.q;
    let linear = Vector2::new(p.c1[0] * e1[0], p.c1[1] * e1[1]) + (reference[1].qd - next.qd);
    let s = out.s;
    for i in 0..2 {
        let gao = (1.0 - p.q_c[i] * DT) * s[i] - p.eps[i] * DT * s[i].signum();
        let want = gao + p.c2[i] * spow(s[i], p.alpha);
        assert!(
            (linear[i] - want).abs() < 1e-9 * (1.0 + want.abs()),
            "joint {i}: {} vs {want}",
            linear[i]
        );
    }
}

#[test]
fn fractional_operators_report_their_configuration() {
    let (lambda, memory, h) = (-1.7, 100, DT);
    let exact = GlOperator::<2>::new(lambda, memory, h).unwrap();
    assert_eq!(exact.order(), lambda);
    assert_eq!(exact.memory(), memory);
    assert_eq!(exact.weights().len(), memory + 1);
    assert_eq!(exact.weights()[0], 1.0);
    assert_eq!(exact.scale(), h.powf(-lambda));
    for kernel in [FractionalKernel::Exact, FractionalKernel::Soe] {
        let op = Fractional::<2>::new(kernel, lambda, memory, h).unwrap();
        assert_eq!(op.kernel(), kernel);
        assert_eq!(op.order(), lambda);
        assert_eq!(op.memory(), memory);
        assert!(close(op.scale(), h.powf(-lambda)), "{kernel:?}");
        assert_eq!(op.weight(0), 1.0, "{kernel:?}");
        // w_1 = -λ for every GL kernel.
        assert!(close(op.weight(1), -lambda), "{kernel:?}: {}", op.weight(1));
        assert_eq!(op.weight(memory + 1), 0.0, "{kernel:?}: beyond L");
    }
    let soe = SoeOperator::<2>::with_window(lambda, 1000, h, 64).unwrap();
    assert_eq!(soe.order(), lambda);
    assert_eq!(soe.memory(), 1000);
    assert_eq!(soe.window(), 64);
    assert!(soe.exponentials() > 0);
    assert!(close(soe.scale(), h.powf(-lambda)));
}

#[test]
fn discrete_model_reports_its_leg_and_period() {
    // Not the default leg (the paper's subject), so that a default cannot pass for it.
    let leg = LegParams {
        m1: 9.5,
        ..LegParams::paper_subject()
    };
    assert_ne!(leg, LegParams::default());
    let model = DiscreteModel::new(leg, DT).unwrap();
    assert_eq!(*model.leg(), leg);
    assert_eq!(model.dt(), DT);
}

#[test]
fn a_job_without_actuator_limits_runs_the_bare_controller() {
    assert!(ActuatorLimits::NONE.is_none());
    assert!(!ActuatorLimits::EXOSKELETON.is_none());
    let reference = common::gait_reference(10, DT);
    let sc = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::None,
        reference[0],
    );
    // No clamp to ±∞ on the fast path: the job hands the runner the controller itself.
    let bare = common::job(sc.clone(), Safety::NONE, &reference);
    assert!(matches!(bare.controller().unwrap(), JobController::Bare(_)));
    let safety = Safety {
        actuator: ActuatorLimits::EXOSKELETON,
        joint_range: None,
    };
    let limited = common::job(sc, safety, &reference);
    assert!(matches!(
        limited.controller().unwrap(),
        JobController::Limited(_)
    ));
}

/// Any number of non-finite components is refused, and the first is named: an even count
/// must not cancel out in the one-pass check.
#[test]
fn every_count_of_non_finite_components_is_refused() {
    let finite = State::from_array([0.1, -0.3, 0.0, 0.0]);
    for cfg in common::paper_controllers() {
        let mut c = cfg.build(LegParams::paper_subject(), DT).unwrap();
        for bad in 1..=4 {
            let mut v = [0.1, -0.3, 0.0, 0.0];
            for (i, x) in v.iter_mut().enumerate().take(bad) {
                *x = if i % 2 == 0 { f64::NAN } else { f64::INFINITY };
            }
            let x = State::from_array(v);
            for (x, r, n, input) in [
                (x, finite, finite, "x"),
                (finite, x, finite, "x_ref"),
                (finite, finite, x, "x_ref_next"),
            ] {
                assert!(
                    matches!(
                        c.try_step(&x, &r, &n),
                        Err(Error::NonFiniteInput { input: i, component: 0, .. }) if i == input
                    ),
                    "{} with {bad} bad components of {input}",
                    cfg.name()
                );
            }
        }
    }
}

/// `ControllerConfig::validate` (what the bindings check before building) accepts the
/// defaults and refuses an order whose `T^(-λ)` overflows although its GL weights are
/// finite: λ = 120 at T = 1 ms gives 10^360.
#[test]
fn config_validate_refuses_an_overflowing_fractional_scale() {
    for cfg in common::paper_controllers() {
        assert_eq!(cfg.validate(DT), Ok(()), "{}", cfg.name());
    }
    let p = AfoftsmcParams {
        lambda: 120.0,
        ..AfoftsmcParams::default()
    };
    assert!(exo_core::fractional::check_weights(p.lambda, p.memory).is_ok());
    assert!(matches!(
        ControllerConfig::Afoftsmc(p).validate(DT),
        Err(Error::InvalidParam { name: "lambda", .. })
    ));
}

#[test]
fn controllers_report_the_parameters_they_were_built_with() {
    let leg = LegParams::paper_subject();
    let p = CsmcParams {
        q_c: [3.0, 4.0],
        ..CsmcParams::default()
    };
    assert_eq!(*Csmc::new(p, leg, DT).unwrap().params(), p);
    let p = FtsmcParams {
        alpha: 0.7,
        ..FtsmcParams::default()
    };
    assert_eq!(*Ftsmc::new(p, leg, DT).unwrap().params(), p);
    let p = AfoftsmcParams {
        memory: 37,
        ..AfoftsmcParams::default()
    };
    assert_eq!(*Afoftsmc::new(p, leg, DT).unwrap().params(), p);
}

/// Memory 1 and `MAX_MEMORY` are accepted (validation allocates nothing), 0 and
/// `MAX_MEMORY + 1` refused.
#[test]
fn afoftsmc_memory_bounds_are_inclusive() {
    let with = |memory| AfoftsmcParams {
        memory,
        ..AfoftsmcParams::default()
    };
    let max = exo_core::fractional::MAX_MEMORY;
    for ok in [1, 100, max] {
        assert_eq!(with(ok).validate(DT), Ok(()), "memory {ok}");
    }
    for bad in [0, max + 1] {
        assert!(
            matches!(
                with(bad).validate(DT),
                Err(Error::InvalidLength { name: "memory", len, .. }) if len == bad
            ),
            "memory {bad}"
        );
    }
}

/// A snapshot cut short is refused, naming how many counters there are and how many the
/// reader needed.
#[test]
fn truncated_snapshot_reports_the_counters_it_needed() {
    use exo_core::control::Snapshot;
    for cfg in common::paper_controllers() {
        let mut c = cfg.build(LegParams::paper_subject(), DT).unwrap();
        let mut state = c.snapshot();
        for keep in 0..state.counters.len() {
            state.counters.truncate(keep);
            match c.restore(&state) {
                Err(Error::InvalidState {
                    what: "number of counters (too few)",
                    found,
                    expected,
                }) => assert_eq!((found, expected), (keep as u64, keep as u64 + 1)),
                other => panic!("{} with {keep} counters: {other:?}", cfg.name()),
            }
            state = c.snapshot();
        }
    }
}
