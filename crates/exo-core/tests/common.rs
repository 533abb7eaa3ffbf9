//! Shared fixtures of the integration tests (included with `mod common;`).
#![allow(dead_code)]

use exo_core::prelude::*;

/// A smooth periodic gait-like reference (two harmonics per joint, period 1.2333 s) with
/// its exact derivatives, so tests need no data files.
pub fn gait_reference(steps: usize, dt: f64) -> Vec<State> {
    (0..=steps).map(|k| gait_sample(k as f64 * dt).0).collect()
}

/// The reference state at time `t` and its acceleration.
pub fn gait_sample(t: f64) -> (State, [f64; 2]) {
    let w = 2.0 * std::f64::consts::PI / 1.2333;
    // (amplitude, harmonic, phase) per term; knee flexion is negative.
    let hip = [(0.35, 1.0, 0.3), (0.05, 2.0, 1.1)];
    let knee = [(0.45, 1.0, -0.7), (0.15, 2.0, 0.4)];
    let eval = |offset: f64, terms: &[(f64, f64, f64)]| {
        let (mut q, mut v, mut a) = (offset, 0.0, 0.0);
        for &(amp, n, ph) in terms {
            let arg = n * w * t + ph;
            q += amp * arg.sin();
            v += amp * n * w * arg.cos();
            a -= amp * (n * w).powi(2) * arg.sin();
        }
        (q, v, a)
    };
    let (q1, v1, a1) = eval(0.0, &hip);
    let (q2, v2, a2) = eval(-0.6, &knee);
    (State::from_array([q1, q2, v1, v2]), [a1, a2])
}

/// Largest |q̈_d| of the gait reference per joint, sampled finely.
pub fn max_reference_acceleration() -> [f64; 2] {
    let mut m = [0.0f64; 2];
    for k in 0..20_000 {
        let (_, a) = gait_sample(k as f64 * 1.2333 / 20_000.0);
        m[0] = m[0].max(a[0].abs());
        m[1] = m[1].max(a[1].abs());
    }
    m
}

/// The three controllers with the paper's parameters (and exoctl's documented defaults).
pub fn paper_controllers() -> Vec<ControllerConfig> {
    vec![
        ControllerConfig::Csmc(CsmcParams::default()),
        ControllerConfig::Ftsmc(FtsmcParams::default()),
        ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
    ]
}

/// A run of `controller` on the paper's subject (nominal = true leg), default plant,
/// T = 1 ms, from `x0`, under `disturbance`.
pub fn scenario(controller: ControllerConfig, disturbance: Disturbance, x0: State) -> Scenario {
    let leg = LegParams::paper_subject();
    Scenario {
        nominal: leg,
        true_leg: leg,
        controller,
        plant: Some(PlantKind::default()),
        disturbance,
        x0,
        dt: PAPER_DT,
    }
}

/// A validated job.
pub fn job(scenario: Scenario, safety: Safety, reference: &[State]) -> Job {
    Job::new(scenario, safety, reference.into()).expect("a valid job")
}

/// Runs `job` on its built-in plant into a fresh trace.
pub fn run_job(job: &Job) -> (Trace, Result<(), Error>) {
    let mut trace = Trace::default();
    let result = job.run(&mut trace, RunOptions::default());
    (trace, result)
}

/// Every series of a trace, to the bit.
pub fn trace_bits(tr: &Trace) -> Vec<u64> {
    let mut v: Vec<f64> = tr.t().to_vec();
    for series in [
        tr.q(),
        tr.qd(),
        tr.q_ref(),
        tr.qd_ref(),
        tr.tau(),
        tr.s(),
        tr.disturbance(),
    ] {
        v.extend_from_slice(series[0]);
        v.extend_from_slice(series[1]);
    }
    v.iter().map(|x| x.to_bits()).collect()
}
