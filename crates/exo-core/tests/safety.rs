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

#[test]
fn no_limits_equals_plain_simulate() {
    let reference = common::gait_reference(500, PAPER_DT);
    let (mut a, mut b) = (Trace::new(500), Trace::new(500));
    simulate(&scenario(), &reference, &mut a).unwrap();
    simulate_with(&scenario(), &Safety::NONE, &reference, &mut b).unwrap();
    assert_eq!(a, b);
}

#[test]
fn recorded_torque_is_saturated() {
    let reference = common::gait_reference(500, PAPER_DT);
    let mut tr = Trace::new(500);
    let safety = Safety {
        actuator: ActuatorLimits::EXOSKELETON,
        joint_range: Some(JointRange::EXOSKELETON),
    };
    simulate_with(&scenario(), &safety, &reference, &mut tr).unwrap();
    let mut prev = [0.0, 0.0];
    for k in 0..500 {
        for (j, p) in prev.iter_mut().enumerate() {
            let tau = tr.tau[j * 500 + k];
            assert!(tau.abs() <= 100.0);
            assert!((tau - *p).abs() <= 1e4 * PAPER_DT * (1.0 + 1e-12));
            *p = tau;
        }
    }
}

#[test]
fn joint_range_stops_with_partial_trace() {
    let reference = common::gait_reference(3000, PAPER_DT);
    let mut tr = Trace::new(3000);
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
    assert!((0..step).all(|k| tr.q[k] >= -0.2));
}

#[test]
fn invalid_limits_are_rejected_before_running() {
    let reference = common::gait_reference(10, PAPER_DT);
    let mut tr = Trace::new(10);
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
