//! `simulate_batch`: outcomes in input order, bit-identical to single runs whatever the
//! number of threads, one failing job isolated in its own slot, a stop flag honoured.

mod common;

use std::sync::atomic::AtomicBool;

use exo_core::prelude::*;

/// A mixed batch: every controller, both plants, model mismatch, a few gains, the SOE
/// kernel, safety limits, and a run that diverges.
fn jobs_data() -> (Vec<Scenario>, Vec<Safety>) {
    let leg = LegParams::paper_subject();
    let heavy = LegParams {
        m2: leg.m2 * 1.3,
        ..leg
    };
    let reference = common::gait_reference(1, PAPER_DT);
    let mut x0 = reference[0];
    x0.q[1] -= 0.05;
    let base = common::scenario(
        ControllerConfig::Csmc(CsmcParams::default()),
        Disturbance::PAPER,
        x0,
    );
    let mut scenarios = Vec::new();
    let mut safeties = Vec::new();
    for (i, controller) in [
        ControllerConfig::Csmc(CsmcParams::default()),
        ControllerConfig::Ftsmc(FtsmcParams::default()),
        ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
        ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory: 400,
            fractional_kernel: FractionalKernel::Soe,
            ..Default::default()
        }),
        ControllerConfig::Csmc(CsmcParams {
            q_c: [5.0, 15.0],
            ..Default::default()
        }),
    ]
    .into_iter()
    .enumerate()
    {
        for plant in [PlantKind::default(), PlantKind::Discrete] {
            scenarios.push(Scenario {
                controller: controller.clone(),
                plant: Some(plant),
                true_leg: if i % 2 == 0 { leg } else { heavy },
                ..base.clone()
            });
            safeties.push(if i == 1 {
                Safety {
                    actuator: ActuatorLimits::EXOSKELETON,
                    joint_range: None,
                }
            } else {
                Safety::NONE
            });
        }
    }
    // A disturbance that overflows the state in the first step.
    let mut broken = base.clone();
    broken.disturbance = Disturbance::PaperSin { amplitude: 1e308 };
    scenarios.insert(3, broken);
    safeties.insert(3, Safety::NONE);
    (scenarios, safeties)
}

fn jobs(sc: &[Scenario], sf: &[Safety], reference: &[State]) -> Vec<Job> {
    sc.iter()
        .zip(sf)
        .map(|(scenario, safety)| common::job(scenario.clone(), *safety, reference))
        .collect()
}

/// A batch of full traces.
fn batch(jobs: &[Job]) -> Vec<(Trace, Result<(), Error>)> {
    let flag = AtomicBool::new(false);
    simulate_batch(
        jobs,
        Trace::default,
        |_, tr, result| (tr.clone(), result),
        &flag,
    )
}

/// Every series of every trace, to the bit.
fn assert_identical(a: &(Trace, Result<(), Error>), b: &(Trace, Result<(), Error>), i: usize) {
    assert_eq!(a.1, b.1, "job {i}");
    assert_eq!(a.0.len(), b.0.len(), "job {i}");
    assert_eq!(
        common::trace_bits(&a.0),
        common::trace_bits(&b.0),
        "job {i}"
    );
}

#[test]
fn batch_equals_single_runs_in_input_order() {
    let reference = common::gait_reference(1500, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs = jobs(&sc, &sf, &reference);
    let got = batch(&jobs);
    assert_eq!(got.len(), jobs.len());
    for (i, (job, got)) in jobs.iter().zip(&got).enumerate() {
        assert_identical(got, &common::run_job(job), i);
    }
    // The failure stays in its own slot; every other run finished.
    assert!(matches!(got[3].1, Err(Error::Diverged { .. })));
    assert!(got[3].0.len() < 10);
    let finished = got.iter().filter(|o| o.1.is_ok()).count();
    assert_eq!(finished, got.len() - 1);
    assert!(batch(&[]).is_empty());
}

#[cfg(feature = "parallel")]
#[test]
fn batch_is_bit_identical_on_one_two_and_four_threads() {
    let reference = common::gait_reference(1500, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs = jobs(&sc, &sf, &reference);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| batch(&jobs))
    };
    let (one, two, four) = (on(1), on(2), on(4));
    for i in 0..jobs.len() {
        assert_identical(&one[i], &two[i], i);
        assert_identical(&one[i], &four[i], i);
    }
}

#[test]
fn reused_recorders_equal_fresh_traces() {
    // Jobs of different lengths, so that a reused trace is both reused and grown.
    let short = common::gait_reference(300, PAPER_DT);
    let long = common::gait_reference(1200, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs: Vec<Job> = sc
        .iter()
        .zip(&sf)
        .enumerate()
        .map(|(i, (scenario, safety))| {
            let reference: &[State] = if i % 3 == 0 { &long } else { &short };
            common::job(scenario.clone(), *safety, reference)
        })
        .collect();
    let kept = batch(&jobs);
    for (i, (job, got)) in jobs.iter().zip(&kept).enumerate() {
        assert_identical(got, &common::run_job(job), i);
    }
}

#[test]
fn a_set_stop_flag_interrupts_every_run() {
    let reference = common::gait_reference(300, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs = jobs(&sc, &sf, &reference);
    let flag = AtomicBool::new(true);
    let got = simulate_batch(&jobs, || (), |_, _, r| r, &flag);
    assert!(
        got.iter()
            .all(|r| matches!(r, Err(Error::Interrupted { step: 0, .. }))),
        "{got:?}"
    );
}
