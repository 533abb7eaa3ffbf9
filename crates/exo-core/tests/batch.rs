//! `simulate_batch`: outcomes in input order, bit-identical to single runs whatever the
//! number of threads, one failing job isolated in its own outcome.

mod common;

use exo_core::prelude::*;

/// A mixed batch: every controller, both plants, model mismatch, a few gains, the SOE
/// kernel, safety limits, and two runs that fail (one diverges, one is refused).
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
                plant,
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
    // A refused configuration: a reaching rate outside (0, 1/dt).
    let refused = Scenario {
        controller: ControllerConfig::Csmc(CsmcParams {
            q_c: [-1.0, 0.6],
            ..Default::default()
        }),
        ..base
    };
    scenarios.insert(7, refused);
    safeties.insert(7, Safety::NONE);
    (scenarios, safeties)
}

fn jobs<'a>(sc: &'a [Scenario], sf: &'a [Safety], reference: &'a [State]) -> Vec<Job<'a>> {
    sc.iter()
        .zip(sf)
        .map(|(scenario, safety)| Job {
            scenario,
            safety,
            reference,
        })
        .collect()
}

/// Every series of every trace, to the bit.
fn assert_identical(a: &Outcome, b: &Outcome, i: usize) {
    assert_eq!(a.result, b.result, "job {i}");
    assert_eq!(a.trace.len(), b.trace.len(), "job {i}");
    for (x, y) in [
        (&a.trace.t, &b.trace.t),
        (&a.trace.q, &b.trace.q),
        (&a.trace.qd, &b.trace.qd),
        (&a.trace.tau, &b.trace.tau),
        (&a.trace.s, &b.trace.s),
        (&a.trace.disturbance, &b.trace.disturbance),
    ] {
        let bits = |v: &Vec<f64>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(x), bits(y), "job {i}");
    }
}

#[test]
fn batch_equals_single_runs_in_input_order() {
    let reference = common::gait_reference(1500, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs = jobs(&sc, &sf, &reference);
    let batch = simulate_batch(&jobs);
    assert_eq!(batch.len(), jobs.len());
    for (i, (job, got)) in jobs.iter().zip(&batch).enumerate() {
        let mut trace = Trace::new(1500);
        let result = simulate_with(job.scenario, job.safety, &reference, &mut trace);
        assert_identical(got, &Outcome { trace, result }, i);
    }
    // The failures stay in their own slots; every other run finished.
    assert!(matches!(batch[3].result, Err(Error::Diverged { .. })));
    assert!(batch[3].trace.len() < 10);
    assert!(matches!(
        batch[7].result,
        Err(Error::InvalidParam { name: "q_c", .. })
    ));
    let finished = batch.iter().filter(|o| o.result.is_ok()).count();
    assert_eq!(finished, batch.len() - 2);
    assert!(simulate_batch(&[]).is_empty());
}

#[cfg(feature = "parallel")]
#[test]
fn batch_is_bit_identical_on_one_and_two_threads() {
    let reference = common::gait_reference(1500, PAPER_DT);
    let (sc, sf) = jobs_data();
    let jobs = jobs(&sc, &sf, &reference);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| simulate_batch(&jobs))
    };
    let (one, two, four) = (on(1), on(2), on(4));
    for i in 0..jobs.len() {
        assert_identical(&one[i], &two[i], i);
        assert_identical(&one[i], &four[i], i);
    }
}

#[test]
fn batch_map_reuses_scratch_and_equals_full_traces() {
    // Jobs of different lengths, so that the per-thread scratch trace is both reused and
    // replaced by a larger one.
    let short = common::gait_reference(300, PAPER_DT);
    let long = common::gait_reference(1200, PAPER_DT);
    let (sc, sf) = jobs_data();
    let mut jobs = Vec::new();
    for (i, (scenario, safety)) in sc.iter().zip(&sf).enumerate() {
        let reference: &[State] = if i % 3 == 0 { &long } else { &short };
        jobs.push(Job {
            scenario,
            safety,
            reference,
        });
    }
    let full = simulate_batch(&jobs);
    let kept = simulate_batch_map(&jobs, |tr, result| {
        let q: Vec<u64> = [tr.joint(&tr.q, 0), tr.joint(&tr.q, 1)]
            .concat()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        (tr.len(), q, result)
    });
    for (i, (f, (len, q, result))) in full.iter().zip(kept).enumerate() {
        assert_eq!(f.result, result, "job {i}");
        assert_eq!(f.trace.len(), len, "job {i}");
        let want: Vec<u64> = [f.trace.joint(&f.trace.q, 0), f.trace.joint(&f.trace.q, 1)]
            .concat()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        assert_eq!(q, want, "job {i}");
    }
}
