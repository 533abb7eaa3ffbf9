//! Running jobs (`simulate`, `simulate_batch`, `step_latencies`), the open-loop plant
//! (`integrate`), and the core's rules for the Python layer (`check_*`, the name lists).

use std::sync::atomic::Ordering;

use exo_core::prelude::*;
use exo_core::summary;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{Count, Real, count, to_u32};
use crate::errors::{PyExoError, config_error, plant_error, stop_error};
use crate::gil::{Counted, Progress, enter_core, enter_core_with};
use crate::job::{PyJob, job_of, jobs_of, safety_from};
use crate::leg::PyLeg;
use crate::params::{config_from_dict, defaults_dict};
use crate::plant::PyPlant;

/// Advances a plant open loop under a given torque sequence `tau` (shape `(2, N)`,
/// N·m, held over each period) from `x0`; returns `q` and `qd` of shape `(2, N+1)`,
/// column 0 being `x0`.
#[pyfunction]
// Literal default so the text signature shows it; `tests/test_plant.py` pins it to
// `DEFAULT_SUBSTEPS`.
#[pyo3(signature = (*, leg, x0, tau, dt, plant = "continuous", substeps = 2))]
pub fn integrate<'py>(
    py: Python<'py>,
    leg: PyLeg,
    x0: [f64; 4],
    tau: PyReadonlyArray2<'py, f64>,
    dt: f64,
    plant: &str,
    substeps: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let tau = tau.as_array();
    if tau.nrows() != 2 {
        return Err(config_error(
            py,
            format!("tau must have shape (2, N), got {:?}", tau.shape()),
        ));
    }
    let torques: Vec<nalgebra::Vector2<f64>> = tau
        .row(0)
        .iter()
        .zip(tau.row(1).iter())
        .map(|(a, b)| nalgebra::Vector2::new(*a, *b))
        .collect();
    if torques.len() > MAX_STEPS {
        return Err(config_error(
            py,
            format!(
                "tau has {} steps; at most {MAX_STEPS} (MAX_STEPS)",
                torques.len()
            ),
        ));
    }
    let plant = PlantModel::new(
        PlantKind::from_name(plant, substeps).map_err(PyExoError)?,
        leg.0,
        dt,
    )
    .map_err(PyExoError)?;
    let n = torques.len();
    let x0 = State::from_array(x0);
    let states = enter_core(py, move |_| {
        let mut states = vec![x0; n + 1];
        let outcome = match states.split_first_mut() {
            Some((_, rest)) => plant.integrate(x0, &torques, rest),
            None => Ok(()),
        };
        outcome.map(|()| states)
    })?;
    let states = states.map_err(PyExoError)?;
    let channel = |f: fn(&State) -> [f64; 2]| -> Vec<f64> {
        let (a, b): (Vec<f64>, Vec<f64>) = states
            .iter()
            .map(|x| {
                let v = f(x);
                (v[0], v[1])
            })
            .unzip();
        a.into_iter().chain(b).collect()
    };
    let q = channel(|x| [x.q.x, x.q.y]);
    let qd = channel(|x| [x.qd.x, x.qd.y]);
    let d = PyDict::new(py);
    for (key, v) in [("q", q), ("qd", qd)] {
        let a = Array2::from_shape_vec((2, n + 1), v)
            .map_err(|e| config_error(py, format!("internal shape error for `{key}`: {e}")))?;
        d.set_item(key, a.into_pyarray(py))?;
    }
    Ok(d)
}

/// The disturbance torque the runner applies at steps `k = 0..steps`, shape `(2, steps)`:
/// for loops outside exoctl (OpenSim), so every plant gets the same numbers.
#[pyfunction]
#[pyo3(signature = (*, kind, amplitude, frequency, steps, dt))]
pub fn disturbance_series<'py>(
    py: Python<'py>,
    kind: &str,
    amplitude: Real,
    frequency: Real,
    steps: Count,
    dt: Real,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let d = Disturbance::from_name(kind, amplitude.0, frequency.0).map_err(PyExoError)?;
    let dt = dt.0;
    let steps = usize::try_from(steps.0).unwrap_or(usize::MAX);
    if steps > MAX_STEPS {
        return Err(config_error(
            py,
            format!("steps = {steps}: at most {MAX_STEPS} (MAX_STEPS)"),
        ));
    }
    let values: Vec<nalgebra::Vector2<f64>> = (0..steps).map(|k| d.at(k, dt)).collect();
    let flat: Vec<f64> = values
        .iter()
        .map(|v| v.x)
        .chain(values.iter().map(|v| v.y))
        .collect();
    Array2::from_shape_vec((2, steps), flat)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| config_error(py, format!("internal shape error: {e}")))
}

