//! # exo-core
//!
//! Discrete-time sliding-mode control for high-precision gait tracking with a 2-DOF
//! (hip, knee) lower-limb rehabilitation exoskeleton, after Zhou, Sun, Chen, Wu, Wang and
//! Huang, *Human gait tracking for rehabilitation exoskeleton: adaptive fractional order
//! sliding mode control approach* (the "paper"; equation numbers below are its own).
//!
//! - [`leg`]: the swing-leg model `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ` (eq. 3).
//! - [`discrete`]: its Neuman–Tourassis discretisation `x(k+1) = f(k) + b(k) u(k)`
//!   (eqs. 5–10), read as documented there.
//! - [`fractional`]: the Grünwald–Letnikov operator with finite memory (eqs. 11–14).
//! - [`control`]: CSMC (49–50), FTSMC (51–52) and AFOFTSMC (15–21), allocation-free steps.
//! - [`plant`]: the discrete model and a continuous RK4 plant; the paper's disturbance.
//! - [`limits`]: actuator torque and rate limits, joint-range safe stop.
//! - [`sensing`], [`actuation`]: encoders, noise, velocity estimators; delay and motor
//!   dynamics (off in the paper reproduction); joint friction is in [`plant`].
//! - [`sim`]: the closed-loop runner, and batches of runs on every core (`parallel`).
//! - [`summary`]: a run reduced to its metrics as it runs (no trace), alone or in batches.
//! - [`env`](mod@env): reinforcement-learning environments, the runner's loop one step per call.
//! - `timing` (with `std`): per-step latency of a controller in a closed loop.
//!
//! The crate is `no_std` + `alloc` with default features off, so the controllers can run
//! in exoskeleton firmware; allocation happens only in constructors.
//!
//! ```
//! use exo_core::prelude::*;
//!
//! let leg = LegParams::paper_subject();
//! let dt = PAPER_DT;
//! let mut ctrl = Afoftsmc::new(AfoftsmcParams::default(), leg, dt)?;
//! let plant = PlantModel::new(PlantKind::default(), leg, dt)?;
//! // Hold the leg at 10° hip flexion, starting 0.05 rad off.
//! let target = State::from_array([0.1745, 0.0, 0.0, 0.0]);
//! let mut x = State::from_array([0.1245, 0.0, 0.0, 0.0]);
//! for _ in 0..500 {
//!     let out = ctrl.step(&x, &target, &target);
//!     x = plant.step(&x, &out.tau);
//! }
//! assert!((x.q[0] - 0.1745).abs() < 1e-3);
//! # Ok::<(), exo_core::Error>(())
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

extern crate alloc;

pub mod actuation;
pub mod control;
pub mod discrete;
pub mod env;
mod error;
pub mod fractional;
pub mod leg;
pub mod limits;
pub mod math;
pub mod plant;
pub mod sensing;
pub mod sim;
mod simd;
pub mod summary;
#[cfg(feature = "std")]
pub mod timing;

pub use error::Error;

/// The types most programs need.
pub mod prelude {
    pub use crate::Error;
    pub use crate::actuation::{ActuationSpec, Actuator, Instrumented};
    pub use crate::control::{
        Afoftsmc, AfoftsmcParams, AnyController, ControlOutput, Controller, ControllerConfig, Csmc,
        CsmcParams, FractionalAt, Ftsmc, FtsmcLaw, FtsmcParams, MAX_SAMPLE,
    };
    pub use crate::discrete::{Affine, DiscreteModel, PAPER_DT};
    pub use crate::fractional::{Fractional, FractionalKernel, GlOperator, SoeOperator};
    pub use crate::leg::{LegParams, LinkMass, State};
    pub use crate::limits::{ActuatorLimits, JointRange, Limited};
    pub use crate::plant::{
        BuiltinPlant, ContinuousPlant, DEFAULT_SUBSTEPS, Disturbance, JointLoad, MAX_SUBSTEPS,
        Plant, PlantKind, PlantModel,
    };
    pub use crate::sensing::{SensingSpec, Sensor, Velocity};
    pub use crate::sim::{
        EveryStep, Job, JobController, Loop, MAX_STEPS, Realism, Recorder, RunOptions, Safety,
        Sample, Scenario, Trace, TraceSeries, Watch, run, simulate_batch,
    };
    pub use crate::summary::{Outcome, Summary, SummaryRow, summarize, summarize_batch};
}
