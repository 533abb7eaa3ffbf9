//! Continuous and discrete leg model: structural identities and convergence.

mod common;

use exo_core::prelude::*;
use nalgebra::{Matrix2, Vector2};

fn leg() -> LegParams {
    LegParams::paper_subject()
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    let p = leg();
    for (q, qd) in [
        (Vector2::new(0.3, -0.9), Vector2::new(1.5, -2.5)),
        (Vector2::new(-0.2, 0.1), Vector2::new(-3.0, 4.0)),
    ] {
        let h = 1e-6;
        let mdot = (p.mass_matrix(&(q + qd * h)) - p.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let n: Matrix2<f64> = mdot - p.coriolis(&q, &qd) * 2.0;
        assert!((n + n.transpose()).norm() < 1e-8, "{n}");
    }
}

#[test]
fn gravity_is_gradient_of_potential() {
    let p = leg();
    let q = Vector2::new(0.4, -1.1);
    let h = 1e-6;
    for i in 0..2 {
        let mut dq = Vector2::zeros();
        dq[i] = h;
        let fd = (p.potential(&(q + dq)) - p.potential(&(q - dq))) / (2.0 * h);
        assert!((fd - p.gravity(&q)[i]).abs() < 1e-7);
    }
}

#[test]
fn kinetic_energy_matches_point_masses() {
    // Independent check of M: kinetic energy from COM velocities and segment spins.
    let p = leg();
    let (q, qd) = (Vector2::new(0.5_f64, -0.8_f64), Vector2::new(1.2, -0.7));
    let v1 = p.lc1 * qd[0];
    let a12 = q[0] + q[1];
    let knee_v = [p.l1 * q[0].cos() * qd[0], p.l1 * q[0].sin() * qd[0]];
    let v2 = [
        knee_v[0] + p.lc2 * a12.cos() * (qd[0] + qd[1]),
        knee_v[1] + p.lc2 * a12.sin() * (qd[0] + qd[1]),
    ];
    let t = 0.5 * p.m1 * v1 * v1
        + 0.5 * p.i1 * qd[0] * qd[0]
        + 0.5 * p.m2 * (v2[0] * v2[0] + v2[1] * v2[1])
        + 0.5 * p.i2 * (qd[0] + qd[1]).powi(2);
    assert!((t - p.kinetic(&q, &qd)).abs() < 1e-12);
}

#[test]
fn continuous_plant_conserves_energy_without_torque() {
    let p = leg();
    let plant = ContinuousPlant::new(p, 1e-3, 1).unwrap();
    let mut x = State::from_array([30f64.to_radians(), -0.3, 0.0, 0.0]);
    let energy = |x: &State| p.kinetic(&x.q, &x.qd) + p.potential(&x.q);
    let e0 = energy(&x);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        x = plant.step(&x, &Vector2::zeros());
        worst = worst.max((energy(&x) - e0).abs());
    }
    // RK4's energy error is O(h^4); over 3 s of swing it stays far below a microjoule.
    assert!(
        worst < 1e-8 * e0.abs().max(1.0),
        "energy drift {worst} J of {e0} J"
    );
}

/// Runs the discrete model and the converged continuous model under the same smooth
/// torque for 0.5 s and returns the final angle error.
fn discrete_error(dt: f64) -> f64 {
    let p = leg();
    let model = DiscreteModel::new(p, dt).unwrap();
    let steps = (0.5 / dt).round() as usize;
    let fine = ContinuousPlant::new(p, dt, 64).unwrap();
    let torque = |t: f64| Vector2::new(8.0 * (3.0 * t).sin(), -3.0 * (5.0 * t).cos());
    let mut xd = State::from_array([0.3, -0.5, 0.5, -1.0]);
    let mut xc = xd;
    for k in 0..steps {
        let u = torque(k as f64 * dt);
        xd = model.step(&xd, &u);
        xc = fine.step(&xc, &u);
    }
    (xd.q - xc.q).norm()
}

#[test]
fn discrete_model_converges_at_first_order() {
    let errs: Vec<f64> = [2e-3, 1e-3, 5e-4, 2.5e-4]
        .iter()
        .map(|&t| discrete_error(t))
        .collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.8..2.2).contains(&ratio),
            "error ratio {ratio} from {errs:?}"
        );
    }
}

