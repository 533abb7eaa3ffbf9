//! A controller's state under bad samples and snapshots: a refused (non-finite) sample
//! changes nothing, and a restored snapshot continues bit for bit.

mod common;

use exo_core::control::{ControllerState, STATE_VERSION, Snapshot};
use exo_core::prelude::*;
use proptest::prelude::*;

/// `(x(k), x_d(k), x_d(k+1))` of a closed-loop CSMC run on the gait under the paper's
/// disturbance, from an initial knee error: realistic, varying controller inputs.
fn samples(n: usize) -> Vec<[State; 3]> {
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(n, PAPER_DT);
    let plant = PlantModel::new(PlantKind::Continuous { substeps: 1 }, leg, PAPER_DT).unwrap();
    let mut ctrl = ControllerConfig::Csmc(CsmcParams::default())
        .build(leg, PAPER_DT)
        .unwrap();
    let mut x = reference[0];
    x.q[1] -= 0.05;
    (0..n)
        .map(|k| {
            let sample = [x, reference[k], reference[k + 1]];
            let tau = ctrl.step(&x, &reference[k], &reference[k + 1]).tau;
            x = plant.step(&x, &(tau + Disturbance::PAPER.at(k, PAPER_DT)));
            assert!(x.is_finite());
            sample
        })
        .collect()
}

fn afoftsmc(memory: usize, kernel: FractionalKernel, at: FractionalAt) -> ControllerConfig {
    ControllerConfig::Afoftsmc(AfoftsmcParams {
        memory,
        fractional_kernel: kernel,
        fractional_at: at,
        ..Default::default()
    })
}

/// Every controller and kernel. The SOE memory of 300 samples (tail E = 269) makes its
/// FIFO full and its shadow states take over every 269 steps, so a state piece a restore
/// dropped changes the output within 200 steps; 10⁵ is the long-memory case.
fn configs() -> Vec<(&'static str, ControllerConfig)> {
    use FractionalAt::{Current, Next};
    use FractionalKernel::{Exact, Soe};
    vec![
        ("csmc", ControllerConfig::Csmc(CsmcParams::default())),
        ("ftsmc", ControllerConfig::Ftsmc(FtsmcParams::default())),
        (
            "ftsmc literal",
            ControllerConfig::Ftsmc(FtsmcParams {
                law: FtsmcLaw::Literal,
                ..Default::default()
            }),
        ),
        ("afoftsmc exact L=100", afoftsmc(100, Exact, Next)),
        ("afoftsmc exact L=100 at k", afoftsmc(100, Exact, Current)),
        ("afoftsmc soe L=300", afoftsmc(300, Soe, Next)),
        ("afoftsmc soe L=300 at k", afoftsmc(300, Soe, Current)),
        ("afoftsmc soe L=1e5", afoftsmc(100_000, Soe, Next)),
    ]
}

fn build(cfg: &ControllerConfig) -> AnyController {
    cfg.build(LegParams::paper_subject(), PAPER_DT).unwrap()
}

fn limited(cfg: &ControllerConfig) -> Limited<AnyController> {
    Limited::new(build(cfg), ActuatorLimits::EXOSKELETON, PAPER_DT).unwrap()
}

fn bits(o: &ControlOutput) -> [u64; 4] {
    [o.tau[0], o.tau[1], o.s[0], o.s[1]].map(f64::to_bits)
}

const INPUTS: [&str; 3] = ["x", "x_ref", "x_ref_next"];
const BAD: [f64; 3] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];

/// Bad sample number `i`: one of the 3 × 4 × 3 (input, component, value) choices set in
/// the good sample `s`.
fn corrupt(s: &[State; 3], i: usize) -> ([State; 3], usize, usize, f64) {
    let (input, component, value) = (i % 3, (i / 3) % 4, BAD[(i / 12) % 3]);
    let mut bad = *s;
    let mut a = bad[input].to_array();
    a[component] = value;
    bad[input] = State::from_array(a);
    (bad, input, component, value)
}

