//! The closed-loop runner: one loop drives every plant — built-in, co-simulated, or a
//! caller's own — so the finite checks, the joint-range safe stop, actuator saturation,
//! recording, partial results and interruption hold for all of them.
//!
//! - [`run`]: the loop itself, for any [`Controller`], [`Plant`] and [`Recorder`], with the
//!   options of [`Loop`]. Allocation-free.
//! - [`Job`]: one run's inputs, validated once when built, run many times with
//!   [`Job::run`] (on its built-in plant or on a plant given in [`RunOptions`]).
//! - [`simulate_batch`]: many jobs on every core (feature `parallel`).
//!
//! What a run records is the [`Recorder`]'s business: a full [`Trace`], or anything that
//! reduces the samples as they come.

use alloc::boxed::Box;
use alloc::sync::Arc;
use alloc::vec::Vec;
use core::borrow::Borrow;
use core::ops::ControlFlow;
use core::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector2;

use crate::actuation::{ActuationSpec, Actuator, Instrumented};
use crate::control::{AnyController, ControlOutput, Controller, ControllerConfig};
use crate::error::{Error, check};
use crate::leg::{LegParams, State};
use crate::limits::{ActuatorLimits, JointRange, Limited};
use crate::plant::{BuiltinPlant, Disturbance, JointLoad, Plant, PlantKind};
use crate::sensing::{SensingSpec, Sensor};

/// The most control steps one run may have: 10⁷ (2.8 h at 1 kHz). A [`Trace`] of that many
/// steps takes 1.2 GB; the bound turns a unit slip (a duration in ms read as s, a period
/// of 1e-9 s) into an error before anything is allocated.
pub const MAX_STEPS: usize = 10_000_000;

/// The most steps, added over its runs, one call of a trace-keeping batch may hold: 10⁸
/// (about 8 GB of kept series at 80 bytes a step). Larger studies reduce each run as it
/// finishes (`exoctl.study`) instead of keeping every trace.
pub const MAX_BATCH_STEPS: usize = 100_000_000;

/// Everything a run needs except the reference samples and the safety limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The controller's model of the leg.
    pub nominal: LegParams,
    /// The leg the built-in plant simulates (differs from `nominal` for parametric
    /// uncertainty).
    pub true_leg: LegParams,
    /// Controller and its parameters.
    pub controller: ControllerConfig,
    /// The built-in plant, or `None` when the plant is given to each run
    /// ([`RunOptions::plant`]: a co-simulator, a Python plant, hardware).
    pub plant: Option<PlantKind>,
    /// Disturbance torque added to the control torque at the joints.
    pub disturbance: Disturbance,
    /// Initial state `x(0)`.
    pub x0: State,
    /// Sampling period T, s.
    pub dt: f64,
}

/// Safety limits of a run; [`Safety::NONE`] (the default) for the paper reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Safety {
    /// Torque and torque-rate saturation of the motors.
    pub actuator: ActuatorLimits,
    /// Joint range whose violation stops the run with [`Error::JointLimit`].
    pub joint_range: Option<JointRange>,
}

impl Safety {
    /// No limits at all.
    pub const NONE: Self = Self {
        actuator: ActuatorLimits::NONE,
        joint_range: None,
    };

    /// Limits from their optional parts, as scenario files give them: a missing torque or
    /// rate limit is none; the joint range needs both bounds or neither.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for one joint bound without the other, and the errors of
    /// [`Safety::validate`].
    pub fn from_parts(
        max_torque: Option<[f64; 2]>,
        max_rate: Option<[f64; 2]>,
        joint_min: Option<[f64; 2]>,
        joint_max: Option<[f64; 2]>,
    ) -> Result<Self, Error> {
        let joint_range = match (joint_min, joint_max) {
            (Some(min), Some(max)) => Some(JointRange { min, max }),
            (None, None) => None,
            (min, _) => {
                return Err(Error::InvalidSetting {
                    name: if min.is_some() {
                        "joint_max"
                    } else {
                        "joint_min"
                    },
                    expected: "joint_min and joint_max given together (or neither)",
                });
            }
        };
        let off = ActuatorLimits::NONE;
        let safety = Self {
            actuator: ActuatorLimits {
                max_torque: max_torque.unwrap_or(off.max_torque),
                max_rate: max_rate.unwrap_or(off.max_rate),
            },
            joint_range,
        };
        safety.validate()?;
        Ok(safety)
    }

    /// # Errors
    /// Invalid actuator limits or joint range.
    pub fn validate(&self) -> Result<(), Error> {
        self.actuator.validate()?;
        self.joint_range
            .as_ref()
            .map_or(Ok(()), JointRange::validate)
    }
}

