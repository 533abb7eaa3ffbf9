//! The closed-loop runner: controller and plant in one loop, entirely in Rust, writing
//! into buffers the caller allocates once.

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::Vector2;

use crate::control::{AnyController, Controller, ControllerConfig};
use crate::error::{Error, check};
use crate::leg::{LegParams, State};
use crate::limits::{ActuatorLimits, JointRange, Limited};
use crate::plant::{Disturbance, Plant, PlantKind};

/// Everything a run needs except the reference samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The controller's model of the leg.
    pub nominal: LegParams,
    /// The leg the plant simulates (differs from `nominal` for parametric uncertainty).
    pub true_leg: LegParams,
    /// Controller and its parameters.
    pub controller: ControllerConfig,
    /// Plant kind.
    pub plant: PlantKind,
    /// Disturbance torque.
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

    /// # Errors
    /// Invalid actuator limits or joint range.
    pub fn validate(&self) -> Result<(), Error> {
        self.actuator.validate()?;
        self.joint_range
            .as_ref()
            .map_or(Ok(()), JointRange::validate)
    }
}

/// Time series of a run, one sample per control step, time on the last axis.
///
/// Two-channel series (`q`, `qd`, `q_ref`, `qd_ref`, `tau`, `s`, `disturbance`) are
/// stored channel-major: joint `j` at step `k` is element `j * capacity + k`, so each
/// is a contiguous `(2, capacity)` array. Only the first `len` steps are valid.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    capacity: usize,
    len: usize,
    /// Time `k T`, s.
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
    /// Disturbance torque applied during step k, N·m.
    pub disturbance: Vec<f64>,
}

impl Trace {
    /// Buffers for `steps` control steps, allocated here once.
    pub fn new(steps: usize) -> Self {
        let two = vec![0.0; 2 * steps];
        Self {
            capacity: steps,
            len: 0,
            t: vec![0.0; steps],
            q: two.clone(),
            qd: two.clone(),
            q_ref: two.clone(),
            qd_ref: two.clone(),
            tau: two.clone(),
            s: two.clone(),
            disturbance: two,
        }
    }

    /// Steps the buffers hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Joint `j`'s recorded samples of a two-channel series of this trace (`self.q`,
    /// `self.tau`, …): `series[j * capacity .. j * capacity + len]`.
    ///
    /// # Panics
    /// If `j > 1` or `series` is shorter than `2 * capacity`.
    pub fn joint<'a>(&self, series: &'a [f64], j: usize) -> &'a [f64] {
        assert!(j < 2, "a trace series has two joints");
        &series[j * self.capacity..][..self.len]
    }

    /// Steps recorded (all of them unless the run diverged).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when every series still has the length `capacity` implies.
    fn is_consistent(&self) -> bool {
        let two = 2 * self.capacity;
        self.t.len() == self.capacity
            && [
                &self.q,
                &self.qd,
                &self.q_ref,
                &self.qd_ref,
                &self.tau,
                &self.s,
                &self.disturbance,
            ]
            .iter()
            .all(|v| v.len() == two)
    }

    /// Keeps only the recorded steps, so that `capacity() == len()` and every series is a
    /// dense `(2, len)` array.
    pub fn shrink_to_len(&mut self) {
        if self.len == self.capacity {
            return;
        }
        let (n, cap) = (self.len, self.capacity);
        for v in [
            &mut self.q,
            &mut self.qd,
            &mut self.q_ref,
            &mut self.qd_ref,
            &mut self.tau,
            &mut self.s,
            &mut self.disturbance,
        ] {
            v.copy_within(cap..cap + n, n);
            v.truncate(2 * n);
        }
        self.t.truncate(n);
        self.capacity = n;
    }

    #[inline]
    fn put(v: &mut [f64], cap: usize, k: usize, x: &Vector2<f64>) {
        v[k] = x[0];
        v[cap + k] = x[1];
    }

    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        k: usize,
        t: f64,
        x: &State,
        r: &State,
        tau: &Vector2<f64>,
        s: &Vector2<f64>,
        d: &Vector2<f64>,
    ) {
        let cap = self.capacity;
        self.t[k] = t;
        Self::put(&mut self.q, cap, k, &x.q);
        Self::put(&mut self.qd, cap, k, &x.qd);
        Self::put(&mut self.q_ref, cap, k, &r.q);
        Self::put(&mut self.qd_ref, cap, k, &r.qd);
        Self::put(&mut self.tau, cap, k, tau);
        Self::put(&mut self.s, cap, k, s);
        Self::put(&mut self.disturbance, cap, k, d);
        self.len = k + 1;
    }
}