/// Steps two controllers made by `make` through the same good samples, one of them with
/// a bad sample before every 7th: every refusal must name its input and leave the state
/// as it was, and the good samples' outputs must agree to the bit.
fn assert_refusals_change_nothing<C: Snapshot>(name: &str, make: impl Fn() -> C) {
    let samples = samples(1500);
    let mut clean = make();
    let mut dirty = make();
    let mut refused = 0;
    for (k, s) in samples.iter().enumerate() {
        if k % 7 == 3 {
            let (bad, input, component, value) = corrupt(s, k / 7);
            let before = dirty.snapshot();
            match dirty.try_step(&bad[0], &bad[1], &bad[2]) {
                Err(Error::NonFiniteInput {
                    input: i,
                    component: c,
                    value: v,
                }) => {
                    assert_eq!((i, c), (INPUTS[input], component), "{name}");
                    assert_eq!(v.to_bits(), value.to_bits(), "{name}");
                }
                other => panic!("{name}: step {k}: {other:?}"),
            }
            // `step` refuses the same way, with all-NaN output.
            let out = dirty.step(&bad[0], &bad[1], &bad[2]);
            assert!(out.tau.iter().chain(out.s.iter()).all(|v| v.is_nan()));
            assert!(
                dirty.snapshot() == before,
                "{name}: step {k} changed the state"
            );
            refused += 1;
        }
        let want = clean.try_step(&s[0], &s[1], &s[2]).unwrap();
        let got = dirty.try_step(&s[0], &s[1], &s[2]).unwrap();
        assert_eq!(bits(&got), bits(&want), "{name}: step {k}");
    }
    assert!(refused > 3 * 36, "every bad-input kind at least 3 times");
    assert!(clean.snapshot() == dirty.snapshot(), "{name}");
}

#[test]
fn a_refused_sample_changes_nothing() {
    for (name, cfg) in configs() {
        assert_refusals_change_nothing(name, || build(&cfg));
    }
}

#[test]
fn a_refused_sample_leaves_the_previous_torque_of_limited() {
    // The snapshot of a `Limited` controller includes its previous torque.
    for (name, cfg) in configs() {
        assert_refusals_change_nothing(name, || limited(&cfg));
    }
}

#[cfg(feature = "std")]
#[test]
fn timed_passes_refusals_through() {
    let cfg = afoftsmc(100, FractionalKernel::Exact, FractionalAt::Next);
    let samples = samples(300);
    let mut laps = vec![0u64; 600];
    let mut clean = build(&cfg);
    let mut timed = exo_core::timing::Timed::new(build(&cfg), &mut laps);
    for (k, s) in samples.iter().enumerate() {
        let (bad, ..) = corrupt(s, k);
        assert!(matches!(
            timed.try_step(&bad[0], &bad[1], &bad[2]),
            Err(Error::NonFiniteInput { .. })
        ));
        let want = clean.step(&s[0], &s[1], &s[2]);
        assert_eq!(bits(&timed.step(&s[0], &s[1], &s[2])), bits(&want));
    }
    // A refused step is timed like any other.
    assert_eq!(timed.recorded(), 600);
}

#[test]
fn absurd_finite_samples_are_refused_like_non_finite_ones() {
    // Finite samples near 1e308 would overflow the errors the laws compute and store;
    // anything beyond ±MAX_SAMPLE is refused, and the bound itself is accepted.
    let s = samples(50);
    let huge = State::from_array([0.0, 1.7e308, 0.0, 0.0]);
    let minus = State::from_array([0.0, -1.7e308, 0.0, 0.0]);
    let fast = State::from_array([0.0, 0.0, 0.0, -1.0000001e6]);
    let edge = State::from_array([MAX_SAMPLE, -MAX_SAMPLE, MAX_SAMPLE, -MAX_SAMPLE]);
    for (name, cfg) in configs() {
        let mut c = build(&cfg);
        for x in &s[..40] {
            c.step(&x[0], &x[1], &x[2]);
        }
        let before = c.snapshot();
        for (x, x_ref, input, component, value) in [
            (&huge, &minus, "x", 1, 1.7e308),
            (&s[40][0], &minus, "x_ref", 1, -1.7e308),
            (&s[40][0], &fast, "x_ref", 3, -1.0000001e6),
        ] {
            let err = c.try_step(x, x_ref, &s[40][2]).unwrap_err();
            assert_eq!(
                err,
                Error::NonFiniteInput {
                    input,
                    component,
                    value
                },
                "{name}"
            );
        }
        assert!(c.snapshot() == before, "{name}");
        assert!(c.try_step(&edge, &edge, &edge).is_ok(), "{name}");
    }
}

