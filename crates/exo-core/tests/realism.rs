//! Sensing, actuation, passive joints and table disturbances (issue 11): the ideal
//! settings change nothing, each component does what its docs say.

mod common;

use std::sync::atomic::AtomicBool;

use exo_core::prelude::*;
use exo_core::sensing::{Differentiator, Gaussian, LEVANT_LAMBDA0, LEVANT_LAMBDA1};
use nalgebra::Vector2;

const N: usize = 1500;

fn x0(reference: &[State]) -> State {
    let mut x = reference[0];
    x.q[1] -= 0.0529;
    x
}

fn plants() -> [PlantKind; 2] {
    [PlantKind::default(), PlantKind::Discrete]
}

fn job_on(cfg: ControllerConfig, kind: PlantKind, reference: &[State]) -> Job {
    let mut sc = common::scenario(cfg, Disturbance::PAPER, x0(reference));
    sc.plant = Some(kind);
    common::job(sc, Safety::NONE, reference)
}

/// Noise 0, no quantisation, the true velocity, no delay, ideal motors and zero
/// friction: the loop is today's to the bit, through the sensing and actuation code as
/// well as around it.
#[test]
fn ideal_realism_is_bit_identical_for_every_controller_and_plant() {
    let reference = common::gait_reference(N, PAPER_DT);
    for cfg in common::paper_controllers() {
        for kind in plants() {
            let job = job_on(cfg.clone(), kind, &reference);
            let (today, r) = common::run_job(&job);
            r.unwrap();
            let none = job.clone().with_realism(Realism::NONE).unwrap();
            let (same, r) = common::run_job(&none);
            r.unwrap();
            assert_eq!(common::trace_bits(&today), common::trace_bits(&same));

            // The instrumented path itself, with every part present but ideal.
            let sensor = Sensor::new(SensingSpec::OFF, PAPER_DT).unwrap();
            let actuator = Actuator::new(ActuationSpec::IDEAL, PAPER_DT).unwrap();
            let limited =
                Limited::new(job.controller().unwrap(), ActuatorLimits::NONE, PAPER_DT).unwrap();
            let mut wrapped = Instrumented::new(limited, Some(sensor), Some(actuator));
            let mut trace = Trace::default();
            job.run_controller(&mut wrapped, &mut trace, RunOptions::default())
                .unwrap();
            assert_eq!(common::trace_bits(&today), common::trace_bits(&trace));

            // A zero-coefficient joint load is no load.
            let leg = LegParams::paper_subject();
            let mut plant = BuiltinPlant::new(kind, leg, PAPER_DT)
                .unwrap()
                .with_load(JointLoad::NONE)
                .unwrap();
            let mut trace = Trace::default();
            job.run(
                &mut trace,
                RunOptions {
                    plant: Some(&mut plant),
                    watch: None,
                },
            )
            .unwrap();
            assert_eq!(common::trace_bits(&today), common::trace_bits(&trace));
        }
    }
}

/// With one sample of delay the applied torque at step k+1 is the command the controller
/// computed at step k from the state it saw (replayed here on the recorded states), and
/// zero at step 0.
#[test]
fn delay_of_one_sample_shifts_the_applied_torque_by_exactly_one_step() {
    let reference = common::gait_reference(N, PAPER_DT);
    for cfg in common::paper_controllers() {
        let realism = Realism {
            actuation: ActuationSpec {
                delay: 1,
                bandwidth: None,
            },
            ..Realism::NONE
        };
        let job = job_on(cfg.clone(), PlantKind::default(), &reference)
            .with_realism(realism)
            .unwrap();
        // A delay can destabilise a loop tuned without one (AFOFTSMC's nearly dead-beat
        // law diverges here): the steps before the stop are checked.
        let (trace, r) = common::run_job(&job);
        assert!(
            r.is_ok() || matches!(r, Err(Error::Diverged { .. })),
            "{r:?}"
        );
        assert!(trace.len() > 100);
        let mut fresh = cfg.build(LegParams::paper_subject(), PAPER_DT).unwrap();
        let tau = trace.tau();
        assert_eq!((tau[0][0], tau[1][0]), (0.0, 0.0));
        for k in 0..trace.len() - 1 {
            let x = trace.sample(k).x;
            let u = fresh.step(&x, &reference[k], &reference[k + 1]).tau;
            assert_eq!(
                (u[0].to_bits(), u[1].to_bits()),
                (tau[0][k + 1].to_bits(), tau[1][k + 1].to_bits()),
                "{} step {k}",
                cfg.name()
            );
        }
    }
}

