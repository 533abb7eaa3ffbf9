//! The runner under safety limits: saturation is what the plant gets, the joint range
//! stops the run with the steps before it kept.

mod common;

use exo_core::prelude::*;

fn scenario() -> Scenario {
    let mut x0 = common::gait_sample(0.0).0;
    x0.q[1] -= 0.0529;
    common::scenario(
        ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
        Disturbance::PAPER,
        x0,
    )
}

fn simulate_with(
    sc: &Scenario,
    safety: &Safety,
    reference: &[State],
    tr: &mut Trace,
) -> Result<(), Error> {
    Job::new(sc.clone(), *safety, reference.into())?.run(tr, RunOptions::default())
}

#[test]
fn infinite_limits_equal_no_limits() {
    let reference = common::gait_reference(500, PAPER_DT);
    let (mut a, mut b) = (Trace::default(), Trace::default());
    simulate_with(&scenario(), &Safety::NONE, &reference, &mut a).unwrap();
    let off = Safety {
        actuator: ActuatorLimits {
            max_torque: [f64::INFINITY, 1e300],
            max_rate: [1e300, f64::INFINITY],
        },
        joint_range: None,
    };
    simulate_with(&scenario(), &off, &reference, &mut b).unwrap();
    assert_eq!(common::trace_bits(&a), common::trace_bits(&b));
}

#[test]
fn recorded_torque_is_saturated() {
    let reference = common::gait_reference(500, PAPER_DT);
    let mut tr = Trace::default();
    let safety = Safety {
        actuator: ActuatorLimits::EXOSKELETON,
        joint_range: Some(JointRange::EXOSKELETON),
    };
    simulate_with(&scenario(), &safety, &reference, &mut tr).unwrap();
    let mut prev = [0.0, 0.0];
    for k in 0..500 {
        for (j, p) in prev.iter_mut().enumerate() {
            let tau = tr.tau()[j][k];
            assert!(tau.abs() <= 100.0);
            assert!((tau - *p).abs() <= 1e4 * PAPER_DT * (1.0 + 1e-12));
            *p = tau;
        }
    }
}

#[test]
fn joint_range_stops_with_partial_trace() {
    let reference = common::gait_reference(3000, PAPER_DT);
    let mut tr = Trace::default();
    // The gait reference's hip swings to -0.4 rad; a -0.2 rad floor must trip.
    let safety = Safety {
        joint_range: Some(JointRange {
            min: [-0.2, -2.0],
            max: [1.0, 0.5],
        }),
        ..Safety::NONE
    };
    let err = simulate_with(&scenario(), &safety, &reference, &mut tr).unwrap_err();
    let Error::JointLimit { step, joint, q, t } = err else {
        panic!("expected JointLimit, got {err:?}");
    };
    assert_eq!(joint, 0);
    assert!(q < -0.2 && step > 0 && (t - step as f64 * PAPER_DT).abs() < 1e-12);
    assert_eq!(tr.len(), step);
    assert!(tr.q()[0].iter().all(|&q| q >= -0.2));
}

#[test]
fn invalid_limits_are_rejected_before_running() {
    let reference = common::gait_reference(10, PAPER_DT);
    let mut tr = Trace::default();
    let safety = Safety {
        actuator: ActuatorLimits {
            max_torque: [-1.0, 1.0],
            ..ActuatorLimits::NONE
        },
        ..Safety::NONE
    };
    let err = simulate_with(&scenario(), &safety, &reference, &mut tr).unwrap_err();
    assert!(matches!(
        err,
        Error::InvalidParam {
            name: "max_torque",
            ..
        }
    ));
    assert!(tr.is_empty());
}