#[test]
fn the_message_names_the_input_and_component() {
    let mut c = build(&ControllerConfig::Csmc(CsmcParams::default()));
    let good = State::from_array([0.0; 4]);
    let bad = State::from_array([0.0, 0.0, f64::NAN, 0.0]);
    let err = c.try_step(&good, &bad, &good).unwrap_err();
    assert_eq!(
        err.to_string(),
        "controller input `x_ref[2]` = NaN: not finite or beyond ±1e6 (MAX_SAMPLE); the sample was refused and the controller is unchanged"
    );
}

/// Runs `a` for `k0` samples, restores its snapshot into a fresh `b` and requires both
/// to give bit-identical outputs for the next 200 samples.
fn assert_restore_continues<C: Snapshot>(name: &str, k0: usize, make: impl Fn() -> C) {
    let samples = samples(k0 + 200);
    let mut a = make();
    for s in &samples[..k0] {
        a.try_step(&s[0], &s[1], &s[2]).unwrap();
    }
    let snap = a.snapshot();
    assert_eq!(snap.version, STATE_VERSION);
    let mut b = make();
    b.restore(&snap).unwrap();
    assert!(b.snapshot() == snap, "{name}: round trip");
    let mut fresh = make();
    for (k, s) in samples[k0..].iter().enumerate() {
        let want = a.try_step(&s[0], &s[1], &s[2]).unwrap();
        assert_eq!(
            bits(&b.try_step(&s[0], &s[1], &s[2]).unwrap()),
            bits(&want),
            "{name}: step {k} after the restore"
        );
        fresh.try_step(&s[0], &s[1], &s[2]).unwrap();
    }
    assert!(a.snapshot() == b.snapshot(), "{name}");
    if name.starts_with("afo") {
        // The memory matters: a controller without it gives another state.
        assert!(fresh.snapshot() != a.snapshot(), "{name}");
    }
}

#[test]
fn a_restored_snapshot_continues_bit_for_bit() {
    // k0 = 1000: with L = 300 the SOE shadow states take over 75 steps after the restore
    // (1001 pushes, 1001 mod 269 = 194), and the exact ring has wrapped 9 times.
    for (name, cfg) in configs() {
        assert_restore_continues(name, 1000, || build(&cfg));
        assert_restore_continues(name, 1000, || limited(&cfg));
    }
}