/// The documented exoskeleton safety profile: actuator limits and joint range.
#[pyfunction]
pub fn exoskeleton_limits(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let (a, r) = (ActuatorLimits::EXOSKELETON, JointRange::EXOSKELETON);
    let d = PyDict::new(py);
    d.set_item("max_torque", a.max_torque.to_vec())?;
    d.set_item("max_rate", a.max_rate.to_vec())?;
    d.set_item("joint_min", r.min.to_vec())?;
    d.set_item("joint_max", r.max.to_vec())?;
    Ok(d)
}

/// Checks a plant name and substep count as a job would.
#[pyfunction]
#[pyo3(signature = (name, substeps = None), text_signature = "(name, substeps=2)")]
pub fn check_plant(
    py: Python<'_>,
    name: &str,
    substeps: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let substeps = match substeps {
        Some(n) => count(py, "substeps", n)?,
        None => u64::from(DEFAULT_SUBSTEPS),
    };
    let substeps = to_u32(substeps, |n| PlantKind::from_name(name, n).map(|_| ()))?;
    PlantKind::from_name(name, substeps)
        .map(|_| ())
        .map_err(|e| PyExoError(e).into())
}

/// Checks a disturbance as a job would.
#[pyfunction]
pub fn check_disturbance(kind: &str, amplitude: Real, frequency: Real) -> PyResult<()> {
    Disturbance::from_name(kind, amplitude.0, frequency.0)
        .map(|_| ())
        .map_err(|e| PyExoError(e).into())
}

/// Checks safety limits as a job would (a missing part is no limit).
#[pyfunction]
#[pyo3(signature = (max_torque = None, max_rate = None, joint_min = None, joint_max = None))]
pub fn check_limits(
    py: Python<'_>,
    max_torque: Option<Bound<'_, PyAny>>,
    max_rate: Option<Bound<'_, PyAny>>,
    joint_min: Option<Bound<'_, PyAny>>,
    joint_max: Option<Bound<'_, PyAny>>,
) -> PyResult<()> {
    safety_from(
        py,
        max_torque.as_ref(),
        max_rate.as_ref(),
        joint_min.as_ref(),
        joint_max.as_ref(),
    )
    .map(|_| ())
}

/// The number of steps of a run of `duration` s at period `dt` s (a whole number,
/// 1 ..= `MAX_STEPS`).
#[pyfunction]
pub fn steps_for(dt: Real, duration: Real) -> PyResult<usize> {
    exo_core::sim::steps_for(dt.0, duration.0).map_err(|e| PyExoError(e).into())
}

/// The default parameters of controller `name` (`csmc`, `ftsmc`, `afoftsmc`).
#[pyfunction]
pub fn controller_defaults<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    defaults_dict(py, name)
}

/// Checks `params` for controller `name` at sampling period `dt` without running:
/// unknown keys, wrong types and out-of-range values raise `ConfigError`.
#[pyfunction]
#[pyo3(signature = (name, params, dt = Real(0.001)), text_signature = "(name, params, dt=0.001)")]
pub fn check_controller(
    py: Python<'_>,
    name: &str,
    params: Option<Bound<'_, PyDict>>,
    dt: Real,
) -> PyResult<()> {
    let cfg = config_from_dict(py, name, params.as_ref())?;
    cfg.validate(dt.0).map_err(|e| PyExoError(e).into())
}

/// A run's trace as the dict of arrays `simulate` returns: `t`, `q`, `qd`, `q_ref`,
/// `qd_ref`, `tau`, `s`, `disturbance`. The reference's shared arrays are used for a
/// complete run.
fn trace_to_dict<'py>(py: Python<'py>, job: &PyJob, tr: Trace) -> PyResult<Bound<'py, PyDict>> {
    let n = tr.len();
    let s = tr.into_series();
    run_dict(py, job, n, [s.q, s.qd, s.tau, s.s, s.disturbance])
}