/// What a real exoskeleton adds to the paper's loop: sensors, delay and motor dynamics on
/// the controller's side, passive joint torques on the plant's. [`Realism::NONE`] (the
/// default) is the paper's loop, run by exactly the code that runs it without this.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Realism {
    /// What the controller sees ([`crate::sensing`]).
    pub sensing: SensingSpec,
    /// How its torque reaches the joints ([`crate::actuation`]).
    pub actuation: ActuationSpec,
    /// Friction and passive joint torques of the built-in plants.
    pub joints: JointLoad,
}

impl Realism {
    /// The paper's ideal loop.
    pub const NONE: Self = Self {
        sensing: SensingSpec::OFF,
        actuation: ActuationSpec::IDEAL,
        joints: JointLoad::NONE,
    };

    /// # Errors
    /// The validation errors of the three parts.
    pub fn validate(&self) -> Result<(), Error> {
        self.sensing.validate()?;
        self.actuation.validate()?;
        self.joints.validate()
    }

    /// True when the controller sees the exact state and drives ideal motors.
    pub fn controller_side_is_ideal(&self) -> bool {
        self.sensing.is_off() && self.actuation.is_ideal()
    }
}

/// The number of steps of a run of `duration` seconds at period `dt`: `duration / dt`,
/// which must be a whole number between 1 and [`MAX_STEPS`].
///
/// # Errors
/// [`Error::InvalidParam`] for a non-positive or non-finite `dt` or `duration`, or a
/// duration that is not a whole number of steps; [`Error::InvalidLength`] beyond
/// [`MAX_STEPS`].
pub fn steps_for(dt: f64, duration: f64) -> Result<usize, Error> {
    check::positive("dt", dt)?;
    check::positive("duration", duration)?;
    let steps = duration / dt;
    // Compared as floats first: `as usize` saturates, so 1e300 steps must not pass.
    if steps.is_nan() || steps >= (MAX_STEPS as f64) + 0.5 {
        return Err(Error::InvalidLength {
            name: "duration / dt",
            len: if steps.is_finite() && steps < usize::MAX as f64 {
                steps as usize
            } else {
                usize::MAX
            },
            expected: "at most 10^7 steps (MAX_STEPS)",
        });
    }
    let n = libm::round(steps);
    if n < 1.0 || libm::fabs(n * dt - duration) > 1e-9 * duration {
        return Err(Error::InvalidParam {
            name: "duration",
            value: duration,
            expected: "a whole, positive number of steps of dt",
        });
    }
    Ok(n as usize)
}

/// `x(0) = x_d(0) − e0`: the state that starts a run with tracking error `e0`
/// (errors are `e = x_d − x`, eq. 15).
pub fn initial_state(reference_start: &State, e0: &State) -> State {
    State::new(reference_start.q - e0.q, reference_start.qd - e0.qd)
}

// --------------------------------------------------------------------------- recording

/// One step of a run as the runner hands it to a [`Recorder`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Step index k.
    pub k: usize,
    /// Time `k T`, s.
    pub t: f64,
    /// The plant's state `x(k)` (what the controller sees may differ: [`Realism`]).
    pub x: State,
    /// Reference `x_d(k)`.
    pub reference: State,
    /// Torque `u(k)` the motors deliver (after any actuator limits, delay and motor
    /// dynamics), N·m.
    pub tau: Vector2<f64>,
    /// Sliding variable `s(k)`.
    pub s: Vector2<f64>,
    /// Disturbance `ξ(k)` added to `u(k)` at the joints, N·m.
    pub disturbance: Vector2<f64>,
}

/// What a run keeps of its steps.
pub trait Recorder {
    /// Called by [`Job::run`] before [`Recorder::start`] with the job it runs, so that a
    /// recorder can read the run's period or limits ([`Summary`](crate::summary::Summary)
    /// does). Does nothing by default; [`run`] alone does not call it.
    #[inline]
    fn prepare(&mut self, _job: &Job) {}

    /// Called once before step 0 with the number of steps the run will have; may
    /// allocate (steps may not).
    ///
    /// # Errors
    /// [`Error::OutOfMemory`] when the recorder cannot hold that many steps.
    fn start(&mut self, steps: usize) -> Result<(), Error>;

    /// Step `sample.k`, called once per step in order; must not allocate.
    fn record(&mut self, sample: &Sample);
}

/// Records nothing (for timing runs and checks).
impl Recorder for () {
    fn start(&mut self, _steps: usize) -> Result<(), Error> {
        Ok(())
    }