/// Runs `reference.len() − 1` control steps of `controller` on `plant` from `x0`.
///
/// Step k measures `x(k)`, computes `u(k)` from `x_d(k)` and `x_d(k+1)`, and advances the
/// plant under `u(k) + ξ(k)`. Allocation-free: `out` must hold at least that many steps.
///
/// # Errors
/// [`Error::InvalidLength`] when `reference` has fewer than 2 samples or `out` is too
/// small; [`Error::Diverged`] at the first step whose torque, sliding variable or next
/// state is not finite — `out` then holds every step before it.
pub fn run<C: Controller>(
    controller: &mut C,
    plant: &Plant,
    reference: &[State],
    disturbance: &Disturbance,
    x0: State,
    dt: f64,
    out: &mut Trace,
) -> Result<(), Error> {
    run_guarded(controller, plant, reference, disturbance, x0, dt, None, out)
}

/// [`run`] with a joint-range safe stop: the run ends with [`Error::JointLimit`] at the
/// first step whose state has a joint outside `range` (`out` keeps every step before).
///
/// # Errors
/// As [`run`], plus [`Error::JointLimit`].
#[allow(clippy::too_many_arguments)]
pub fn run_guarded<C: Controller>(
    controller: &mut C,
    plant: &Plant,
    reference: &[State],
    disturbance: &Disturbance,
    x0: State,
    dt: f64,
    range: Option<&JointRange>,
    out: &mut Trace,
) -> Result<(), Error> {
    let mut always = |_: usize| true;
    run_impl(
        controller,
        plant,
        reference,
        disturbance,
        x0,
        dt,
        range,
        out,
        &mut always,
    )
}

/// Steps between two calls of a run's `keep_going` hook: about 10–50 ms of a paper run,
/// so an interrupt is answered promptly and the hook costs nothing measurable.
pub const INTERRUPT_CHECK_EVERY: usize = 1 << 15;

