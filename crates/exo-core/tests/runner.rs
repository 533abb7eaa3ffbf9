//! The runner's bookkeeping: what step k records, what it refuses, how it stops.

mod common;

use std::cell::Cell;
use std::ops::ControlFlow;

use exo_core::prelude::*;

fn csmc(leg: LegParams, dt: f64) -> AnyController {
    ControllerConfig::Csmc(CsmcParams::default())
        .build(leg, dt)
        .unwrap()
}

fn spec<'a>(reference: &'a [State], x0: State, d: &'a Disturbance, dt: f64) -> Loop<'a> {
    Loop {
        reference,
        x0,
        disturbance: d,
        dt,
        joint_range: None,
        watch: None,
    }
}

#[test]
fn step_k_records_its_own_state_reference_and_torque() {
    let leg = LegParams::paper_subject();
    let dt = PAPER_DT;
    let reference = common::gait_reference(200, dt);
    let model = PlantModel::new(PlantKind::default(), leg, dt).unwrap();
    let mut x0 = reference[0];
    x0.q[1] -= 0.05;
    let mut tr = Trace::default();
    let d = Disturbance::PAPER;
    run(
        &mut csmc(leg, dt),
        &mut BuiltinPlant::from_model(model),
        &mut tr,
        spec(&reference, x0, &d, dt),
    )
    .unwrap();
    let n = tr.len();
    assert_eq!(n, 200);
    for (k, r) in reference.iter().take(n).enumerate() {
        let s = tr.sample(k);
        assert_eq!(s.t, k as f64 * dt);
        assert_eq!(s.reference, *r);
        assert_eq!(s.disturbance, d.at(k, dt));
        if k + 1 < n {
            assert_eq!(
                model.step(&s.x, &(s.tau + s.disturbance)),
                tr.sample(k + 1).x,
                "step {k}"
            );
        }
    }
    assert_eq!(tr.sample(0).x, x0);
}

#[test]
fn refuses_a_mismatched_dt_and_a_short_reference() {
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(20, PAPER_DT);
    let mut plant = BuiltinPlant::new(PlantKind::default(), leg, PAPER_DT).unwrap();
    let mut tr = Trace::default();
    let d = Disturbance::None;
    let err = run(
        &mut csmc(leg, PAPER_DT),
        &mut plant,
        &mut tr,
        spec(&reference, reference[0], &d, 2e-3),
    );
    assert!(
        matches!(err, Err(Error::InvalidParam { name: "dt", .. })),
        "{err:?}"
    );
    let err = run(
        &mut csmc(leg, PAPER_DT),
        &mut plant,
        &mut tr,
        spec(&reference[..1], reference[0], &d, PAPER_DT),
    );
    assert!(matches!(err, Err(Error::InvalidLength { .. })), "{err:?}");
}

#[test]
fn a_trace_grows_to_the_run_and_is_reused() {
    let reference = common::gait_reference(50, PAPER_DT);
    let sc = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::None,
        reference[0],
    );
    let job = common::job(sc, Safety::NONE, &reference);
    let mut tr = Trace::new(5).unwrap();
    job.run(&mut tr, RunOptions::default()).unwrap();
    assert_eq!((tr.len(), tr.capacity()), (50, 50));
    let (fresh, _) = common::run_job(&job);
    assert_eq!(common::trace_bits(&tr), common::trace_bits(&fresh));
}

/// A watch that stops at a given step and counts its calls.
struct StopAt {
    at: usize,
    calls: Vec<usize>,
}

impl Watch for StopAt {
    fn check(&mut self, step: usize) -> ControlFlow<(), usize> {
        self.calls.push(step);
        if step >= self.at {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(step + 7)
        }
    }
}

#[test]
fn a_watch_is_asked_when_it_says_and_stops_the_run_keeping_the_steps_before() {
    let reference = common::gait_reference(100, PAPER_DT);
    let sc = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::None,
        reference[0],
    );
    let job = common::job(sc, Safety::NONE, &reference);
    let mut watch = StopAt {
        at: 40,
        calls: Vec::new(),
    };
    let mut tr = Trace::default();
    let err = job
        .run(
            &mut tr,
            RunOptions {
                plant: None,
                watch: Some(&mut watch),
            },
        )
        .unwrap_err();
    assert_eq!(watch.calls, vec![0, 7, 14, 21, 28, 35, 42]);
    assert!(
        matches!(err, Error::Interrupted { step: 42, .. }),
        "{err:?}"
    );
    assert_eq!(tr.len(), 42);
    // A watch that always says yes is a normal run, and so is an atomic flag left unset.
    let (full, ok) = common::run_job(&job);
    ok.unwrap();
    let flag = std::sync::atomic::AtomicBool::new(false);
    let mut tr2 = Trace::default();
    job.run(
        &mut tr2,
        RunOptions {
            plant: None,
            watch: Some(&mut &flag),
        },
    )
    .unwrap();
    assert_eq!(common::trace_bits(&full), common::trace_bits(&tr2));
    let calls = Cell::new(0);
    job.run(
        &mut (),
        RunOptions {
            plant: None,
            watch: Some(&mut EveryStep(|_| {
                calls.set(calls.get() + 1);
                true
            })),
        },
    )
    .unwrap();
    assert_eq!(calls.get(), 100);
}

