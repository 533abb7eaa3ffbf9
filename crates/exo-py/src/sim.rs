//! `simulate` and `controller_defaults`.

use exo_core::prelude::*;
use numpy::ndarray::{Array1, Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::errors::{PyExoError, config_error, stop_error};
use crate::leg::PyLeg;
use crate::params::{config_from_dict, defaults_dict};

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
    let plant = Plant::new(plant_kind(py, plant, substeps)?, leg.0, dt).map_err(PyExoError)?;
    let n = torques.len();
    let x0 = State::from_array(x0);
    let states = py.detach(move || {
        let mut states = vec![x0; n + 1];
        let outcome = match states.split_first_mut() {
            Some((_, rest)) => plant.integrate(x0, &torques, rest),
            None => Ok(()),
        };
        outcome.map(|()| states)
    });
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
    amplitude: f64,
    frequency: f64,
    steps: usize,
    dt: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let d = disturbance(py, kind, amplitude, frequency)?;
    d.validate().map_err(PyExoError)?;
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

/// The default parameters of controller `name` (`csmc`, `ftsmc`, `afoftsmc`).
#[pyfunction]
pub fn controller_defaults<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    defaults_dict(py, name)
}

/// Checks `params` for controller `name` at sampling period `dt` without running:
/// unknown keys, wrong types and out-of-range values raise `ConfigError`.
#[pyfunction]
#[pyo3(signature = (name, params, dt = 0.001))]
pub fn check_controller(
    py: Python<'_>,
    name: &str,
    params: Option<Bound<'_, PyDict>>,
    dt: f64,
) -> PyResult<()> {
    let cfg = config_from_dict(py, name, params.as_ref())?;
    cfg.build(exo_core::leg::LegParams::paper_subject(), dt)
        .map(|_| ())
        .map_err(|e| PyExoError(e).into())
}

fn plant_kind(py: Python<'_>, plant: &str, substeps: u32) -> PyResult<PlantKind> {
    match plant {
        "continuous" => Ok(PlantKind::Continuous { substeps }),
        "discrete" => Ok(PlantKind::Discrete),
        other => Err(config_error(
            py,
            format!("unknown plant `{other}`: expected \"continuous\" or \"discrete\""),
        )),
    }
}

fn disturbance(
    py: Python<'_>,
    kind: &str,
    amplitude: f64,
    frequency: f64,
) -> PyResult<Disturbance> {
    match kind {
        "none" => Ok(Disturbance::None),
        "paper" => Ok(Disturbance::PaperSin { amplitude }),
        "sin_time" => Ok(Disturbance::TimeSin {
            amplitude,
            frequency,
        }),
        other => Err(config_error(
            py,
            format!("unknown disturbance `{other}`: expected \"none\", \"paper\" or \"sin_time\""),
        )),
    }
}

/// Reference samples from `(2, N+1)` angle and velocity arrays.
fn reference_states(
    py: Python<'_>,
    q: ArrayView2<'_, f64>,
    qd: ArrayView2<'_, f64>,
) -> PyResult<Vec<State>> {
    if q.nrows() != 2 || q.shape() != qd.shape() {
        return Err(config_error(
            py,
            format!(
                "q_ref and qd_ref must both have shape (2, N+1); got {:?} and {:?}",
                q.shape(),
                qd.shape()
            ),
        ));
    }
    let (q_hip, q_knee) = (q.row(0), q.row(1));
    let (v_hip, v_knee) = (qd.row(0), qd.row(1));
    Ok(q_hip
        .iter()
        .zip(q_knee.iter())
        .zip(v_hip.iter().zip(v_knee.iter()))
        .map(|((a, b), (c, d))| State::from_array([*a, *b, *c, *d]))
        .collect())
}

fn trace_to_dict<'py>(py: Python<'py>, mut tr: Trace) -> PyResult<Bound<'py, PyDict>> {
    tr.shrink_to_len();
    let n = tr.len();
    let d = PyDict::new(py);
    d.set_item("t", Array1::from(tr.t).into_pyarray(py))?;
    for (key, v) in [
        ("q", tr.q),
        ("qd", tr.qd),
        ("q_ref", tr.q_ref),
        ("qd_ref", tr.qd_ref),
        ("tau", tr.tau),
        ("s", tr.s),
        ("disturbance", tr.disturbance),
    ] {
        let a = Array2::from_shape_vec((2, n), v)
            .map_err(|e| config_error(py, format!("internal shape error for `{key}`: {e}")))?;
        d.set_item(key, a.into_pyarray(py))?;
    }
    Ok(d)
}