    #[inline]
    fn record(&mut self, _sample: &Sample) {}
}

/// The two-channel series of a [`Trace`], in its storage order.
const SERIES: usize = 7;

/// Every sample of a run, time on the last axis.
///
/// Two-channel series (`q`, `qd`, `q_ref`, `qd_ref`, `tau`, `s`, `disturbance`) are
/// stored channel-major with room for `capacity` steps; only the first [`Trace::len`] are
/// valid, and the accessors return exactly those. The fields are private, so a trace is
/// consistent by construction.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    capacity: usize,
    len: usize,
    t: Vec<f64>,
    /// `[q, qd, q_ref, qd_ref, tau, s, disturbance]`, each `2 * capacity` long.
    series: [Vec<f64>; SERIES],
}

/// A finished trace as dense arrays: `t` of length N and every two-channel series as a
/// `(2, N)` channel-major array (joint `j`, step `k` at `j * N + k`).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceSeries {
    /// Time, s.
    pub t: Vec<f64>,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// Reference angles, rad.
    pub q_ref: Vec<f64>,
    /// Reference velocities, rad/s.
    pub qd_ref: Vec<f64>,
    /// Control torque `u(k)`, N·m.
    pub tau: Vec<f64>,
    /// Sliding variable `s(k)`.
    pub s: Vec<f64>,
    /// Disturbance torque, N·m.
    pub disturbance: Vec<f64>,
}

impl Trace {
    /// A trace with room for `steps` steps, allocated here once.
    ///
    /// # Errors
    /// [`Error::OutOfMemory`] if the buffers cannot be allocated.
    pub fn new(steps: usize) -> Result<Self, Error> {
        let mut tr = Self::default();
        tr.reserve(steps)?;
        Ok(tr)
    }

    /// Grows the buffers to hold at least `steps` steps (recorded steps are dropped).
    fn reserve(&mut self, steps: usize) -> Result<(), Error> {
        self.len = 0;
        if steps <= self.capacity {
            return Ok(());
        }
        let oom = || Error::OutOfMemory {
            what: "trace",
            bytes: steps.saturating_mul(8 * (1 + 2 * SERIES)),
        };
        let two = steps.checked_mul(2).ok_or_else(oom)?;
        let grow = |v: &mut Vec<f64>, n: usize| -> Result<(), Error> {
            v.clear();
            v.try_reserve_exact(n).map_err(|_| oom())?;
            v.resize(n, 0.0);
            Ok(())
        };
        grow(&mut self.t, steps)?;
        for v in &mut self.series {
            grow(v, two)?;
        }
        self.capacity = steps;
        Ok(())
    }

    /// Steps the buffers hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Steps recorded by the last run (all of them unless it stopped early).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Time `k T` of the recorded steps, s.
    pub fn t(&self) -> &[f64] {
        &self.t[..self.len]
    }

    fn joints(&self, i: usize) -> [&[f64]; 2] {
        let (v, cap, n) = (&self.series[i], self.capacity, self.len);
        [&v[..n], &v[cap..cap + n]]
    }

    /// Joint angles `[hip, knee]`, rad.
    pub fn q(&self) -> [&[f64]; 2] {
        self.joints(0)
    }

    /// Joint velocities, rad/s.
    pub fn qd(&self) -> [&[f64]; 2] {
        self.joints(1)
    }

    /// Reference angles, rad.
    pub fn q_ref(&self) -> [&[f64]; 2] {
        self.joints(2)
    }

    /// Reference velocities, rad/s.
    pub fn qd_ref(&self) -> [&[f64]; 2] {
        self.joints(3)
    }

    /// Torque the motors delivered, N·m.
    pub fn tau(&self) -> [&[f64]; 2] {
        self.joints(4)
    }

    /// Sliding variable.
    pub fn s(&self) -> [&[f64]; 2] {
        self.joints(5)
    }

    /// Disturbance torque, N·m.
    pub fn disturbance(&self) -> [&[f64]; 2] {
        self.joints(6)
    }

    /// Step `k` as it was recorded.
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn sample(&self, k: usize) -> Sample {
        assert!(k < self.len, "step {k} of a trace of {} steps", self.len);
        let at = |i: usize| Vector2::new(self.series[i][k], self.series[i][self.capacity + k]);
        Sample {
            k,
            t: self.t[k],
            x: State::new(at(0), at(1)),
            reference: State::new(at(2), at(3)),
            tau: at(4),
            s: at(5),
            disturbance: at(6),
        }
    }