/// The dict of a run of `n` steps from its own series (in [`KEPT`] order, each `(2, n)`)
/// and its job's shared reference arrays.
fn run_dict<'py>(
    py: Python<'py>,
    job: &PyJob,
    n: usize,
    series: [Vec<f64>; 5],
) -> PyResult<Bound<'py, PyDict>> {
    let [t, q_ref, qd_ref] = job.reference(py).get().series(py, n)?;
    let d = PyDict::new(py);
    d.set_item("t", t)?;
    d.set_item("q_ref", q_ref)?;
    d.set_item("qd_ref", qd_ref)?;
    for (key, v) in KEPT.iter().zip(series) {
        let a = Array2::from_shape_vec((2, n), v)
            .map_err(|e| config_error(py, format!("internal shape error for `{key}`: {e}")))?;
        d.set_item(*key, a.into_pyarray(py))?;
    }
    Ok(d)
}

/// The Python form of a run's end: its results `arrays`, or the exception it raises
/// (`DivergenceError`/`JointLimitError` carrying them as the partial results,
/// `ConfigError`).
fn outcome_to_py<'py>(
    py: Python<'py>,
    arrays: Bound<'py, PyDict>,
    result: Result<(), exo_core::Error>,
) -> PyResult<Bound<'py, PyDict>> {
    match result {
        Ok(()) => Ok(arrays),
        Err(e @ (exo_core::Error::Diverged { .. } | exo_core::Error::JointLimit { .. })) => {
            Err(stop_error(py, &e, Some(arrays)))
        }
        Err(e) => Err(PyExoError(e).into()),
    }
}

/// How a run on a Python plant ended: as the runner says, or with the plant's own
/// exception at a step.
enum PlantRun {
    Finished(Result<(), exo_core::Error>),
    Raised { step: usize, t: f64, cause: PyErr },
}

/// Runs `core` on the Python object `plant` (`reset(x0)`, `step(tau) -> x`) into
/// `recorder`, with the GIL held and Ctrl-C checked every step (raised as the error);
/// `progress`, if given, is told the step reached about every [`PROGRESS_EVERY`].
fn run_on_python_plant<R: Recorder>(
    py: Python<'_>,
    core: &Job,
    plant: Bound<'_, PyAny>,
    recorder: &mut R,
    progress: Option<&Progress>,
) -> PyResult<PlantRun> {
    let mut plant = PyPlant::new(plant, core.scenario().dt)?;
    let mut interrupt: Option<PyErr> = None;
    let mut last_report = std::time::Instant::now();
    let mut watch = EveryStep(|step| {
        let reported = match &progress {
            Some(p) if last_report.elapsed() >= PROGRESS_EVERY => {
                last_report = std::time::Instant::now();
                p.report(py, step)
            }
            _ => Ok(()),
        };
        match reported.and_then(|()| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                interrupt = Some(e);
                false
            }
        }
    });
    let result = core.run(
        recorder,
        RunOptions {
            plant: Some(&mut plant),
            watch: Some(&mut watch),
        },
    );
    if let Some(e) = interrupt {
        return Err(e);
    }
    match (result, plant.error.take()) {
        (Err(exo_core::Error::PlantFailed { step, t }), Some(cause)) => {
            // Ctrl-C, SystemExit or GeneratorExit while the plant's own Python code ran
            // ask the program to stop: not a fault of the plant, so they pass unchanged.
            if !cause.is_instance_of::<PyException>(py) {
                return Err(cause);
            }
            Ok(PlantRun::Raised { step, t, cause })
        }
        (result, _) => Ok(PlantRun::Finished(result)),
    }
}

/// Runs `core` on its built-in plant into `recorder`, with the GIL released; `progress`,
/// if given, is told the step reached from the polling thread.
fn run_in_core<R: Recorder + Send>(
    py: Python<'_>,
    core: &Job,
    mut recorder: R,
    progress: Option<&Progress>,
) -> PyResult<(R, Result<(), exo_core::Error>)> {
    let run = |watch: &mut dyn Watch| {
        let result = core.run(
            &mut recorder,
            RunOptions {
                plant: None,
                watch: Some(watch),
            },
        );
        (recorder, result)
    };
    match progress {
        // The fast path keeps its bare flag: no counter without a callback.
        None => enter_core(py, |stop| run(&mut { stop })),
        Some(p) => enter_core_with(py, Some(p), |stop, done| run(&mut Counted { stop, done })),
    }
}