/// Converted references, keyed by the addresses and shape of their arrays: the jobs of a
/// batch usually share one reference, converted (and later returned) once.
#[derive(Default)]
struct References {
    seen: Vec<(RefKey, Arc<[State]>)>,
}

/// Addresses of the angle and velocity arrays and their length.
type RefKey = (usize, usize, usize);

impl References {
    fn get(
        &mut self,
        py: Python<'_>,
        q: &PyReadonlyArray2<'_, f64>,
        qd: &PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Arc<[State]>> {
        // The arrays stay alive (and unchanged: they are borrowed read-only) for the whole
        // call, so their addresses identify them.
        let (q, qd) = (q.as_array(), qd.as_array());
        let key = (q.as_ptr() as usize, qd.as_ptr() as usize, q.len());
        if let Some((_, r)) = self.seen.iter().find(|(k, _)| *k == key) {
            return Ok(Arc::clone(r));
        }
        let r: Arc<[State]> = reference_states(py, q, qd)?.into();
        self.seen.push((key, Arc::clone(&r)));
        Ok(r)
    }
}

/// One run's inputs, converted and checked: what the core's runner takes.
struct RunInputs {
    scenario: Scenario,
    safety: Safety,
    /// Shared by the jobs of a batch that pass the same reference arrays.
    reference: Arc<[State]>,
}

impl RunInputs {
    fn job(&self) -> Job<'_> {
        Job {
            scenario: &self.scenario,
            safety: &self.safety,
            reference: &self.reference,
        }
    }
}

/// Converts `simulate`'s keyword arguments; shared with `simulate_batch`.
#[allow(clippy::too_many_arguments)]
fn run_inputs<'py>(
    py: Python<'py>,
    leg: PyLeg,
    true_leg: PyLeg,
    controller: &str,
    params: Option<&Bound<'py, PyDict>>,
    plant: &str,
    substeps: u32,
    q_ref: &PyReadonlyArray2<'py, f64>,
    qd_ref: &PyReadonlyArray2<'py, f64>,
    x0: &PyReadonlyArray1<'py, f64>,
    dt: f64,
    disturbance: &str,
    amplitude: f64,
    frequency: f64,
    max_torque: Option<[f64; 2]>,
    max_rate: Option<[f64; 2]>,
    joint_min: Option<[f64; 2]>,
    joint_max: Option<[f64; 2]>,
    references: &mut References,
) -> PyResult<RunInputs> {
    let joint_range = match (joint_min, joint_max) {
        (Some(min), Some(max)) => Some(JointRange { min, max }),
        (None, None) => None,
        _ => {
            return Err(config_error(
                py,
                "joint_min and joint_max must be given together (or neither)",
            ));
        }
    };
    let safety = Safety {
        actuator: ActuatorLimits {
            max_torque: max_torque.unwrap_or([f64::INFINITY; 2]),
            max_rate: max_rate.unwrap_or([f64::INFINITY; 2]),
        },
        joint_range,
    };
    let x0 = x0.as_array();
    let x0: [f64; 4] = match x0.as_slice().map(<[f64; 4]>::try_from) {
        Some(Ok(a)) => a,
        _ => {
            return Err(config_error(
                py,
                format!(
                    "x0 must be a contiguous array of 4 numbers, got shape {:?}",
                    x0.shape()
                ),
            ));
        }
    };
    let reference = references.get(py, q_ref, qd_ref)?;
    let scenario = Scenario {
        nominal: leg.0,
        true_leg: true_leg.0,
        controller: config_from_dict(py, controller, params)?,
        plant: plant_kind(py, plant, substeps)?,
        disturbance: self::disturbance(py, disturbance, amplitude, frequency)?,
        x0: State::from_array(x0),
        dt,
    };
    Ok(RunInputs {
        scenario,
        safety,
        reference,
    })
}