    /// The recorded steps as dense arrays (no copy when the trace is full).
    pub fn into_series(mut self) -> TraceSeries {
        let (n, cap) = (self.len, self.capacity);
        if n < cap {
            for v in &mut self.series {
                v.copy_within(cap..cap + n, n);
                v.truncate(2 * n);
            }
            self.t.truncate(n);
        }
        let [q, qd, q_ref, qd_ref, tau, s, disturbance] = self.series;
        TraceSeries {
            t: self.t,
            q,
            qd,
            q_ref,
            qd_ref,
            tau,
            s,
            disturbance,
        }
    }
}

impl Recorder for Trace {
    fn start(&mut self, steps: usize) -> Result<(), Error> {
        self.reserve(steps)
    }

    #[inline]
    fn record(&mut self, x: &Sample) {
        let (cap, k) = (self.capacity, x.k);
        self.t[k] = x.t;
        let pairs = [
            &x.x.q,
            &x.x.qd,
            &x.reference.q,
            &x.reference.qd,
            &x.tau,
            &x.s,
            &x.disturbance,
        ];
        for (v, p) in self.series.iter_mut().zip(pairs) {
            v[k] = p[0];
            v[cap + k] = p[1];
        }
        self.len = k + 1;
    }
}

// --------------------------------------------------------------------------- interruption

/// Asked by the runner, at steps it chooses, whether a run may go on: how Ctrl-C, a
/// deadline or a cancelled batch reach a run in progress.
pub trait Watch {
    /// Called before step `step` is computed (first at step 0). Returns
    /// `Continue(next)`, the step at which to be asked again (`> step`), or `Break(())`
    /// to stop the run with [`Error::Interrupted`].
    fn check(&mut self, step: usize) -> ControlFlow<(), usize>;
}

/// Asks `keep_going(step)` before every step. Meant for cheap questions (an atomic flag,
/// a signal check that holds the GIL already): one indirect call per step costs about a
/// nanosecond against the hundreds a step takes.
pub struct EveryStep<F>(pub F);

impl<F: FnMut(usize) -> bool> Watch for EveryStep<F> {
    #[inline]
    fn check(&mut self, step: usize) -> ControlFlow<(), usize> {
        if (self.0)(step) {
            ControlFlow::Continue(step + 1)
        } else {
            ControlFlow::Break(())
        }
    }
}

/// Stops when a shared flag is set (e.g. by a thread that watches for Ctrl-C).
impl Watch for &AtomicBool {
    #[inline]
    fn check(&mut self, step: usize) -> ControlFlow<(), usize> {
        if self.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(step + 1)
        }
    }
}

/// Asks `keep_going()` about every [`Paced::PERIOD`] of wall time, whatever a step
/// costs: the interval in steps doubles while checks come faster than a quarter of the
/// period and halves while they come slower than the period. A paper run (0.3 µs per
/// step) is asked about a dozen times; a run whose steps take 10 ms, every step or two.
/// For questions that cost microseconds (re-acquiring Python's GIL to look for a signal).
#[cfg(feature = "std")]
pub struct Paced<F> {
    keep_going: F,
    interval: usize,
    last: Option<std::time::Instant>,
}

#[cfg(feature = "std")]
impl<F: FnMut() -> bool> Paced<F> {
    /// The target time between two questions: a run stops within about twice that of
    /// being asked to.
    pub const PERIOD: std::time::Duration = std::time::Duration::from_millis(50);

    /// Asks `keep_going` about every [`Paced::PERIOD`].
    pub fn new(keep_going: F) -> Self {
        Self {
            keep_going,
            interval: 1,
            last: None,
        }
    }
}

#[cfg(feature = "std")]
impl<F: FnMut() -> bool> Watch for Paced<F> {
    fn check(&mut self, step: usize) -> ControlFlow<(), usize> {
        let now = std::time::Instant::now();
        if let Some(last) = self.last {
            let since = now.duration_since(last);
            if since < Self::PERIOD / 4 {
                self.interval = self.interval.saturating_mul(2).min(1 << 24);
            } else if since > Self::PERIOD {
                self.interval = (self.interval / 2).max(1);
            }
        }
        self.last = Some(now);
        if (self.keep_going)() {
            ControlFlow::Continue(step.saturating_add(self.interval))
        } else {
            ControlFlow::Break(())
        }
    }
}

// --------------------------------------------------------------------------- the loop