#[allow(clippy::too_many_arguments)]
fn run_impl<C: Controller>(
    controller: &mut C,
    plant: &Plant,
    reference: &[State],
    disturbance: &Disturbance,
    x0: State,
    dt: f64,
    range: Option<&JointRange>,
    out: &mut Trace,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<(), Error> {
    let steps = reference.len().saturating_sub(1);
    if steps == 0 {
        return Err(Error::InvalidLength {
            name: "reference",
            len: reference.len(),
            expected: "at least 2 samples (k = 0..=N)",
        });
    }
    if out.capacity < steps {
        return Err(Error::InvalidLength {
            name: "trace",
            len: out.capacity,
            expected: "at least reference.len() - 1 steps",
        });
    }
    // The series are public; one shortened by the caller must not panic in `record`.
    if !out.is_consistent() {
        return Err(Error::InvalidLength {
            name: "trace series",
            len: out.t.len(),
            expected: "capacity (t) and 2 * capacity (two-channel series)",
        });
    }
    if dt != plant.dt() {
        return Err(Error::InvalidParam {
            name: "dt",
            value: dt,
            expected: "the plant's sampling period",
        });
    }
    out.len = 0;
    let mut x = x0;
    if !x.is_finite() {
        return Err(Error::Diverged { step: 0, t: 0.0 });
    }
    let out_of_range = |x: &State, step: usize| {
        range
            .and_then(|r| r.violation(&x.q))
            .map(|joint| Error::JointLimit {
                step,
                t: step as f64 * dt,
                joint,
                q: x.q[joint],
            })
    };
    if let Some(e) = out_of_range(&x, 0) {
        return Err(e);
    }
    for k in 0..steps {
        let t = k as f64 * dt;
        if k > 0 && k % INTERRUPT_CHECK_EVERY == 0 && !keep_going(k) {
            return Err(Error::Interrupted { step: k, t });
        }
        let c = controller.step(&x, &reference[k], &reference[k + 1]);
        if !(c.tau.iter().all(|v| v.is_finite()) && c.s.iter().all(|v| v.is_finite())) {
            return Err(Error::Diverged { step: k, t });
        }
        let d = disturbance.at(k, dt);
        out.record(k, t, &x, &reference[k], &c.tau, &c.s, &d);
        x = plant.step(&x, &(c.tau + d));
        if !x.is_finite() {
            return Err(Error::Diverged {
                step: k + 1,
                t: (k + 1) as f64 * dt,
            });
        }
        if let Some(e) = out_of_range(&x, k + 1) {
            return Err(e);
        }
    }
    Ok(())
}

/// Validates `scenario`, builds its controller and plant, and [`run`]s it.
///
/// # Errors
/// Any validation error of the scenario's parts, a non-finite reference sample, or the
/// errors of [`run`].
pub fn simulate(scenario: &Scenario, reference: &[State], out: &mut Trace) -> Result<(), Error> {
    simulate_with(scenario, &Safety::NONE, reference, out)
}

/// [`simulate`] under safety limits: actuator saturation wraps the controller (so the
/// recorded torque is what the motors deliver) and the joint range stops the run.
///
/// # Errors
/// As [`simulate`], invalid limits, and [`Error::JointLimit`].
pub fn simulate_with(
    scenario: &Scenario,
    safety: &Safety,
    reference: &[State],
    out: &mut Trace,
) -> Result<(), Error> {
    simulate_interruptible(scenario, safety, reference, out, &mut |_| true)
}

/// [`simulate_with`] that asks `keep_going(step)` every [`INTERRUPT_CHECK_EVERY`] steps
/// and stops with [`Error::Interrupted`] (keeping the steps before) when it says no —
/// e.g. to answer Ctrl-C during a long run from Python.
///
/// # Errors
/// As [`simulate_with`], plus [`Error::Interrupted`].
pub fn simulate_interruptible(
    scenario: &Scenario,
    safety: &Safety,
    reference: &[State],
    out: &mut Trace,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<(), Error> {
    let (controller, plant) = prepare(scenario, safety, reference)?;
    let range = safety.joint_range.as_ref();
    let (d, x0, dt) = (&scenario.disturbance, scenario.x0, scenario.dt);
    if safety.actuator.is_none() {
        // No wrapper at all: the paper reproduction runs the bare controller.
        let mut c = controller;
        run_impl(&mut c, &plant, reference, d, x0, dt, range, out, keep_going)
    } else {
        let mut c = Limited::new(controller, safety.actuator, dt)?;
        run_impl(&mut c, &plant, reference, d, x0, dt, range, out, keep_going)
    }
}

/// Validates a run's inputs and builds its controller and plant (shared by
/// [`simulate_with`] and the timing runner).
pub(crate) fn prepare(
    scenario: &Scenario,
    safety: &Safety,
    reference: &[State],
) -> Result<(AnyController, Plant), Error> {
    safety.validate()?;
    check::positive("dt", scenario.dt)?;
    scenario.disturbance.validate()?;
    for (name, v) in [("x0", scenario.x0)] {
        for c in v.to_array() {
            check::finite(name, c)?;
        }
    }
    for r in reference {
        for c in r.to_array() {
            check::finite("reference", c)?;
        }
    }
    let controller = scenario.controller.build(scenario.nominal, scenario.dt)?;
    let plant = Plant::new(scenario.plant, scenario.true_leg, scenario.dt)?;
    Ok((controller, plant))
}

/// One run of a batch: a scenario, its safety limits and its reference samples
/// (`x_d(0..=N)`, as for [`simulate`]).
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    /// What to run.
    pub scenario: &'a Scenario,
    /// Its limits ([`Safety::NONE`] for none).
    pub safety: &'a Safety,
    /// Its reference.
    pub reference: &'a [State],
}

/// What one run of a batch produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The recorded steps: all of them, or those before the step that stopped the run.
    pub trace: Trace,
    /// `Ok`, or the error that refused ([`Error::InvalidParam`], …) or stopped
    /// ([`Error::Diverged`], [`Error::JointLimit`]) the run.
    pub result: Result<(), Error>,
}