/// The Python form of an outcome: the trace dict, or the exception the run raises
/// (`DivergenceError`/`JointLimitError` with the partial trace, `ConfigError`).
fn outcome_to_py(py: Python<'_>, outcome: Outcome) -> Result<Bound<'_, PyDict>, PyErr> {
    match outcome.result {
        Ok(()) => trace_to_dict(py, outcome.trace),
        Err(e @ (exo_core::Error::Diverged { .. } | exo_core::Error::JointLimit { .. })) => {
            let partial = trace_to_dict(py, outcome.trace)?;
            Err(stop_error(py, &e, Some(partial)))
        }
        Err(e) => Err(PyExoError(e).into()),
    }
}

/// Runs one closed-loop simulation entirely in Rust, with the GIL released.
#[pyfunction]
#[pyo3(signature = (*, leg, true_leg, controller, params, plant, substeps, q_ref, qd_ref, x0, dt, disturbance, amplitude, frequency, max_torque = None, max_rate = None, joint_min = None, joint_max = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    leg: PyLeg,
    true_leg: PyLeg,
    controller: &str,
    params: Option<Bound<'py, PyDict>>,
    plant: &str,
    substeps: u32,
    q_ref: PyReadonlyArray2<'py, f64>,
    qd_ref: PyReadonlyArray2<'py, f64>,
    x0: PyReadonlyArray1<'py, f64>,
    dt: f64,
    disturbance: &str,
    amplitude: f64,
    frequency: f64,
    max_torque: Option<[f64; 2]>,
    max_rate: Option<[f64; 2]>,
    joint_min: Option<[f64; 2]>,
    joint_max: Option<[f64; 2]>,
) -> PyResult<Bound<'py, PyDict>> {
    let inputs = run_inputs(
        py,
        leg,
        true_leg,
        controller,
        params.as_ref(),
        plant,
        substeps,
        &q_ref,
        &qd_ref,
        &x0,
        dt,
        disturbance,
        amplitude,
        frequency,
        max_torque,
        max_rate,
        joint_min,
        joint_max,
        &mut References::default(),
    )?;
    // Ctrl-C: every `INTERRUPT_CHECK_EVERY` steps the run briefly re-attaches to look
    // for a pending signal; the handler's exception (KeyboardInterrupt) is raised here.
    let mut interrupt: Option<PyErr> = None;
    let outcome = py.detach(|| {
        let mut keep_going = |_: usize| match Python::attach(|py| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                interrupt = Some(e);
                false
            }
        };
        inputs.job().run_interruptible(&mut keep_going)
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    outcome_to_py(py, outcome)
}

/// A required key of a batch job's dict.
fn required<'py, T: FromPyObjectOwned<'py>>(
    py: Python<'py>,
    job: &Bound<'py, PyDict>,
    index: usize,
    key: &str,
) -> PyResult<T> {
    let value = job
        .get_item(key)?
        .ok_or_else(|| config_error(py, format!("jobs[{index}] lacks `{key}`")))?;
    value.extract::<T>().map_err(|e| {
        let e: PyErr = e.into();
        config_error(py, format!("jobs[{index}]: `{key}`: {e}"))
    })
}

/// An optional key (absent or None).
fn optional<'py, T: FromPyObjectOwned<'py>>(
    py: Python<'py>,
    job: &Bound<'py, PyDict>,
    index: usize,
    key: &str,
) -> PyResult<Option<T>> {
    match job.get_item(key)? {
        Some(v) if !v.is_none() => v.extract::<T>().map(Some).map_err(|e| {
            let e: PyErr = e.into();
            config_error(py, format!("jobs[{index}]: `{key}`: {e}"))
        }),
        _ => Ok(None),
    }
}

/// The keys a batch job may have: `simulate`'s keyword arguments.
const JOB_KEYS: [&str; 17] = [
    "leg",
    "true_leg",
    "controller",
    "params",
    "plant",
    "substeps",
    "q_ref",
    "qd_ref",
    "x0",
    "dt",
    "disturbance",
    "amplitude",
    "frequency",
    "max_torque",
    "max_rate",
    "joint_min",
    "joint_max",
];