/// The inputs of one closed loop besides its controller, plant and recorder.
pub struct Loop<'a> {
    /// Reference samples `x_d(0..=N)`: N steps, since step k also needs `x_d(k+1)`.
    pub reference: &'a [State],
    /// Initial state `x(0)`.
    pub x0: State,
    /// Disturbance `ξ(k)` added to the control torque at the joints.
    pub disturbance: &'a Disturbance,
    /// Sampling period T, s; the plant's must be the same.
    pub dt: f64,
    /// A range whose violation stops the run with [`Error::JointLimit`].
    pub joint_range: Option<&'a JointRange>,
    /// Asked whether to go on (Ctrl-C); `None` never stops the run.
    pub watch: Option<&'a mut dyn Watch>,
}

/// Runs `reference.len() − 1` control steps of `controller` on `plant` from `x0`.
///
/// Step k measures `x(k)`, computes `u(k)` from `x_d(k)` and `x_d(k+1)`, records the
/// step and advances the plant under `u(k) + ξ(k)`. Allocation-free apart from
/// `recorder.start` and `plant.reset`.
///
/// # Errors
/// [`Error::InvalidLength`] for fewer than 2 reference samples; [`Error::InvalidParam`]
/// when the plant's period is not `dt`; the recorder's and the plant's errors;
/// [`Error::Diverged`] at the first step whose torque, sliding variable or next state is
/// not finite; [`Error::JointLimit`] at the first state outside the joint range;
/// [`Error::Interrupted`] when the watch says stop. The recorder then holds every step
/// before the one that stopped the run.
pub fn run<C, P, R>(
    controller: &mut C,
    plant: &mut P,
    recorder: &mut R,
    spec: Loop<'_>,
) -> Result<(), Error>
where
    C: Controller + ?Sized,
    P: Plant + ?Sized,
    R: Recorder + ?Sized,
{
    let Loop {
        reference,
        x0,
        disturbance,
        dt,
        joint_range,
        mut watch,
    } = spec;
    let steps = reference.len().saturating_sub(1);
    if steps == 0 {
        return Err(Error::InvalidLength {
            name: "reference",
            len: reference.len(),
            expected: "at least 2 samples (k = 0..=N)",
        });
    }
    if plant.dt() != dt {
        return Err(Error::InvalidParam {
            name: "dt",
            value: dt,
            expected: "the plant's sampling period",
        });
    }
    recorder.start(steps)?;
    check_state(&x0, 0, dt, joint_range)?;
    plant.reset(&x0)?;
    let inputs = StepInputs {
        reference,
        disturbance,
        dt,
        joint_range,
    };
    let mut x = x0;
    let mut next_check = 0;
    for k in 0..steps {
        if k == next_check {
            next_check = match watch.as_mut().map(|w| w.check(k)) {
                None => usize::MAX,
                Some(ControlFlow::Continue(next)) => next.max(k + 1),
                Some(ControlFlow::Break(())) => {
                    return Err(Error::Interrupted {
                        step: k,
                        t: k as f64 * dt,
                    });
                }
            };
        }
        advance(controller, plant, recorder, &inputs, k, &mut x)?;
    }
    Ok(())
}

/// What every step of one closed loop shares: the inputs of [`advance`] besides the
/// controller, the plant, the recorder and the state.
#[derive(Clone, Copy)]
pub(crate) struct StepInputs<'a> {
    /// Reference samples `x_d(0..=N)`.
    pub reference: &'a [State],
    /// Disturbance `ξ(k)` added to the control torque at the joints.
    pub disturbance: &'a Disturbance,
    /// Sampling period T, s.
    pub dt: f64,
    /// A range whose violation stops the loop with [`Error::JointLimit`].
    pub joint_range: Option<&'a JointRange>,
}

/// The runner's stop rules for the state `x` of step `step`: [`Error::Diverged`] when it
/// is not finite, [`Error::JointLimit`] when a joint is outside `joint_range`.
///
/// # Errors
/// As above.
#[inline]
pub(crate) fn check_state(
    x: &State,
    step: usize,
    dt: f64,
    joint_range: Option<&JointRange>,
) -> Result<(), Error> {
    let t = step as f64 * dt;
    if !x.is_finite() {
        return Err(Error::Diverged { step, t });
    }
    match joint_range.and_then(|r| r.violation(&x.q)) {
        Some(joint) => Err(Error::JointLimit {
            step,
            t,
            joint,
            q: x.q[joint],
        }),
        None => Ok(()),
    }
}

