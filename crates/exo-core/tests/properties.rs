//! Property tests: the reaching-law identity from random states, GL time shift.

use exo_core::fractional::GlOperator;
use exo_core::math::sgn;
use exo_core::prelude::*;
use nalgebra::Vector2;
use proptest::prelude::*;

const DT: f64 = 1e-3;

fn state() -> impl Strategy<Value = State> {
    (-1.0f64..1.0, -1.5f64..0.2, -3.0f64..3.0, -5.0f64..5.0)
        .prop_map(|(a, b, c, d)| State::from_array([a, b, c, d]))
}

/// Two steps of `cfg` on its nominal discrete model: s(0), the law's s(1), measured s(1).
fn two_steps(
    cfg: &ControllerConfig,
    x0: State,
    r0: State,
    r1: State,
    r2: State,
) -> (Vector2<f64>, Vector2<f64>) {
    let leg = LegParams::paper_subject();
    let model = DiscreteModel::new(leg, DT).unwrap();
    let mut c = cfg.build(leg, DT).unwrap();
    let out0 = c.step(&x0, &r0, &r1);
    let x1 = model.step(&x0, &out0.tau);
    let out1 = c.step(&x1, &r1, &r2);
    (out0.s, out1.s)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn csmc_reaching_law_from_random_states(x0 in state(), r0 in state(), r1 in state(), r2 in state()) {
        let p = CsmcParams::default();
        let (s0, s1) = two_steps(&ControllerConfig::Csmc(p), x0, r0, r1, r2);
        for i in 0..2 {
            let want = (1.0 - p.q_c[i] * DT) * s0[i] - p.eps[i] * DT * sgn(s0[i]);
            prop_assert!((s1[i] - want).abs() <= 1e-9 * (1.0 + s0[i].abs()));
        }
    }

    #[test]
    fn ftsmc_reaching_law_from_random_states(x0 in state(), r0 in state(), r1 in state(), r2 in state()) {
        let p = FtsmcParams::default();
        let (s0, s1) = two_steps(&ControllerConfig::Ftsmc(p), x0, r0, r1, r2);
        for i in 0..2 {
            let want = (1.0 - p.q_c[i] * DT) * s0[i] - p.eps[i] * DT * sgn(s0[i]);
            prop_assert!((s1[i] - want).abs() <= 1e-9 * (1.0 + s0[i].abs()));
        }
    }

    #[test]
    fn afoftsmc_reaching_law_from_random_states(
        x0 in state(), r0 in state(), r1 in state(), r2 in state(), memory in 1usize..400,
    ) {
        let p = AfoftsmcParams { memory, ..Default::default() };
        let law = Afoftsmc::new(p, LegParams::paper_subject(), DT).unwrap();
        let (s0, s1) = two_steps(&ControllerConfig::Afoftsmc(p), x0, r0, r1, r2);
        let want = law.reaching_law(&s0);
        prop_assert!((s1 - want).amax() <= 1e-9 * (1.0 + s0.amax()), "{s1} vs {want}");
    }

    #[test]
    fn gl_is_time_invariant(
        lambda in -2.0f64..1.0,
        memory in 1usize..50,
        delay in 1usize..30,
        xs in prop::collection::vec(-1.0f64..1.0, 1..120),
    ) {
        // Zero history before the first sample: delaying the input by `delay` samples
        // delays the output by exactly as much.
        let h = 1e-2;
        let mut plain = GlOperator::<1>::new(lambda, memory, h).unwrap();
        let mut delayed = GlOperator::<1>::new(lambda, memory, h).unwrap();
        let y: Vec<f64> = xs.iter().map(|&x| plain.push([x])[0]).collect();
        for _ in 0..delay {
            prop_assert_eq!(delayed.push([0.0])[0], 0.0);
        }
        for (k, &x) in xs.iter().enumerate() {
            let v = delayed.push([x])[0];
            prop_assert!((v - y[k]).abs() <= 1e-12 * (1.0 + y[k].abs()));
        }
    }
}