fn job_inputs<'py>(
    py: Python<'py>,
    index: usize,
    job: &Bound<'py, PyDict>,
    references: &mut References,
) -> PyResult<RunInputs> {
    for key in job.keys() {
        let key: String = key.extract()?;
        if !JOB_KEYS.contains(&key.as_str()) {
            return Err(config_error(
                py,
                format!(
                    "jobs[{index}]: unknown key `{key}` (allowed: {})",
                    JOB_KEYS.join(", ")
                ),
            ));
        }
    }
    let params: Option<Bound<'py, PyDict>> = optional(py, job, index, "params")?;
    let controller: String = required(py, job, index, "controller")?;
    let plant: String = required(py, job, index, "plant")?;
    let disturbance: String = required(py, job, index, "disturbance")?;
    run_inputs(
        py,
        required(py, job, index, "leg")?,
        required(py, job, index, "true_leg")?,
        &controller,
        params.as_ref(),
        &plant,
        required(py, job, index, "substeps")?,
        &required(py, job, index, "q_ref")?,
        &required(py, job, index, "qd_ref")?,
        &required(py, job, index, "x0")?,
        required(py, job, index, "dt")?,
        &disturbance,
        required(py, job, index, "amplitude")?,
        required(py, job, index, "frequency")?,
        optional(py, job, index, "max_torque")?,
        optional(py, job, index, "max_rate")?,
        optional(py, job, index, "joint_min")?,
        optional(py, job, index, "joint_max")?,
        references,
    )
    .map_err(|e| {
        // Say which job a configuration error belongs to.
        if e.is_instance_of::<crate::errors::ExoError>(py) {
            config_error(py, format!("jobs[{index}]: {}", e.value(py)))
        } else {
            e
        }
    })
}

/// Jobs per GIL-free stretch: between stretches the batch checks for Ctrl-C. A stretch
/// is tens of milliseconds on two cores for the paper's 3 s runs.
const CHUNK: usize = 64;

/// What a batch keeps of each run: the series that depend on the run. Time and the
/// reference are the job's own inputs, shared between the runs that have them.
struct Kept {
    len: usize,
    series: [Vec<f64>; 5],
    result: Result<(), exo_core::Error>,
}

/// Names of `Kept::series`, in order.
const KEPT: [&str; 5] = ["q", "qd", "tau", "s", "disturbance"];

fn keep(tr: &Trace, result: Result<(), exo_core::Error>) -> Kept {
    let both = |v: &[f64]| -> Vec<f64> {
        let mut out = Vec::with_capacity(2 * tr.len());
        out.extend_from_slice(tr.joint(v, 0));
        out.extend_from_slice(tr.joint(v, 1));
        out
    };
    Kept {
        len: tr.len(),
        series: [
            both(&tr.q),
            both(&tr.qd),
            both(&tr.tau),
            both(&tr.s),
            both(&tr.disturbance),
        ],
        result,
    }
}

/// `t`, `q_ref` and `qd_ref` arrays.
type InputSeries<'py> = [Bound<'py, PyAny>; 3];

/// `t`, `q_ref` and `qd_ref` of the first `n` steps of a run on `reference` with `dt`,
/// as the runner records them (`t = k·dt`).
fn input_series<'py>(
    py: Python<'py>,
    reference: &[State],
    dt: f64,
    n: usize,
) -> PyResult<InputSeries<'py>> {
    let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let pick = |f: fn(&State) -> (f64, f64)| -> PyResult<Bound<'py, PyAny>> {
        let mut v = Vec::with_capacity(2 * n);
        v.extend(reference.iter().take(n).map(|x| f(x).0));
        v.extend(reference.iter().take(n).map(|x| f(x).1));
        let a = Array2::from_shape_vec((2, n), v)
            .map_err(|e| config_error(py, format!("internal shape error: {e}")))?;
        Ok(a.into_pyarray(py).into_any())
    };
    Ok([
        Array1::from(t).into_pyarray(py).into_any(),
        pick(|x| (x.q.x, x.q.y))?,
        pick(|x| (x.qd.x, x.qd.y))?,
    ])
}