/// Control step `k` of a closed loop, the one body of every loop ([`run`] and the
/// environments of [`crate::env`]): measures `x(k)`, computes `u(k)` from `x_d(k)` and
/// `x_d(k+1)`, records the step, advances the plant under `u(k) + ξ(k)` and checks
/// `x(k+1)` with [`check_state`].
///
/// `x` becomes `x(k+1)` as soon as the plant returns it, also when that state then
/// stops the loop, so a caller sees where it stopped. Allocation-free.
///
/// # Errors
/// [`Error::Diverged`] for a non-finite torque or sliding variable (nothing is recorded
/// and `x` is unchanged), the plant's errors, and those of [`check_state`].
///
/// # Panics
/// If `k + 1 >= inputs.reference.len()`.
#[inline]
pub(crate) fn advance<C, P, R>(
    controller: &mut C,
    plant: &mut P,
    recorder: &mut R,
    inputs: &StepInputs<'_>,
    k: usize,
    x: &mut State,
) -> Result<(), Error>
where
    C: Controller + ?Sized,
    P: Plant + ?Sized,
    R: Recorder + ?Sized,
{
    let (reference, dt) = (inputs.reference, inputs.dt);
    let t = k as f64 * dt;
    let ControlOutput { tau, s } = controller.step(x, &reference[k], &reference[k + 1]);
    if !(tau.iter().all(|v| v.is_finite()) && s.iter().all(|v| v.is_finite())) {
        return Err(Error::Diverged { step: k, t });
    }
    let d = inputs.disturbance.at(k, dt);
    recorder.record(&Sample {
        k,
        t,
        x: *x,
        reference: reference[k],
        tau,
        s,
        disturbance: d,
    });
    *x = plant.step(&(tau + d), k)?;
    check_state(x, k + 1, dt, inputs.joint_range)
}

// --------------------------------------------------------------------------- jobs

/// A job's controller: bare (the paper reproduction), or behind actuator limits.
#[derive(Debug, Clone)]
pub enum JobController {
    /// No actuator limits: the controller's torque reaches the plant unchanged.
    Bare(AnyController),
    /// Behind the job's actuator limits.
    Limited(Limited<AnyController>),
    /// Behind sensors, limits (none is a no-op), delay and motor dynamics; boxed, as it
    /// is far larger than the others (allocated once per run, not per step).
    Instrumented(Box<Instrumented<Limited<AnyController>>>),
}

impl Controller for JobController {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        match self {
            Self::Bare(c) => c.try_step(x, x_ref, x_ref_next),
            Self::Limited(c) => c.try_step(x, x_ref, x_ref_next),
            Self::Instrumented(c) => c.try_step(x, x_ref, x_ref_next),
        }
    }

    fn reset(&mut self) {
        match self {
            Self::Bare(c) => c.reset(),
            Self::Limited(c) => c.reset(),
            Self::Instrumented(c) => c.reset(),
        }
    }
}

/// How one run of a [`Job`] is driven.
#[derive(Default)]
pub struct RunOptions<'a> {
    /// The plant to drive instead of the job's built-in one (required when the job's
    /// scenario has none). It is reset to the job's `x0`.
    pub plant: Option<&'a mut dyn Plant>,
    /// Asked whether to go on; `None` never stops the run.
    pub watch: Option<&'a mut dyn Watch>,
}

/// One run's inputs, validated completely when built and then immutable: a scenario, its
/// safety limits and its reference samples `x_d(0..=N)`, shared (not copied) between the
/// jobs built from one [`Arc`].
#[derive(Debug, Clone)]
pub struct Job {
    scenario: Scenario,
    safety: Safety,
    reference: Arc<[State]>,
    realism: Realism,
}

impl Job {
    /// Checks every input and builds the job. Nothing is allocated for the run yet: the
    /// controller's memory and the plant are built by each [`Job::run`].
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for a reference of fewer than 2 or more than
    /// [`MAX_STEPS`]` + 1` samples; [`Error::InvalidParam`] for a non-finite reference
    /// sample or initial state, a bad `dt`; the validation errors of the legs, the
    /// controller's parameters, the plant kind, the disturbance and the limits.
    pub fn new(scenario: Scenario, safety: Safety, reference: Arc<[State]>) -> Result<Self, Error> {
        let samples = reference.len();
        if !(2..=MAX_STEPS + 1).contains(&samples) {
            return Err(Error::InvalidLength {
                name: "reference",
                len: samples,
                expected: "2 ..= 10^7 + 1 samples (k = 0..=N, N <= MAX_STEPS)",
            });
        }
        for r in reference.iter() {
            for c in r.to_array() {
                check::finite("reference", c)?;
            }
        }
        for c in scenario.x0.to_array() {
            check::finite("x0", c)?;
        }
        check::positive("dt", scenario.dt)?;
        scenario.nominal.validate()?;
        scenario.true_leg.validate()?;
        scenario.controller.validate(scenario.dt)?;
        if let Some(kind) = &scenario.plant {
            kind.validate()?;
        }
        scenario.disturbance.validate()?;
        if let Disturbance::Table(samples) = &scenario.disturbance {
            if samples.len() < samples_needed(&reference) {
                return Err(Error::InvalidLength {
                    name: "disturbance",
                    len: samples.len(),
                    expected: "a disturbance sample for every step (N = duration / dt)",
                });
            }
        }
        safety.validate()?;
        Ok(Self {
            scenario,
            safety,
            reference,
            realism: Realism::NONE,
        })
    }