/// Runs one job entirely in Rust: on its built-in plant with the GIL released, or, with
/// `plant`, on that Python object (`reset(x0)`, `step(tau) -> x`) with the GIL held.
/// The same runner in both cases: finite checks, limits, joint-range stop, Ctrl-C.
///
/// `progress(done, total)` (steps), if given, is called at the start, about every 20 ms
/// while the run goes on, and with `done = total` when it completes; an exception it
/// raises stops the run and is raised.
#[pyfunction]
#[pyo3(signature = (job, *, plant = None, progress = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    job: Bound<'py, PyAny>,
    plant: Option<Bound<'py, PyAny>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let job = job_of(&job, "job")?;
    let pj = job.get();
    let core = pj.job();
    let progress = progress
        .filter(|p| !p.is_none())
        .map(|p| Progress::new(p.unbind(), core.steps()));
    if let Some(p) = &progress {
        p.report(py, 0)?;
    }
    let Some(plant) = plant.filter(|p| !p.is_none()) else {
        let (trace, result) = run_in_core(py, core, Trace::default(), progress.as_ref())?;
        return finish(py, pj, trace, result, progress.as_ref());
    };
    let mut trace = Trace::default();
    match run_on_python_plant(py, core, plant, &mut trace, progress.as_ref())? {
        PlantRun::Raised { step, t, cause } => {
            let partial = trace_to_dict(py, pj, trace)?;
            Err(plant_error(py, step, t, cause, partial))
        }
        PlantRun::Finished(result) => finish(py, pj, trace, result, progress.as_ref()),
    }
}

/// The `(name, unit, description)` of every column of a summary row, in order: the
/// core's one list, which `exoctl.study` reads.
pub fn metric_columns() -> Vec<(String, &'static str, String)> {
    (0..summary::COLUMNS)
        .filter_map(summary::column)
        .map(|(joint, m)| match joint {
            Some(j) => (
                format!("{j}_{}", m.name),
                m.unit,
                format!("{j}: {}", m.description),
            ),
            None => (m.name.to_owned(), m.unit, m.description.to_owned()),
        })
        .collect()
}

/// `outcome` of a run that failed otherwise than by diverging or reaching its joint
/// limit (a controller that cannot be built, an interrupted run).
const OUTCOME_ERROR: &str = "error";

/// One summarized run as `summarize` and `summarize_batch` report it: its metrics (NaN
/// for a failed run), outcome, stop step (-1 if none), steps recorded and message.
struct Reduced {
    values: [f64; summary::COLUMNS],
    outcome: &'static str,
    stop_step: i64,
    steps: i64,
    error: String,
}

impl From<Result<SummaryRow, exo_core::Error>> for Reduced {
    fn from(row: Result<SummaryRow, exo_core::Error>) -> Self {
        let count = |n: usize| i64::try_from(n).unwrap_or(i64::MAX);
        match row {
            Ok(r) => Self {
                values: r.values,
                outcome: r.outcome.name(),
                stop_step: r.stop_step().map_or(-1, count),
                steps: count(r.steps),
                error: r.stop.as_ref().map(ToString::to_string).unwrap_or_default(),
            },
            Err(e) => Self {
                values: [f64::NAN; summary::COLUMNS],
                outcome: OUTCOME_ERROR,
                stop_step: -1,
                steps: 0,
                error: e.to_string(),
            },
        }
    }
}