/// A plant of its own: the built-in one, failing at a given step.
struct Failing {
    inner: BuiltinPlant,
    fail_at: usize,
    resets: usize,
}

impl Plant for Failing {
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    fn reset(&mut self, x0: &State) -> Result<(), Error> {
        self.resets += 1;
        self.inner.reset(x0)
    }
    fn step(&mut self, tau: &nalgebra::Vector2<f64>, k: usize) -> Result<State, Error> {
        if k == self.fail_at {
            return Err(Error::PlantFailed {
                step: k,
                t: k as f64 * PAPER_DT,
            });
        }
        self.inner.step(tau, k)
    }
}

#[test]
fn a_given_plant_runs_the_same_loop_and_its_failure_keeps_the_partial_trace() {
    let reference = common::gait_reference(100, PAPER_DT);
    let sc = common::scenario(
        ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
        Disturbance::PAPER,
        reference[0],
    );
    let job = common::job(sc, Safety::NONE, &reference);
    let (builtin, _) = common::run_job(&job);
    let mut plant = Failing {
        inner: job.builtin_plant().unwrap(),
        fail_at: usize::MAX,
        resets: 0,
    };
    let mut tr = Trace::default();
    job.run(
        &mut tr,
        RunOptions {
            plant: Some(&mut plant),
            watch: None,
        },
    )
    .unwrap();
    assert_eq!(common::trace_bits(&tr), common::trace_bits(&builtin));
    assert_eq!(plant.resets, 1);
    plant.fail_at = 30;
    let err = job
        .run(
            &mut tr,
            RunOptions {
                plant: Some(&mut plant),
                watch: None,
            },
        )
        .unwrap_err();
    assert!(
        matches!(err, Error::PlantFailed { step: 30, .. }),
        "{err:?}"
    );
    assert_eq!(tr.len(), 31, "step 30 was recorded before the plant failed");
    // A scenario without a built-in plant needs one.
    let mut sc = job.scenario().clone();
    sc.plant = None;
    let external = common::job(sc, Safety::NONE, &reference);
    assert!(matches!(
        external.run(&mut (), RunOptions::default()),
        Err(Error::InvalidSetting { name: "plant", .. })
    ));
}

#[test]
fn jobs_refuse_bad_inputs_when_built() {
    let reference = common::gait_reference(10, PAPER_DT);
    let base = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::None,
        reference[0],
    );
    let build = |sc: Scenario, r: &[State]| Job::new(sc, Safety::NONE, r.into()).map(|_| ());
    let mut nan_ref = reference.clone();
    nan_ref[3].qd[1] = f64::NAN;
    assert!(matches!(
        build(base.clone(), &nan_ref),
        Err(Error::InvalidParam {
            name: "reference",
            ..
        })
    ));
    assert!(matches!(
        build(base.clone(), &reference[..1]),
        Err(Error::InvalidLength { .. })
    ));
    let mut sc = base.clone();
    sc.controller = ControllerConfig::Csmc(CsmcParams {
        q_c: [-1.0, 0.6],
        ..Default::default()
    });
    assert!(matches!(
        build(sc, &reference),
        Err(Error::InvalidParam { name: "q_c", .. })
    ));
    let mut sc = base.clone();
    sc.plant = Some(PlantKind::Continuous {
        substeps: MAX_SUBSTEPS + 1,
    });
    assert!(matches!(
        build(sc, &reference),
        Err(Error::InvalidParam {
            name: "substeps",
            ..
        })
    ));
    let mut sc = base.clone();
    sc.disturbance = Disturbance::PaperSin { amplitude: -1.0 };
    assert!(build(sc, &reference).is_err());
    // Orders that pass their range check but overflow what the controller derives.
    for lambda in [1e308, 400.0, -1e300] {
        let mut sc = base.clone();
        sc.controller = ControllerConfig::Afoftsmc(AfoftsmcParams {
            lambda,
            ..Default::default()
        });
        assert!(
            matches!(
                build(sc, &reference),
                Err(Error::InvalidParam { name: "lambda", .. })
            ),
            "lambda = {lambda}"
        );
    }
    let mut sc = base;
    sc.x0.q[0] = f64::INFINITY;
    assert!(matches!(
        build(sc, &reference),
        Err(Error::InvalidParam { name: "x0", .. })
    ));
}

#[test]
fn names_are_the_cores_and_unknown_ones_list_the_choices() {
    assert_eq!(PlantKind::NAMES, ["continuous", "discrete"]);
    assert_eq!(
        PlantKind::from_name("discrete", 1).unwrap(),
        PlantKind::Discrete
    );
    let e = PlantKind::from_name("opensim", 2).unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown plant `opensim`: expected one of \"continuous\", \"discrete\""
    );
    assert_eq!(
        ControllerConfig::default_for("AFOFTSMC").unwrap().name(),
        "afoftsmc"
    );
    assert!(ControllerConfig::default_for("pid").is_err());
    let long = "x".repeat(10_000);
    let e = Disturbance::from_name(&long, 1.0, 1.0).unwrap_err();
    assert!(e.to_string().len() < 200, "{e}");
    assert!(Disturbance::from_name("paper", -5.0, 1.0).is_err());
}
