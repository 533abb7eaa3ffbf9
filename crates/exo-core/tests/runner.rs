//! The runner's bookkeeping: what step k records, and what it refuses.

mod common;

use exo_core::prelude::*;

#[test]
fn step_k_records_its_own_state_reference_and_torque() {
    let leg = LegParams::paper_subject();
    let dt = PAPER_DT;
    let reference = common::gait_reference(200, dt);
    let plant = Plant::new(PlantKind::default(), leg, dt).unwrap();
    let mut ctrl = ControllerConfig::Csmc(CsmcParams::default())
        .build(leg, dt)
        .unwrap();
    let mut x0 = reference[0];
    x0.q[1] -= 0.05;
    let mut tr = Trace::new(200);
    run(
        &mut ctrl,
        &plant,
        &reference,
        &Disturbance::PAPER,
        x0,
        dt,
        &mut tr,
    )
    .unwrap();
    let n = tr.capacity();
    let at = |v: &[f64], k: usize| nalgebra::Vector2::new(v[k], v[n + k]);
    for (k, r) in reference.iter().take(n).enumerate() {
        assert_eq!(tr.t[k], k as f64 * dt);
        assert_eq!(at(&tr.q_ref, k), r.q);
        assert_eq!(at(&tr.qd_ref, k), r.qd);
        assert_eq!(at(&tr.disturbance, k), Disturbance::PAPER.at(k, dt));
        if k + 1 < n {
            let x = State::new(at(&tr.q, k), at(&tr.qd, k));
            let next = plant.step(&x, &(at(&tr.tau, k) + at(&tr.disturbance, k)));
            assert_eq!(
                next,
                State::new(at(&tr.q, k + 1), at(&tr.qd, k + 1)),
                "step {k}"
            );
        }
    }
    assert_eq!(State::new(at(&tr.q, 0), at(&tr.qd, 0)), x0);
}

#[test]
fn refuses_mismatched_dt_and_damaged_buffers() {
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(20, PAPER_DT);
    let plant = Plant::new(PlantKind::default(), leg, PAPER_DT).unwrap();
    let mut ctrl = ControllerConfig::Csmc(CsmcParams::default())
        .build(leg, PAPER_DT)
        .unwrap();
    let mut tr = Trace::new(20);
    let err = run(
        &mut ctrl,
        &plant,
        &reference,
        &Disturbance::None,
        reference[0],
        2e-3,
        &mut tr,
    );
    assert!(
        matches!(err, Err(Error::InvalidParam { name: "dt", .. })),
        "{err:?}"
    );
    tr.tau.truncate(3);
    let err = run(
        &mut ctrl,
        &plant,
        &reference,
        &Disturbance::None,
        reference[0],
        PAPER_DT,
        &mut tr,
    );
    assert!(matches!(err, Err(Error::InvalidLength { .. })), "{err:?}");
    let mut small = Trace::new(5);
    let err = run(
        &mut ctrl,
        &plant,
        &reference,
        &Disturbance::None,
        reference[0],
        PAPER_DT,
        &mut small,
    );
    assert!(
        matches!(err, Err(Error::InvalidLength { name: "trace", .. })),
        "{err:?}"
    );
}

#[test]
fn interrupt_hook_stops_the_run_and_keeps_the_steps_before() {
    let steps = 3 * exo_core::sim::INTERRUPT_CHECK_EVERY;
    let reference = common::gait_reference(steps, PAPER_DT);
    let sc = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::None,
        reference[0],
    );
    let mut calls = Vec::new();
    let mut tr = Trace::new(steps);
    let mut hook = |k: usize| {
        calls.push(k);
        calls.len() < 2
    };
    let err =
        simulate_interruptible(&sc, &Safety::NONE, &reference, &mut tr, &mut hook).unwrap_err();
    let every = exo_core::sim::INTERRUPT_CHECK_EVERY;
    assert_eq!(calls, vec![every, 2 * every]);
    assert!(
        matches!(err, Error::Interrupted { step, .. } if step == 2 * every),
        "{err:?}"
    );
    assert_eq!(tr.len(), 2 * every);
    // Saying yes throughout is a normal run.
    let mut full = Trace::new(steps);
    simulate_interruptible(&sc, &Safety::NONE, &reference, &mut full, &mut |_| true).unwrap();
    assert_eq!(full.len(), steps);
}