impl Job<'_> {
    /// Runs this job alone: [`simulate_with`] into a trace allocated here.
    pub fn run(&self) -> Outcome {
        self.run_interruptible(&mut |_| true)
    }

    /// [`Job::run`] with the `keep_going` hook of [`simulate_interruptible`].
    pub fn run_interruptible(&self, keep_going: &mut dyn FnMut(usize) -> bool) -> Outcome {
        let mut trace = Trace::new(self.steps());
        let result = simulate_interruptible(
            self.scenario,
            self.safety,
            self.reference,
            &mut trace,
            keep_going,
        );
        Outcome { trace, result }
    }

    /// Control steps of this job: `reference.len() − 1`.
    pub fn steps(&self) -> usize {
        self.reference.len().saturating_sub(1)
    }

    /// Runs this job into `scratch` (replaced by a larger trace if it is too small) and
    /// returns `extract(&scratch, result)`.
    pub fn run_into<T>(
        &self,
        scratch: &mut Trace,
        extract: impl FnOnce(&Trace, Result<(), Error>) -> T,
    ) -> T {
        if scratch.capacity() < self.steps() {
            *scratch = Trace::new(self.steps());
        }
        // A run refused before its first step records nothing; the previous run's steps
        // must not show through.
        scratch.len = 0;
        let result = simulate_with(self.scenario, self.safety, self.reference, scratch);
        extract(scratch, result)
    }
}

/// [`simulate_batch`] for callers that keep only part of each trace: every job runs into
/// a scratch trace reused by its thread, and `extract(&trace, result)` turns it into the
/// `T` returned for that job, in input order. A trace of a few hundred kilobytes per run
/// is then written into memory the thread already has instead of freshly mapped pages
/// (on the benchmark machine the page faults of fresh traces are a visible share of a
/// paper run). The runs are computed exactly as by [`simulate_batch`].
pub fn simulate_batch_map<T, F>(jobs: &[Job<'_>], extract: F) -> Vec<T>
where
    T: Send,
    F: Fn(&Trace, Result<(), Error>) -> T + Sync,
{
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        use std::cell::RefCell;
        std::thread_local! {
            static SCRATCH: RefCell<Trace> = RefCell::new(Trace::new(0));
        }
        jobs.par_iter()
            .with_max_len(1)
            .map(|job| {
                SCRATCH.with(|s| match s.try_borrow_mut() {
                    Ok(mut scratch) => job.run_into(&mut scratch, &extract),
                    // Re-entered on this thread (an `extract` that runs rayon work can make
                    // the thread pick up another job): that job gets its own trace.
                    Err(_) => job.run_into(&mut Trace::new(job.steps()), &extract),
                })
            })
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        let mut scratch = Trace::new(0);
        jobs.iter()
            .map(|job| job.run_into(&mut scratch, &extract))
            .collect()
    }
}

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

/// Runs every job and returns the outcomes in input order. One failing job does not
/// affect the others: its error is in its own [`Outcome`].
///
/// With the `parallel` feature the jobs run on the current rayon thread pool (the global
/// one, a thread per core, unless called inside `ThreadPool::install`); without it, one
/// after another. Every job is computed by the same sequential code ([`Job::run`]) on one
/// thread, so each outcome is bit-identical to running that job alone, whatever the
/// number of threads or the order in which they pick jobs up.
pub fn simulate_batch(jobs: &[Job<'_>]) -> Vec<Outcome> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        // One job per task: jobs take a millisecond or more, so splitting finer than
        // that costs nothing measurable and balances uneven run lengths.
        jobs.par_iter().with_max_len(1).map(Job::run).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        jobs.iter().map(Job::run).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shrink_keeps_recorded_steps_dense() {
        let mut tr = Trace::new(5);
        for k in 0..3 {
            let v = Vector2::new(k as f64, 10.0 + k as f64);
            let st = State::new(v, v);
            tr.record(k, k as f64, &st, &st, &v, &v, &v);
        }
        tr.shrink_to_len();
        assert_eq!(tr.capacity(), 3);
        assert_eq!(tr.q, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        assert_eq!(tr.t, vec![0.0, 1.0, 2.0]);
    }
}