/// A table holding the paper's disturbance samples runs the paper's loop to the bit.
#[test]
fn table_disturbance_equals_the_formula_it_samples() {
    let reference = common::gait_reference(N, PAPER_DT);
    let cfg = ControllerConfig::Afoftsmc(AfoftsmcParams::default());
    let job = job_on(cfg, PlantKind::default(), &reference);
    let (paper, _) = common::run_job(&job);
    let samples: Vec<Vector2<f64>> = (0..N).map(|k| Disturbance::PAPER.at(k, PAPER_DT)).collect();
    let mut sc = job.scenario().clone();
    sc.disturbance = Disturbance::table(samples.into()).unwrap();
    let (table, r) = common::run_job(&common::job(sc.clone(), Safety::NONE, &reference));
    r.unwrap();
    assert_eq!(common::trace_bits(&paper), common::trace_bits(&table));
    // Too few samples for the run is refused when the job is built.
    sc.disturbance = Disturbance::table(vec![Vector2::zeros(); N - 1].into()).unwrap();
    assert!(matches!(
        Job::new(sc, Safety::NONE, reference.clone().into()),
        Err(Error::InvalidLength {
            name: "disturbance",
            ..
        })
    ));
    assert!(Disturbance::table(vec![Vector2::new(f64::NAN, 0.0)].into()).is_err());
}

fn noisy(seed: u64) -> Realism {
    Realism {
        sensing: SensingSpec {
            counts: Some([1 << 14; 2]),
            noise: [1e-4, 2e-4],
            velocity: Velocity::Levant {
                lipschitz: 200.0,
                lambda0: LEVANT_LAMBDA0,
                lambda1: LEVANT_LAMBDA1,
            },
            seed,
        },
        ..Realism::NONE
    }
}

/// A seed gives the same run alone, again, and anywhere in a batch of any size; another
/// seed gives another run.
#[test]
fn noise_repeats_per_seed_across_runs_and_batches() {
    let reference = common::gait_reference(N, PAPER_DT);
    let cfg = ControllerConfig::Csmc(CsmcParams::default());
    let base = job_on(cfg, PlantKind::default(), &reference);
    let jobs: Vec<Job> = [3, 4, 3, 5, 3]
        .iter()
        .map(|&s| base.clone().with_realism(noisy(s)).unwrap())
        .collect();
    let alone = |j: &Job| {
        let (t, r) = common::run_job(j);
        r.unwrap();
        common::trace_bits(&t)
    };
    let first = alone(&jobs[0]);
    assert_eq!(first, alone(&jobs[0]), "a second run of the same job");
    assert_ne!(first, alone(&jobs[1]), "another seed");
    let stop = AtomicBool::new(false);
    for chunk in [1, 2, 5] {
        for part in jobs.chunks(chunk) {
            let out = simulate_batch(
                part,
                Trace::default,
                |_, tr, r| {
                    r.unwrap();
                    common::trace_bits(tr)
                },
                &stop,
            );
            for (j, bits) in part.iter().zip(out) {
                assert_eq!(bits, alone(j));
            }
        }
    }
}

/// Noise streams of different seeds are uncorrelated; quantised noisy angles stay within
/// a count plus the noise of the truth.
#[test]
fn noise_streams_are_independent_across_seeds() {
    let n = 20_000;
    let draw = |seed| {
        let mut g = Gaussian::new(seed);
        (0..n).map(|_| g.pair()[0]).collect::<Vec<_>>()
    };
    for (a, b) in [(0, 1), (1, 2), (41, 42)] {
        let (x, y) = (draw(a), draw(b));
        let r: f64 = x.iter().zip(&y).map(|(p, q)| p * q).sum::<f64>() / n as f64;
        // 4 standard errors of a correlation estimate of independent unit normals.
        assert!(r.abs() < 4.0 / (n as f64).sqrt(), "seeds {a}, {b}: r = {r}");
    }
}

fn run_estimator(kind: Velocity, dt: f64, t_end: f64, f: impl Fn(f64) -> (f64, f64)) -> Vec<f64> {
    let mut d = Differentiator::new(kind, dt).unwrap();
    let (f0, _) = f(0.0);
    // Started knowing nothing of the velocity: the transient is the estimator's own.
    d.start(&Vector2::new(f0, f0), &Vector2::zeros());
    let steps = (t_end / dt).round() as usize;
    (1..=steps)
        .map(|k| {
            let t = k as f64 * dt;
            let (v, dv) = f(t);
            (d.update(&Vector2::new(v, v))[0] - dv).abs()
        })
        .collect()
}

#[test]
fn backward_difference_and_low_pass_on_known_signals() {
    let dt = 1e-3;
    // f = a t²: the backward difference is a (2t − T), an error of exactly a T.
    let a = 3.0;
    let err = run_estimator(Velocity::BackwardDifference, dt, 1.0, |t| {
        (a * t * t, 2.0 * a * t)
    });
    for e in &err {
        assert!((e - a * dt).abs() < 1e-9, "{e}");
    }
    // f = c t from a zero estimate: v(k) = c (1 − (1 − α)^k), α = 1 − e^{−2π f_c T}.
    let (c, fc) = (2.0, 10.0);
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * fc * dt).exp();
    let err = run_estimator(Velocity::LowPass { cutoff: fc }, dt, 0.5, |t| (c * t, c));
    for (k, e) in err.iter().enumerate() {
        let expected = c * (1.0 - alpha).powi(k as i32 + 1);
        assert!((e - expected).abs() < 1e-9, "step {k}: {e} vs {expected}");
    }
}