/// Runs one job in metrics mode: no trace is kept, the run is reduced as it runs to the
/// row of `METRIC_COLUMNS` (exo_core's `Summary`). On its built-in plant with the GIL
/// released, or on the Python object `plant` as `simulate` does.
///
/// Returns a dict: `metrics` (float64, one value per column; each window over the steps
/// recorded, NaN where it is empty), `outcome` (`"ok"`, `"diverged"`, `"joint_limit"`,
/// or `"error"` for a run that could not start), `stop_step` (-1 for a finished run),
/// `steps` (recorded) and `error` (the stop's message, `""` for ok). A diverged or
/// stopped run is returned, not raised; the plant's own exception raises `PlantError`
/// whose `partial` is this dict for the steps done.
#[pyfunction]
#[pyo3(signature = (job, *, plant = None))]
pub fn summarize<'py>(
    py: Python<'py>,
    job: Bound<'py, PyAny>,
    plant: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let job = job_of(&job, "job")?;
    let core = job.get().job();
    let Some(plant) = plant.filter(|p| !p.is_none()) else {
        let (s, result) = run_in_core(py, core, Summary::default(), None)?;
        return reduced_to_dict(py, s.finish(result).into());
    };
    let mut s = Summary::default();
    match run_on_python_plant(py, core, plant, &mut s, None)? {
        PlantRun::Raised { step, t, cause } => {
            let partial = reduced_to_dict(py, s.finish(Ok(())).into())?;
            partial.set_item("outcome", OUTCOME_ERROR)?;
            Err(plant_error(py, step, t, cause, partial))
        }
        PlantRun::Finished(result) => reduced_to_dict(py, s.finish(result).into()),
    }
}

fn reduced_to_dict(py: Python<'_>, r: Reduced) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("metrics", r.values.to_vec().into_pyarray(py))?;
    d.set_item("outcome", r.outcome)?;
    d.set_item("stop_step", r.stop_step)?;
    d.set_item("steps", r.steps)?;
    d.set_item("error", r.error)?;
    Ok(d)
}

/// Runs many jobs in metrics mode on every core (the core's batch, each run reduced by a
/// `Summary` as it runs: no trace kept, so any number of runs fits), with the GIL
/// released for the whole batch; Ctrl-C stops every run within about a step and raises
/// KeyboardInterrupt. Each row is bit-identical to `summarize` of its job.
///
/// Returns a dict of the columns of `summarize`, one entry per job in input order:
/// `metrics` (float64, shape `(len(jobs), len(METRIC_COLUMNS))`), `outcome` and `error`
/// (lists of str), `stop_step` and `steps` (int64 arrays).
#[pyfunction]
pub fn summarize_batch<'py>(
    py: Python<'py>,
    jobs: Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let jobs = jobs_of(&jobs)?;
    let core: Vec<&Job> = jobs.iter().map(|j| j.get().job()).collect();
    let rows = enter_core(py, |stop| summary::summarize_batch(&core, stop))?;
    let n = rows.len();
    let mut values = Vec::with_capacity(n * summary::COLUMNS);
    let (mut outcome, mut error) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut stop_step, mut steps) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for r in rows.into_iter().map(Reduced::from) {
        values.extend_from_slice(&r.values);
        outcome.push(r.outcome);
        error.push(r.error);
        stop_step.push(r.stop_step);
        steps.push(r.steps);
    }
    let metrics = Array2::from_shape_vec((n, summary::COLUMNS), values)
        .map_err(|e| config_error(py, format!("internal shape error: {e}")))?;
    let d = PyDict::new(py);
    d.set_item("metrics", metrics.into_pyarray(py))?;
    d.set_item("outcome", outcome)?;
    d.set_item("stop_step", stop_step.into_pyarray(py))?;
    d.set_item("steps", steps.into_pyarray(py))?;
    d.set_item("error", error)?;
    Ok(d)
}

/// How often a run on a Python plant calls its progress callback.
const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_millis(20);

/// A finished run's dict or exception, after telling `progress` that a complete run is
/// done (a run that stopped early leaves its last report where it stopped).
fn finish<'py>(
    py: Python<'py>,
    pj: &PyJob,
    trace: Trace,
    result: Result<(), exo_core::Error>,
    progress: Option<&Progress>,
) -> PyResult<Bound<'py, PyDict>> {
    if let (Some(p), Ok(())) = (progress, &result) {
        p.report(py, trace.len())?;
    }
    outcome_to_py(py, trace_to_dict(py, pj, trace)?, result)
}

/// What a batch keeps of each run: the series that depend on the run (time and the
/// reference are the job's own inputs).
struct Kept {
    len: usize,
    series: [Vec<f64>; 5],
    result: Result<(), exo_core::Error>,
}

/// Names of `Kept::series`, in order.
const KEPT: [&str; 5] = ["q", "qd", "tau", "s", "disturbance"];

