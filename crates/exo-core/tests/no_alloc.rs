//! Zero heap allocations in the per-step path: controllers, plants and the runner.
//!
//! Its own test binary, because it installs a counting global allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use exo_core::prelude::*;
use nalgebra::Vector2;

struct Counting;

thread_local! {
    // Per thread, so tests running in parallel do not see each other's allocations.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn count() {
    // `try_with` because the allocator also runs while thread-locals are torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const STEPS: usize = 100_000;

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before);
    drop(v);
}

/// `STEPS` controller and plant steps of `cfg` on each of `plants` allocate nothing.
fn assert_steps_do_not_allocate(cfg: ControllerConfig, plants: &[PlantKind]) {
    let leg = LegParams::paper_subject();
    let dt = PAPER_DT;
    let reference = common::gait_reference(1000, dt);
    for &kind in plants {
        let plant = PlantModel::new(kind, leg, dt).unwrap();
        let mut ctrl = cfg.build(leg, dt).unwrap();
        let mut x = reference[0];
        let before = allocations();
        for k in 0..STEPS {
            let i = k % 1000;
            let out = ctrl.step(&x, &reference[i], &reference[i + 1]);
            x = plant.step(&x, &(out.tau + Disturbance::PAPER.at(k, dt)));
            if !x.is_finite() {
                x = reference[i + 1];
            }
        }
        ctrl.reset();
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{} allocated {} times",
            cfg.name(),
            after - before
        );
    }
}

const BOTH: [PlantKind; 2] = [PlantKind::Continuous { substeps: 1 }, PlantKind::Discrete];

// One test per controller, so that the test threads share the work.

#[test]
fn csmc_steps_do_not_allocate() {
    assert_steps_do_not_allocate(ControllerConfig::Csmc(CsmcParams::default()), &BOTH);
}

#[test]
fn ftsmc_steps_do_not_allocate() {
    assert_steps_do_not_allocate(ControllerConfig::Ftsmc(FtsmcParams::default()), &BOTH);
}

#[test]
fn afoftsmc_steps_do_not_allocate() {
    assert_steps_do_not_allocate(ControllerConfig::Afoftsmc(AfoftsmcParams::default()), &BOTH);
}

#[test]
fn afoftsmc_soe_steps_do_not_allocate() {
    // A memory that makes the SOE kernel's shadow states restart 30 times; the plant
    // does not matter for the controller's allocations.
    let cfg = ControllerConfig::Afoftsmc(AfoftsmcParams {
        memory: 3000,
        fractional_kernel: FractionalKernel::Soe,
        ..Default::default()
    });
    assert_steps_do_not_allocate(cfg, &BOTH[..1]);
}

#[test]
fn fractional_operators_do_not_allocate() {
    // Exact GL inside AFOFTSMC is covered above; here the SOE operator alone, both forms
    // of its kernel (λ < −1 and λ > −1), through many restarts.
    let mut soe = SoeOperator::<2>::new(-1.7, 1000, PAPER_DT).unwrap();
    let mut soe_long = SoeOperator::<2>::new(0.3, 50_000, PAPER_DT).unwrap();
    let before = allocations();
    for k in 0..STEPS {
        let x = [(k as f64 * 1e-3).sin(), (k % 17) as f64];
        soe.push(x);
        soe.replace_latest([x[1], x[0]]);
        soe_long.push(x);
    }
    soe.reset();
    assert_eq!(allocations() - before, 0);
}

#[cfg(feature = "std")]
#[test]
fn timed_steps_do_not_allocate() {
    // `exoctl bench` times each step through this wrapper; timing must not allocate.
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(1000, PAPER_DT);
    let mut laps = vec![0u64; STEPS];
    let inner = ControllerConfig::Afoftsmc(AfoftsmcParams::default())
        .build(leg, PAPER_DT)
        .unwrap();
    let mut ctrl = exo_core::timing::Timed::new(inner, &mut laps);
    let nan = State::from_array([f64::NAN; 4]);
    let before = allocations();
    for k in 0..STEPS / 2 {
        let i = k % 1000;
        std::hint::black_box(ctrl.step(&reference[i], &reference[i], &reference[i + 1]));
        // A refused sample is timed too.
        std::hint::black_box(
            ctrl.try_step(&nan, &reference[i], &reference[i + 1])
                .is_err(),
        );
    }
    assert_eq!(allocations() - before, 0);
    assert_eq!(ctrl.recorded(), STEPS);
}