    /// The same job with sensors, actuators and passive joints of `realism`.
    ///
    /// # Errors
    /// As [`Realism::validate`].
    pub fn with_realism(mut self, realism: Realism) -> Result<Self, Error> {
        realism.validate()?;
        self.realism = realism;
        Ok(self)
    }

    /// Its sensors, actuators and passive joints.
    pub fn realism(&self) -> &Realism {
        &self.realism
    }

    /// What it runs.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Its limits.
    pub fn safety(&self) -> &Safety {
        &self.safety
    }

    /// Its reference samples, `x_d(0..=N)`.
    pub fn reference(&self) -> &Arc<[State]> {
        &self.reference
    }

    /// Control steps: `reference.len() − 1`.
    pub fn steps(&self) -> usize {
        self.reference.len() - 1
    }

    /// A fresh controller for one run, behind the actuator limits if there are any.
    ///
    /// # Errors
    /// The controller's construction errors (its memory is allocated here).
    pub fn controller(&self) -> Result<JobController, Error> {
        let sc = &self.scenario;
        let c = sc.controller.build(sc.nominal, sc.dt)?;
        let real = &self.realism;
        Ok(if !real.controller_side_is_ideal() {
            let sensor = if real.sensing.is_off() {
                None
            } else {
                Some(Sensor::new(real.sensing, sc.dt)?)
            };
            let actuator = if real.actuation.is_ideal() {
                None
            } else {
                Some(Actuator::new(real.actuation, sc.dt)?)
            };
            let limited = Limited::new(c, self.safety.actuator, sc.dt)?;
            JobController::Instrumented(Box::new(Instrumented::new(limited, sensor, actuator)))
        } else if self.safety.actuator.is_none() {
            JobController::Bare(c)
        } else {
            JobController::Limited(Limited::new(c, self.safety.actuator, sc.dt)?)
        })
    }

    /// The job's built-in plant.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] (`plant`) when the scenario has none.
    pub fn builtin_plant(&self) -> Result<BuiltinPlant, Error> {
        let sc = &self.scenario;
        match sc.plant {
            Some(kind) => {
                BuiltinPlant::new(kind, sc.true_leg, sc.dt)?.with_load(self.realism.joints)
            }
            None => Err(Error::InvalidSetting {
                name: "plant",
                expected: "a plant object for a scenario without a built-in plant",
            }),
        }
    }

    /// Runs the job with a controller of its own: [`run`] with the job's inputs, on its
    /// built-in plant unless `options.plant` gives another. Every run of a job computes
    /// the same numbers, on any thread.
    ///
    /// # Errors
    /// As [`run`], and [`Job::controller`], [`Job::builtin_plant`];
    /// [`Error::InvalidSetting`] (`joints`) for joint friction or passive torques with a
    /// plant of its own.
    pub fn run<R: Recorder + ?Sized>(
        &self,
        recorder: &mut R,
        options: RunOptions<'_>,
    ) -> Result<(), Error> {
        self.run_controller(&mut self.controller()?, recorder, options)
    }

    /// [`Job::run`] with a given controller (e.g. one wrapped to time its steps).
    ///
    /// # Errors
    /// As [`Job::run`].
    pub fn run_controller<C: Controller + ?Sized, R: Recorder + ?Sized>(
        &self,
        controller: &mut C,
        recorder: &mut R,
        options: RunOptions<'_>,
    ) -> Result<(), Error> {
        let sc = &self.scenario;
        recorder.prepare(self);
        let spec = Loop {
            reference: &self.reference,
            x0: sc.x0,
            disturbance: &sc.disturbance,
            dt: sc.dt,
            joint_range: self.safety.joint_range.as_ref(),
            // Re-borrowed: the trait object's lifetime shortens to this call's.
            watch: options.watch.map(|w| w as &mut dyn Watch),
        };
        match options.plant {
            // Another plant models its own joints: friction given here would be ignored.
            Some(_) if !self.realism.joints.is_none() => Err(Error::InvalidSetting {
                name: "joints",
                expected: "no joint friction or passive torques with a plant of its own \
                           (they apply to the built-in plants only)",
            }),
            Some(plant) => run(controller, plant, recorder, spec),
            // Monomorphised on the built-in plant: its step inlines into the loop.
            None => run(controller, &mut self.builtin_plant()?, recorder, spec),
        }
    }
}