#[test]
fn discrete_model_is_finite_when_a_joint_stands_still() {
    let m = DiscreteModel::new(leg(), 1e-3).unwrap();
    let u = Vector2::new(1.0, 2.0);
    let still = m.step(&State::from_array([0.2, -0.4, 0.0, 0.0]), &u);
    assert!(still.is_finite());
    // Continuous in the velocity: a tiny velocity gives nearly the same step.
    let moving = m.step(&State::from_array([0.2, -0.4, 1e-9, -1e-9]), &u);
    assert!((still.qd - moving.qd).norm() < 1e-8);
    // At rest with zero torque the leg starts to fall with acceleration -M⁻¹G.
    let x = State::from_array([0.2, -0.4, 0.0, 0.0]);
    let fall = m.step(&x, &Vector2::zeros());
    let acc = m.leg().forward_dynamics(&x.q, &x.qd, &Vector2::zeros());
    assert!(((fall.qd / 1e-3) - acc).norm() < 1e-9);
}

#[test]
fn continuous_plant_accuracy() {
    // For each controller, the paper's closed loop (paper disturbance, initial knee
    // error) on the default plant records a torque sequence; replayed open loop, the
    // default plant must agree with a converged integration (64 substeps per period) to
    // 1e-9 rad over 3 s. AFOFTSMC's 530 N·m first step is the hard case.
    let p = leg();
    let dt = 1e-3;
    let reference = common::gait_reference(3000, dt);
    let mut x0 = reference[0];
    x0.q[1] -= 0.0529;
    for controller in common::paper_controllers() {
        let name = controller.name();
        let sc = common::scenario(controller, Disturbance::PAPER, x0);
        let (trace, result) = common::run_job(&common::job(sc, Safety::NONE, &reference));
        result.unwrap();
        let n = trace.len();
        let torques: Vec<Vector2<f64>> = (0..n)
            .map(|k| {
                let s = trace.sample(k);
                s.tau + s.disturbance
            })
            .collect();
        let replay = |plant: PlantModel| {
            let mut x = x0;
            let mut path = Vec::with_capacity(n);
            for u in &torques {
                x = plant.step(&x, u);
                path.push(x.q);
            }
            path
        };
        let fine = |substeps| PlantModel::new(PlantKind::Continuous { substeps }, p, dt).unwrap();
        let (default, converged, finer) = (
            replay(PlantModel::new(PlantKind::default(), p, dt).unwrap()),
            replay(fine(64)),
            replay(fine(128)),
        );
        let diff = |a: &[Vector2<f64>], b: &[Vector2<f64>]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).amax())
                .fold(0.0, f64::max)
        };
        assert!(
            diff(&converged, &finer) < 1e-13,
            "{name}: reference not converged"
        );
        let err = diff(&default, &converged);
        println!("{name}: default plant error {err:e} rad");
        assert!(err < 1e-9, "{name}: default plant error {err} rad");
    }
}

#[test]
fn gravity_pins_the_geometry() {
    // Hanging straight down is the potential minimum, V = −g (m1 lc1 + m2 (l1 + lc2)),
    // and gravity restores: a forward thigh (q1 > 0) or a flexed knee (q2 < 0) is pulled
    // back (G = ∂V/∂q has the sign of the displacement).
    let p = leg();
    let down = Vector2::zeros();
    assert_eq!(p.gravity(&down), Vector2::zeros());
    let v0 = -p.g * (p.m1 * p.lc1 + p.m2 * (p.l1 + p.lc2));
    assert!((p.potential(&down) - v0).abs() < 1e-12);
    let fwd = p.gravity(&Vector2::new(0.1, 0.0));
    assert!(fwd[0] > 0.0 && fwd[1] > 0.0);
    let flexed = p.gravity(&Vector2::new(0.0, -0.3));
    assert!(flexed[1] < 0.0);
    // Small-angle pendulum: with the knee locked (q̇2 = 0) the leg swings about the hip
    // with inertia M11(0) at ω² = g (m1 lc1 + m2 (l1 + lc2)) / M11; compare one period.
    let i_hip = p.mass_matrix(&down)[(0, 0)];
    let omega = (p.g * (p.m1 * p.lc1 + p.m2 * (p.l1 + p.lc2)) / i_hip).sqrt();
    let plant = ContinuousPlant::new(p, 1e-4, 1).unwrap();
    let mut x = State::from_array([1e-4, 0.0, 0.0, 0.0]);
    // A stiff, damped knee spring stands in for the lock.
    let mut crossings = Vec::new();
    let mut prev = x.q[0];
    for k in 0..40_000 {
        let tau = Vector2::new(0.0, -1e4 * x.q[1] - 50.0 * x.qd[1]);
        x = plant.step(&x, &tau);
        if prev > 0.0 && x.q[0] <= 0.0 {
            crossings.push(k as f64 * 1e-4);
        }
        prev = x.q[0];
    }
    let period = crossings[1] - crossings[0];
    let want = 2.0 * std::f64::consts::PI / omega;
    assert!(
        (period - want).abs() < 0.01 * want,
        "period {period} s vs {want} s"
    );
}