#[test]
fn refused_samples_do_not_allocate() {
    // The refusal path (`try_step`'s error, `step`'s all-NaN output) through `Limited`,
    // alternating with good samples, for every controller and both kernels.
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(1000, PAPER_DT);
    let soe = ControllerConfig::Afoftsmc(AfoftsmcParams {
        memory: 3000,
        fractional_kernel: FractionalKernel::Soe,
        ..Default::default()
    });
    let mut configs = common::paper_controllers();
    configs.push(soe);
    for cfg in configs {
        let inner = cfg.build(leg, PAPER_DT).unwrap();
        let mut ctrl = Limited::new(inner, ActuatorLimits::EXOSKELETON, PAPER_DT).unwrap();
        let before = allocations();
        for k in 0..STEPS / 10 {
            let i = k % 1000;
            let mut bad = reference[i].to_array();
            bad[k % 4] = if k % 2 == 0 { f64::NAN } else { f64::INFINITY };
            let bad = State::from_array(bad);
            let refused = ctrl.try_step(&bad, &reference[i], &reference[i + 1]);
            std::hint::black_box(refused.is_err());
            std::hint::black_box(ctrl.step(&reference[i], &bad, &reference[i + 1]));
            std::hint::black_box(ctrl.step(&reference[i], &reference[i], &reference[i + 1]));
        }
        assert_eq!(allocations() - before, 0, "{}", cfg.name());
    }
}

#[test]
fn runner_does_not_allocate_into_preallocated_trace() {
    let leg = LegParams::paper_subject();
    let reference = common::gait_reference(3000, PAPER_DT);
    let mut trace = Trace::new(3000).unwrap();
    let mut plant = BuiltinPlant::new(PlantKind::default(), leg, PAPER_DT).unwrap();
    let mut ctrl = ControllerConfig::Afoftsmc(AfoftsmcParams::default())
        .build(leg, PAPER_DT)
        .unwrap();
    let mut x0 = reference[0];
    x0.q += Vector2::new(0.0, -0.0529);
    let before = allocations();
    let flag = std::sync::atomic::AtomicBool::new(false);
    run(
        &mut ctrl,
        &mut plant,
        &mut trace,
        Loop {
            reference: &reference,
            x0,
            disturbance: &Disturbance::PAPER,
            dt: PAPER_DT,
            joint_range: Some(&JointRange::EXOSKELETON),
            watch: Some(&mut &flag),
        },
    )
    .unwrap();
    assert_eq!(allocations() - before, 0);
    assert_eq!(trace.len(), 3000);
}