/// Control steps of a run on `reference` (one fewer than its samples).
fn samples_needed(reference: &[State]) -> usize {
    reference.len().saturating_sub(1)
}

// --------------------------------------------------------------------------- batches

/// How many threads [`simulate_batch`] runs on here: rayon's current pool (a thread per
/// core unless `RAYON_NUM_THREADS` says otherwise) with `parallel`, else 1.
pub fn batch_threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// Runs every job on its built-in plant and returns `finish(job, recorder, result)` for
/// each, in input order.
///
/// Recorders come from `new_recorder` and are reused from run to run (a thread writes
/// each run into memory it already has instead of freshly mapped pages); `finish` reads
/// what it needs before the recorder's next run. One failing job does not affect the
/// others. When `stop` is set, runs in progress end with [`Error::Interrupted`] and
/// runs not started get it at step 0.
///
/// With the `parallel` feature the jobs run on the current rayon thread pool; without
/// it, one after another. Each job is computed by the same sequential code on one
/// thread, so each result is bit-identical to [`Job::run`] of that job alone, whatever the
/// number of threads or the order in which they pick jobs up.
pub fn simulate_batch<J, R, T>(
    jobs: &[J],
    new_recorder: impl Fn() -> R + Sync,
    finish: impl Fn(&Job, &mut R, Result<(), Error>) -> T + Sync,
    stop: &AtomicBool,
) -> Vec<T>
where
    J: Borrow<Job> + Sync,
    R: Recorder + Send,
    T: Send,
{
    let one = |job: &Job, rec: &mut R| {
        let mut watch = stop;
        let result = job.run(
            rec,
            RunOptions {
                plant: None,
                watch: Some(&mut watch),
            },
        );
        finish(job, rec, result)
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        use std::sync::Mutex;
        let pool: Mutex<Vec<R>> = Mutex::new(Vec::new());
        // One job per task: jobs take a millisecond or more, so splitting finer costs
        // nothing measurable and balances uneven run lengths.
        jobs.par_iter()
            .with_max_len(1)
            .map(|job| {
                let spare = pool.lock().map(|mut p| p.pop()).unwrap_or(None);
                let mut rec = spare.unwrap_or_else(&new_recorder);
                let out = one(job.borrow(), &mut rec);
                if let Ok(mut p) = pool.lock() {
                    p.push(rec);
                }
                out
            })
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        let mut rec = new_recorder();
        jobs.iter().map(|job| one(job.borrow(), &mut rec)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    #[test]
    fn into_series_keeps_recorded_steps_dense() {
        let mut tr = Trace::new(5).unwrap();
        tr.start(5).unwrap();
        for k in 0..3 {
            let v = Vector2::new(k as f64, 10.0 + k as f64);
            let st = State::new(v, v);
            tr.record(&Sample {
                k,
                t: k as f64,
                x: st,
                reference: st,
                tau: v,
                s: v,
                disturbance: v,
            });
        }
        assert_eq!(tr.q(), [&[0.0, 1.0, 2.0][..], &[10.0, 11.0, 12.0][..]]);
        assert_eq!(tr.sample(1).tau, Vector2::new(1.0, 11.0));
        let s = tr.into_series();
        assert_eq!(s.q, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        assert_eq!(s.t, vec![0.0, 1.0, 2.0]);
    }

    #[test]
    fn steps_for_checks_the_grid_and_the_bound() {
        assert_eq!(steps_for(1e-3, 3.0), Ok(3000));
        assert!(steps_for(1e-3, 3.0005).is_err());
        assert!(steps_for(1e-9, 1e6).is_err());
        assert!(steps_for(1e-310, 1.0).is_err());
        assert!(steps_for(0.0, 1.0).is_err());
        assert_eq!(steps_for(1e-3, 1e4), Ok(MAX_STEPS));
        assert!(steps_for(1e-3, 1e4 + 1e-3).is_err());
    }

    #[cfg(feature = "std")]
    #[test]
    fn paced_watch_widens_its_interval_for_cheap_steps() {
        let mut asked = 0;
        let mut w = Paced::new(|| {
            asked += 1;
            true
        });
        let mut next = 0;
        for k in 0..100_000 {
            if k == next {
                match w.check(k) {
                    ControlFlow::Continue(n) => next = n,
                    ControlFlow::Break(()) => unreachable!(),
                }
            }
        }
        let _ = w;
        assert!(asked < 40, "asked {asked} times for 10^5 cheap steps");
    }
}
