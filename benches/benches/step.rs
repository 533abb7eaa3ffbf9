//! Per-step latency of exo-core's hot paths, and the paper scenario end to end.
//!
//! Run: `cargo bench -p exo-bench --bench step`; `python scripts/bench.py` runs it and
//! prints the table of BENCHMARKS.md (ns per step, ns per memory term).
//!
//! Benchmark ids (`group/name`):
//! - `controller/{csmc,ftsmc}`, `controller/afoftsmc_{exact,soe}_L{L}`: one `step`.
//! - `gl/exact_L{L}`, `gl/soe_L{L}`: one two-channel `push` of the fractional operator.
//! - `model/discrete_affine` (f and b), `model/discrete_step`, `model/continuous_step`
//!   (one RK4 step per period), `model/continuous_step_default` (the default plant,
//!   `DEFAULT_SUBSTEPS` RK4 steps per period).
//! - `scenario/paper_3x3000`: the three controllers on the paper's 3 s scenario with the
//!   continuous plant, including building them and the traces.
//! - `batch/paper_{controller}_x64`: 64 such runs of one controller through
//!   `simulate_batch` on every core (criterion reports runs per second).

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use exo_core::fractional::{GlOperator, SoeOperator};
use exo_core::prelude::*;
use nalgebra::Vector2;

/// Memories of the exact-kernel benches (the list).
const EXACT_MEMORIES: [usize; 5] = [10, 100, 1000, 3000, 10_000];
/// Memories of the SOE benches: its cost should not depend on them.
const SOE_MEMORIES: [usize; 6] = [100, 1000, 10_000, 100_000, 1_000_000, 10_000_000];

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

fn bench_controller(g: &mut BenchmarkGroup<'_, WallTime>, name: &str, mut ctrl: AnyController) {
    let x = State::from_array([0.05, -0.2, 0.1, -0.3]);
    let refs: Vec<State> = (0..1024).map(reference).collect();
    let mut k = 0usize;
    g.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) & 1023;
            black_box(ctrl.step(black_box(&x), &refs[k], &refs[(k + 1) & 1023]))
        })
    });
}

fn controllers(c: &mut Criterion) {
    let leg = LegParams::paper_subject();
    let build = |cfg: ControllerConfig| cfg.build(leg, PAPER_DT).unwrap();
    let mut g = c.benchmark_group("controller");
    let g = &mut g;
    bench_controller(
        g,
        "csmc",
        build(ControllerConfig::Csmc(CsmcParams::default())),
    );
    bench_controller(
        g,
        "ftsmc",
        build(ControllerConfig::Ftsmc(FtsmcParams::default())),
    );
    for memory in EXACT_MEMORIES {
        let cfg = ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory,
            ..Default::default()
        });
        bench_controller(g, &format!("afoftsmc_exact_L{memory}"), build(cfg));
    }
    for memory in SOE_MEMORIES {
        let cfg = ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory,
            fractional_kernel: FractionalKernel::Soe,
            ..Default::default()
        });
        bench_controller(g, &format!("afoftsmc_soe_L{memory}"), build(cfg));
    }
}

fn fractional(c: &mut Criterion) {
    let mut g = c.benchmark_group("gl");
    for memory in EXACT_MEMORIES {
        let mut gl = GlOperator::<2>::new(-1.7, memory, PAPER_DT).unwrap();
        let mut v = 0.0;
        g.bench_function(format!("exact_L{memory}"), |b| {
            b.iter(|| {
                v += 1e-3;
                black_box(gl.push(black_box([v, -v])))
            })
        });
    }
    for memory in SOE_MEMORIES {
        let mut gl = SoeOperator::<2>::new(-1.7, memory, PAPER_DT).unwrap();
        let mut v = 0.0;
        g.bench_function(format!("soe_L{memory}"), |b| {
            b.iter(|| {
                v += 1e-3;
                black_box(gl.push(black_box([v, -v])))
            })
        });
    }
}

fn models(c: &mut Criterion) {
    let leg = LegParams::paper_subject();
    let model = DiscreteModel::new(leg, PAPER_DT).unwrap();
    let plant = ContinuousPlant::new(leg, PAPER_DT, 1).unwrap();
    let plant_default = ContinuousPlant::new(leg, PAPER_DT, DEFAULT_SUBSTEPS).unwrap();
    let x = State::from_array([0.2, -0.5, 1.0, -2.0]);
    let u = Vector2::new(10.0, -3.0);
    let mut g = c.benchmark_group("model");
    g.bench_function("discrete_affine", |b| {
        b.iter(|| black_box(model.affine(black_box(&x))))
    });
    g.bench_function("discrete_step", |b| {
        b.iter(|| black_box(model.step(black_box(&x), black_box(&u))))
    });
    g.bench_function("continuous_step", |b| {
        b.iter(|| black_box(plant.step(black_box(&x), black_box(&u))))
    });
    g.bench_function("continuous_step_default", |b| {
        b.iter(|| black_box(plant_default.step(black_box(&x), black_box(&u))))
    });
}

/// The paper's scenario as `Scenario.paper()` builds it, with the synthetic reference.
fn paper_scenario(controller: ControllerConfig) -> Scenario {
    let leg = LegParams::paper_subject();
    let mut x0 = reference(0);
    x0.q[1] -= 0.0529;
    Scenario {
        nominal: leg,
        true_leg: leg,
        controller,
        plant: Some(PlantKind::default()),
        disturbance: Disturbance::PAPER,
        x0,
        dt: PAPER_DT,
    }
}

fn scenario(c: &mut Criterion) {
    let refs: std::sync::Arc<[State]> = (0..=3000).map(reference).collect();
    let jobs: Vec<Job> = [
        ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
        ControllerConfig::Csmc(CsmcParams::default()),
        ControllerConfig::Ftsmc(FtsmcParams::default()),
    ]
    .into_iter()
    .map(|c| Job::new(paper_scenario(c), Safety::NONE, refs.clone()).unwrap())
    .collect();
    let mut group = c.benchmark_group("scenario");
    group.sample_size(30);
    group.bench_function("paper_3x3000", |b| {
        b.iter(|| {
            for job in &jobs {
                let mut trace = Trace::new(3000).unwrap();
                black_box(job)
                    .run(&mut trace, RunOptions::default())
                    .unwrap();
                black_box(&trace);
            }
        })
    });
    group.finish();
}

/// Runs per second of `simulate_batch` on the paper's scenario, each controller alone
/// (a run = one controller, 3000 steps, default continuous plant).
fn batch(c: &mut Criterion) {
    let refs: std::sync::Arc<[State]> = (0..=3000).map(reference).collect();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut group = c.benchmark_group("batch");
    group.sample_size(10);
    const RUNS: usize = 64;
    group.throughput(Throughput::Elements(RUNS as u64));
    for (name, cfg) in [
        (
            "afoftsmc",
            ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
        ),
        ("csmc", ControllerConfig::Csmc(CsmcParams::default())),
        ("ftsmc", ControllerConfig::Ftsmc(FtsmcParams::default())),
    ] {
        let job = Job::new(paper_scenario(cfg), Safety::NONE, refs.clone()).unwrap();
        let jobs = vec![job; RUNS];
        // Each run's trace is read (its final state) and the trace reused, as exoctl's
        // batch does.
        group.bench_function(format!("paper_{name}_x{RUNS}"), |b| {
            b.iter(|| {
                black_box(simulate_batch(
                    black_box(&jobs),
                    Trace::default,
                    |_, tr, r| (r, tr.q()[1].last().copied()),
                    &stop,
                ))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, controllers, fractional, models, scenario, batch);
criterion_main!(benches);