/// The realism components (encoders, noise, each velocity estimator, delay, motor
/// dynamics, joint friction) add no allocation to a step: their memory is made when they
/// are built.
#[test]
fn sensing_actuation_and_friction_do_not_allocate() {
    use exo_core::sensing::{LEVANT_LAMBDA0, LEVANT_LAMBDA1};
    let leg = LegParams::paper_subject();
    let dt = PAPER_DT;
    let reference = common::gait_reference(3000, dt);
    let load = JointLoad {
        coulomb: [2.0, 2.0],
        viscous: [1.0, 1.0],
        ..JointLoad::NONE
    };
    let estimators = [
        Velocity::BackwardDifference,
        Velocity::LowPass { cutoff: 50.0 },
        Velocity::Levant {
            lipschitz: 200.0,
            lambda0: LEVANT_LAMBDA0,
            lambda1: LEVANT_LAMBDA1,
        },
    ];
    for cfg in common::paper_controllers() {
        for velocity in estimators {
            let sensing = SensingSpec {
                counts: Some([1 << 14; 2]),
                noise: [1e-4, 1e-4],
                velocity,
                seed: 9,
            };
            let actuation = ActuationSpec {
                delay: 3,
                bandwidth: Some(20.0),
            };
            let limited =
                Limited::new(cfg.build(leg, dt).unwrap(), ActuatorLimits::EXOSKELETON, dt).unwrap();
            let mut ctrl = Instrumented::new(
                limited,
                Some(Sensor::new(sensing, dt).unwrap()),
                Some(Actuator::new(actuation, dt).unwrap()),
            );
            let mut plant = BuiltinPlant::new(PlantKind::default(), leg, dt)
                .unwrap()
                .with_load(load)
                .unwrap();
            let mut trace = Trace::new(3000).unwrap();
            let before = allocations();
            let _ = run(
                &mut ctrl,
                &mut plant,
                &mut trace,
                Loop {
                    reference: &reference,
                    x0: reference[0],
                    disturbance: &Disturbance::PAPER,
                    dt,
                    joint_range: None,
                    watch: None,
                },
            );
            ctrl.reset();
            assert_eq!(allocations() - before, 0, "{} {:?}", cfg.name(), velocity);
            assert!(trace.len() > 100);
        }
    }
}

#[test]
fn environment_steps_and_resets_do_not_allocate() {
    use exo_core::env::{ActionMode, BatchOut, EnvBatch, EnvConfig, Reward};
    use std::sync::Arc;
    // Two jobs of the same controller (a reset between them keeps it) on a reference of
    // 100 steps, so that the steps below cross many autoresets.
    let leg = LegParams::paper_subject();
    let reference: Arc<[State]> = common::gait_reference(100, PAPER_DT).into();
    let job = |disturbance| {
        let sc = Scenario {
            nominal: leg,
            true_leg: leg,
            controller: ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
            plant: Some(PlantKind::default()),
            disturbance,
            x0: reference[0],
            dt: PAPER_DT,
        };
        let safety = Safety {
            actuator: ActuatorLimits::EXOSKELETON,
            joint_range: Some(JointRange::EXOSKELETON),
        };
        Job::new(sc, safety, Arc::clone(&reference)).unwrap()
    };
    let config = EnvConfig {
        action: ActionMode::Residual,
        observe_sliding: true,
        reward: Reward {
            position: [1e4; 2],
            velocity: [1.0; 2],
            rate: [1e-3; 2],
            stop_penalty: 1e4,
        },
    };
    let n = 8;
    let mut batch = EnvBatch::new(
        vec![job(Disturbance::PAPER), job(Disturbance::None)],
        n,
        config,
    )
    .unwrap();
    let (mut obs, mut reward) = (vec![0.0; n * 14], vec![0.0; n]);
    let (mut terminated, mut truncated, mut stop) = (vec![false; n], vec![false; n], vec![0u8; n]);
    let mut reset_to = vec![-1i64; n];
    let actions = vec![0.5; 2 * n];
    let before = allocations();
    for k in 0..STEPS / n {
        batch
            .step_all(
                &actions,
                &reset_to,
                BatchOut {
                    obs: &mut obs,
                    reward: &mut reward,
                    terminated: &mut terminated,
                    truncated: &mut truncated,
                    stop: &mut stop,
                },
            )
            .unwrap();
        for (i, r) in reset_to.iter_mut().enumerate() {
            *r = if terminated[i] || truncated[i] {
                ((k + i) % 2) as i64
            } else {
                -1
            };
        }
    }
    batch.reset(0, 1).unwrap();
    for k in 0..STEPS / n {
        let r = batch.step(0, [0.0, 0.0]).unwrap();
        if r.terminated || r.truncated {
            batch.reset(0, k % 2).unwrap();
        }
    }
    assert_eq!(allocations() - before, 0);
}