#[test]
fn a_restore_that_does_not_fit_is_refused() {
    let samples = samples(120);
    let soe = afoftsmc(300, FractionalKernel::Soe, FractionalAt::Next);
    let exact = afoftsmc(100, FractionalKernel::Exact, FractionalAt::Next);
    let mut a = build(&soe);
    for s in &samples {
        a.step(&s[0], &s[1], &s[2]);
    }
    let good = a.snapshot();
    let fresh = build(&soe).snapshot();
    let what = |state: &ControllerState, into: &ControllerConfig| -> Error {
        let mut c = build(into);
        for s in &samples[..10] {
            c.step(&s[0], &s[1], &s[2]);
        }
        let err = c.restore(state).unwrap_err();
        // Never half-restored: reset, as if just built.
        assert!(c.snapshot() == build(into).snapshot(), "{err:?}");
        err
    };
    let invalid = |err: Error| match err {
        Error::InvalidState { what, .. } => what,
        other => panic!("{other:?}"),
    };

    let mut s = good.clone();
    s.version = STATE_VERSION + 1;
    assert_eq!(invalid(what(&s, &soe)), "state format version");
    // What checks a state's shape depends on its parts, so only the start of each name.
    let csmc = ControllerConfig::Csmc(CsmcParams::default());
    assert!(invalid(what(&good, &csmc)).starts_with("controller tag"));
    assert!(invalid(what(&build(&csmc).snapshot(), &soe)).starts_with("controller tag"));
    assert!(invalid(what(&good, &exact)).starts_with("fractional kernel tag"));
    let other_memory = afoftsmc(301, FractionalKernel::Soe, FractionalAt::Next);
    assert_eq!(invalid(what(&good, &other_memory)), "SOE memory (samples)");
    let other_order = ControllerConfig::Afoftsmc(AfoftsmcParams {
        lambda: -1.5,
        memory: 300,
        fractional_kernel: FractionalKernel::Soe,
        ..Default::default()
    });
    assert_eq!(
        invalid(what(&good, &other_order)),
        "SOE order lambda (f64 bits)"
    );
    let at_k = afoftsmc(300, FractionalKernel::Soe, FractionalAt::Current);
    assert_eq!(invalid(what(&good, &at_k)), "AFOFTSMC prediction flag");
    assert_eq!(fresh.counters.len(), good.counters.len());

    let mut s = good.clone();
    s.values.pop();
    assert_eq!(invalid(what(&s, &soe)), "number of values (too few)");
    let mut s = good.clone();
    s.values.push(0.0);
    assert_eq!(invalid(what(&s, &soe)), "number of values");
    let mut s = good.clone();
    s.counters.truncate(4);
    assert_eq!(invalid(what(&s, &soe)), "number of counters (too few)");
    let mut s = good.clone();
    s.counters.push(0);
    assert_eq!(invalid(what(&s, &soe)), "number of counters");
    // Counters: tag, flag, kernel, memory, window, exponentials, λ, head, FIFO, epoch.
    for (i, what_) in [
        (7, "SOE ring head (must be below)"),
        (8, "SOE FIFO position (must be below)"),
        (9, "SOE shadow epoch (must be below)"),
    ] {
        let mut s = good.clone();
        s.counters[i] = 269;
        if i == 7 {
            s.counters[i] = 32;
        }
        assert_eq!(invalid(what(&s, &soe)), what_);
    }
    let mut s = good.clone();
    s.values[17] = f64::NAN;
    assert!(matches!(
        what(&s, &soe),
        Error::InvalidParam {
            name: "saved controller state",
            ..
        }
    ));
    let mut e = build(&exact);
    let mut s = e.snapshot();
    s.counters[4] = 101;
    assert_eq!(
        invalid(e.restore(&s).unwrap_err()),
        "GL ring head (must be below)"
    );
    let msg = what(&good, &csmc).to_string();
    assert!(
        msg.starts_with("saved controller state does not fit this controller: controller tag"),
        "{msg}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Whatever is done to a state, restoring it either works or fails with an error, and
    /// the controller keeps stepping without a panic.
    #[test]
    fn a_mangled_state_never_panics(
        soe in any::<bool>(),
        counter in 0usize..16,
        counter_value in prop_oneof![0u64..400, any::<u64>()],
        value_index in 0usize..2000,
        value in prop_oneof![Just(f64::NAN), Just(1e300), -1.0f64..1.0],
        keep_counters in 0usize..16,
        keep_values in 0usize..4000,
    ) {
        let kernel = if soe { FractionalKernel::Soe } else { FractionalKernel::Exact };
        let cfg = afoftsmc(300, kernel, FractionalAt::Next);
        let samples = samples(60);
        let mut a = limited(&cfg);
        for s in &samples[..50] {
            a.step(&s[0], &s[1], &s[2]);
        }
        let mut s = a.snapshot();
        if let Some(c) = s.counters.get_mut(counter) {
            *c = counter_value;
        }
        let n = s.values.len();
        s.values[value_index % n] = value;
        s.counters.truncate(keep_counters.max(s.counters.len() / 2 + counter % 2));
        if keep_values < n {
            s.values.truncate(keep_values.max(n - 3));
        }
        let mut b = limited(&cfg);
        match b.restore(&s) {
            Ok(()) => prop_assert!(b.snapshot() == s),
            Err(_) => prop_assert!(b.snapshot() == limited(&cfg).snapshot()),
        }
        for x in &samples[50..] {
            // Stepping a restored controller must not panic; its output may be anything.
            let _ = b.try_step(&x[0], &x[1], &x[2]);
        }
    }
}