/// Runs many closed-loop simulations on every core, with the GIL released.
///
/// `jobs` holds one dict per run with `simulate`'s keyword arguments. Returns, in input
/// order, each run's result dict, or for a run that failed the exception `simulate`
/// would raise (not raised: a `DivergenceError`/`JointLimitError` carrying its partial
/// results, or a `ConfigError`). Inputs that cannot be converted raise `ConfigError`
/// naming the job before anything runs. Each run is bit-identical to `simulate`. The
/// `t`, `q_ref` and `qd_ref` arrays of complete runs that share reference arrays and
/// `dt` are one read-only set of arrays.
#[pyfunction]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    jobs: Vec<Bound<'py, PyDict>>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let mut references = References::default();
    let inputs = jobs
        .iter()
        .enumerate()
        .map(|(i, job)| job_inputs(py, i, job, &mut references))
        .collect::<PyResult<Vec<_>>>()?;
    // Full-length t, q_ref, qd_ref per (reference, dt), made once.
    let mut shared: Vec<((usize, u64), InputSeries<'py>)> = Vec::new();
    let mut out = Vec::with_capacity(inputs.len());
    for chunk in inputs.chunks(CHUNK) {
        py.check_signals()?;
        let kept = py.detach(|| {
            let jobs: Vec<Job<'_>> = chunk.iter().map(RunInputs::job).collect();
            exo_core::sim::simulate_batch_map(&jobs, keep)
        });
        for (inp, k) in chunk.iter().zip(kept) {
            let dt = inp.scenario.dt;
            let steps = inp.reference.len().saturating_sub(1);
            let inputs_of_run = if k.len == steps {
                let key = (inp.reference.as_ptr() as usize, dt.to_bits());
                match shared.iter().find(|(kk, _)| *kk == key) {
                    Some((_, arrays)) => arrays.clone(),
                    None => {
                        let arrays = input_series(py, &inp.reference, dt, steps)?;
                        shared.push((key, arrays.clone()));
                        arrays
                    }
                }
            } else {
                input_series(py, &inp.reference, dt, k.len)?
            };
            let d = PyDict::new(py);
            let [t, q_ref, qd_ref] = inputs_of_run;
            d.set_item("t", t)?;
            d.set_item("q_ref", q_ref)?;
            d.set_item("qd_ref", qd_ref)?;
            for (key, v) in KEPT.iter().zip(k.series) {
                let a = Array2::from_shape_vec((2, k.len), v)
                    .map_err(|e| config_error(py, format!("internal shape error: {e}")))?;
                d.set_item(*key, a.into_pyarray(py))?;
            }
            out.push(match k.result {
                Ok(()) => d.into_any(),
                Err(
                    e @ (exo_core::Error::Diverged { .. } | exo_core::Error::JointLimit { .. }),
                ) => stop_error(py, &e, Some(d))
                    .into_value(py)
                    .into_bound(py)
                    .into_any(),
                Err(e) => PyErr::from(PyExoError(e))
                    .into_value(py)
                    .into_bound(py)
                    .into_any(),
            });
        }
    }
    Ok(out)
}

/// Per-step latency of the controller of `job` (a dict of `simulate`'s keyword
/// arguments) in its closed loop, measured in Rust: the wall time of each
/// `Controller::step` in ns, minus the clock's own cost (the median empty lap, measured
/// first), for `repeats` runs one after another (`repeats × N` values). The plant and the
/// recording are not timed. The GIL is released while it measures.
///
/// Raises what `simulate` raises if a run fails.
#[pyfunction]
#[pyo3(signature = (job, repeats = 1))]
pub fn step_latencies<'py>(
    py: Python<'py>,
    job: Bound<'py, PyDict>,
    repeats: usize,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let inputs = job_inputs(py, 0, &job, &mut References::default())?;
    let steps = inputs.reference.len().saturating_sub(1);
    let measured = py.detach(move || {
        let overhead = exo_core::timing::timer_overhead_ns();
        let mut all = Vec::with_capacity(steps * repeats);
        let mut laps = vec![0u64; steps];
        for _ in 0..repeats {
            let n = exo_core::timing::step_latencies(
                &inputs.scenario,
                &inputs.safety,
                &inputs.reference,
                &mut laps,
            )?;
            all.extend(
                laps.iter()
                    .take(n)
                    .map(|&lap| lap.saturating_sub(overhead) as f64),
            );
        }
        Ok::<_, exo_core::Error>(all)
    });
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