fn keep(tr: &Trace, result: Result<(), exo_core::Error>) -> Kept {
    let both = |v: [&[f64]; 2]| -> Vec<f64> { [v[0], v[1]].concat() };
    Kept {
        len: tr.len(),
        series: [
            both(tr.q()),
            both(tr.qd()),
            both(tr.tau()),
            both(tr.s()),
            both(tr.disturbance()),
        ],
        result,
    }
}

/// Runs many jobs on every core, with the GIL released for the whole batch.
///
/// Returns, in input order, each run's result dict, or for a run that failed the
/// exception `simulate` would raise (not raised). Each run is bit-identical to `simulate`
/// of its job. Ctrl-C stops every run within about a step and raises KeyboardInterrupt.
#[pyfunction]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    jobs: Bound<'py, PyAny>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let jobs = jobs_of(&jobs)?;
    let core: Vec<&Job> = jobs.iter().map(|j| j.get().job()).collect();
    // Checked before anything runs: every run's series are kept until the batch returns.
    let total = core
        .iter()
        .try_fold(0usize, |sum, j| sum.checked_add(j.steps()))
        .unwrap_or(usize::MAX);
    let max = exo_core::sim::MAX_BATCH_STEPS;
    if total > max {
        return Err(config_error(
            py,
            format!(
                "a batch of {} runs has {total} steps in all; one call keeps at most {max} \
                 (MAX_BATCH_STEPS, about 8 GB of series): split it, or use exoctl.study, \
                 which keeps one row per run",
                core.len()
            ),
        ));
    }
    let kept = enter_core(py, |stop| {
        exo_core::sim::simulate_batch(&core, Trace::default, |_, tr, r| keep(tr, r), stop)
    })?;
    let mut out = Vec::with_capacity(jobs.len());
    for (job, k) in jobs.iter().zip(kept) {
        let arrays = run_dict(py, job.get(), k.len, k.series)?;
        out.push(match outcome_to_py(py, arrays, k.result) {
            Ok(d) => d.into_any(),
            // Not raised: a failed run's exception stands in its slot.
            Err(e) => e.into_value(py).into_bound(py).into_any(),
        });
    }
    Ok(out)
}

/// Per-step latency of `job`'s controller in its closed loop, measured in Rust: the
/// wall time of each `Controller::step` in ns, minus the clock's own cost (the median
/// empty lap, measured first), for `repeats` runs one after another (`repeats × N`
/// values). The plant and the recording are not timed. The GIL is released while it
/// measures; Ctrl-C stops it between runs.
///
/// Raises what `simulate` raises if a run fails.
#[pyfunction]
#[pyo3(signature = (job, repeats = Count(1)), text_signature = "(job, repeats=1)")]
pub fn step_latencies<'py>(
    py: Python<'py>,
    job: Bound<'py, PyJob>,
    repeats: Count,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let core = job.get().job();
    let steps = core.steps();
    let repeats = usize::try_from(repeats.0).unwrap_or(usize::MAX);
    if repeats == 0 || repeats.saturating_mul(steps) > MAX_STEPS {
        return Err(config_error(
            py,
            format!(
                "repeats = {repeats}: repeats x steps ({steps}) must be between 1 and {MAX_STEPS} (MAX_STEPS)"
            ),
        ));
    }
    let measured = enter_core(py, |stop| {
        let overhead = exo_core::timing::timer_overhead_ns();
        let mut all = Vec::with_capacity(steps * repeats);
        let mut laps = vec![0u64; steps];
        for _ in 0..repeats {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let n = exo_core::timing::step_latencies(core, &mut laps)?;
            all.extend(
                laps.iter()
                    .take(n)
                    .map(|&lap| lap.saturating_sub(overhead) as f64),
            );
        }
        Ok::<_, exo_core::Error>(all)
    })?;
    let laps = measured.map_err(|e| match e {
        exo_core::Error::Diverged { .. } | exo_core::Error::JointLimit { .. } => {
            stop_error(py, &e, None)
        }
        e => PyExoError(e).into(),
    })?;
    Ok(laps.into_pyarray(py))
}

/// The number of threads `simulate_batch` runs on (a thread per core unless the
/// environment variable `RAYON_NUM_THREADS` sets it).
#[pyfunction]
pub fn batch_threads() -> usize {
    exo_core::sim::batch_threads()
}