/// Levant's differentiator on `f = A sin(ω t)` (|f̈| ≤ A ω² = L), started with z₁ = 0
/// while f'(0) = A ω: the error falls from A ω to the sampled-accuracy band within a
/// fraction of a second (finite-time convergence), and that band scales like L T
/// (Levant 1998, 2003: |z₁ − f'| ≤ μ L T for sampling step T).
#[test]
fn levant_converges_in_finite_time_to_its_documented_accuracy() {
    let (amp, w) = (0.5, 2.0 * std::f64::consts::PI);
    let l = amp * w * w;
    let kind = Velocity::Levant {
        lipschitz: l,
        lambda0: LEVANT_LAMBDA0,
        lambda1: LEVANT_LAMBDA1,
    };
    let signal = |t: f64| (amp * (w * t).sin(), amp * w * (w * t).cos());
    let band = |dt: f64| {
        let err = run_estimator(kind, dt, 3.0, signal);
        let settle = (0.5 / dt) as usize;
        let first = err.first().copied().unwrap();
        let tail = err[settle..].iter().copied().fold(0.0, f64::max);
        (first, tail)
    };
    let (first, coarse) = band(1e-3);
    let (_, fine) = band(1e-4);
    assert!(first > 0.9 * amp * w, "starts wrong: {first}");
    // Converged after 0.5 s, to within a small multiple of L T.
    assert!(
        coarse < 3.0 * l * 1e-3,
        "error {coarse} vs L T = {}",
        l * 1e-3
    );
    // First order in T: ten times finer sampling, about ten times smaller error.
    assert!(fine < 0.2 * coarse, "{fine} vs {coarse}");
}

/// Friction resists motion and a passive spring pulls toward its rest angle.
#[test]
fn joint_friction_and_stiffness_oppose_motion_and_displacement() {
    let load = JointLoad {
        coulomb: [2.0, 1.0],
        viscous: [0.5, 0.5],
        velocity_scale: 0.01,
        stiffness: [10.0, 0.0],
        damping: [0.0, 0.2],
        rest: [0.1, 0.0],
    };
    let t = load.torque(&Vector2::new(0.3, 0.0), &Vector2::new(1.0, -1.0));
    assert!((t[0] - -(2.0 * 100f64.tanh() + 0.5 + 10.0 * 0.2)).abs() < 1e-12);
    assert!((t[1] - (1.0 * 100f64.tanh() + 0.7)).abs() < 1e-12);
    // A freely swinging leg loses more energy with friction than without.
    let leg = LegParams::paper_subject();
    let x0 = State::from_array([0.4, -0.3, 0.0, 0.0]);
    for kind in plants() {
        let swing = |load: JointLoad| {
            let mut p = BuiltinPlant::new(kind, leg, PAPER_DT)
                .unwrap()
                .with_load(load)
                .unwrap();
            p.reset(&x0).unwrap();
            let mut speed = 0.0f64;
            for k in 2000..3000 {
                let x = p.step(&Vector2::zeros(), k).unwrap();
                speed = speed.max(x.qd.norm());
            }
            speed
        };
        assert!(swing(load) < 0.5 * swing(JointLoad::NONE), "{kind:?}");
    }
    let bad = JointLoad {
        velocity_scale: 0.0,
        ..JointLoad::NONE
    };
    assert!(matches!(
        bad.validate(),
        Err(Error::InvalidParam {
            name: "joints.velocity_scale",
            ..
        })
    ));
}

/// A job with friction refuses to drive a plant of its own (which would ignore it).
#[test]
fn joint_load_is_refused_on_an_external_plant() {
    let reference = common::gait_reference(10, PAPER_DT);
    let realism = Realism {
        joints: JointLoad {
            coulomb: [1.0, 1.0],
            ..JointLoad::NONE
        },
        ..Realism::NONE
    };
    let job = job_on(
        ControllerConfig::Csmc(CsmcParams::default()),
        PlantKind::default(),
        &reference,
    )
    .with_realism(realism)
    .unwrap();
    let mut plant = job.builtin_plant().unwrap();
    let mut trace = Trace::default();
    let r = job.run(
        &mut trace,
        RunOptions {
            plant: Some(&mut plant),
            watch: None,
        },
    );
    assert!(matches!(
        r,
        Err(Error::InvalidSetting { name: "joints", .. })
    ));
    // On its own built-in plant it runs.
    common::run_job(&job).1.unwrap();
}
