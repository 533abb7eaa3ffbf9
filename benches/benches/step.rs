//! Per-step latency of exo-core's hot paths.
//!
//! Run: `cargo bench -p exo-bench --bench step`. Results are recorded in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_core::prelude::*;
use nalgebra::Vector2;

fn reference(k: usize) -> State {
    // A smooth gait-like reference; the exact shape does not matter for latency.
    let t = k as f64 * PAPER_DT;
    let w = 2.0 * std::f64::consts::PI / 1.2333;
    State::from_array([
        0.3 * (w * t).sin(),
        -0.6 + 0.5 * (w * t).cos(),
        0.3 * w * (w * t).cos(),
        -0.5 * w * (w * t).sin(),
    ])
}

fn bench_controller(c: &mut Criterion, name: &str, mut ctrl: AnyController) {
    let x = State::from_array([0.05, -0.2, 0.1, -0.3]);
    let refs: Vec<State> = (0..1024).map(reference).collect();
    let mut k = 0usize;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(ctrl.step(black_box(&x), &refs[k], &refs[(k + 1) & 1023]))
        })
    });
}

fn controllers(c: &mut Criterion) {
    let leg = LegParams::paper_subject();
    let build = |cfg: ControllerConfig| cfg.build(leg, PAPER_DT).unwrap();
    bench_controller(
        c,
        "csmc_step",
        build(ControllerConfig::Csmc(CsmcParams::default())),
    );
    bench_controller(
        c,
        "ftsmc_step",
        build(ControllerConfig::Ftsmc(FtsmcParams::default())),
    );
    for memory in [10, 100, 1000, 3000, 10000] {
        let cfg = ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory,
            ..Default::default()
        });
        bench_controller(c, &format!("afoftsmc_step_L{memory}"), build(cfg));
    }
}

fn models(c: &mut Criterion) {
    let leg = LegParams::paper_subject();
    let model = DiscreteModel::new(leg, PAPER_DT).unwrap();
    let plant = ContinuousPlant::new(leg, PAPER_DT, 1).unwrap();
    let x = State::from_array([0.2, -0.5, 1.0, -2.0]);
    let u = Vector2::new(10.0, -3.0);
    c.bench_function("discrete_affine", |b| {
        b.iter(|| black_box(model.affine(black_box(&x))))
    });
    c.bench_function("continuous_plant_step", |b| {
        b.iter(|| black_box(plant.step(black_box(&x), black_box(&u))))
    });
    let mut gl = GlOperator::<2>::new(-1.7, 3000, PAPER_DT).unwrap();
    let mut v = 0.0;
    c.bench_function("gl_push_L3000", |b| {
        b.iter(|| {
            v += 1e-3;
            black_box(gl.push(black_box([v, -v])))
        })
    });
}

criterion_group!(benches, controllers, models);
criterion_main!(benches);
