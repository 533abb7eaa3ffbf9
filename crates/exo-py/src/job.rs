//! `Reference` and `Job`: one run's inputs, converted and validated once by the core.
//!
//! A `Job` is built from a scenario's resolved inputs (Python's `exoctl.simulation`
//! builds them) and can be run any number of times, alone (`simulate`), in a batch
//! (`simulate_batch`) or timed (`step_latencies`). Its reference is a `Reference` object
//! that many jobs share: converted once, returned once (the `t`, `q_ref` and `qd_ref`
//! arrays of every complete run on it are the same read-only arrays).

use std::sync::{Arc, OnceLock};

use exo_core::prelude::*;
use exo_core::sim::initial_state;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{Count, Real, reals, to_u32};
use crate::errors::{PyExoError, config_error};
use crate::leg::PyLeg;
use crate::params::{config_from_dict, config_to_dict};
use crate::realism::realism_from;

/// A read-only view of `a`.
fn frozen<'py, T>(a: Bound<'py, T>) -> PyResult<Bound<'py, T>> {
    a.as_any().call_method1("setflags", (false,))?;
    Ok(a)
}

/// Reference samples `x_d(k)` at `t_k = k dt`, `k = 0..=N`, shared by the jobs built on it.
#[pyclass(name = "Reference", module = "exoctl._core", frozen)]
pub struct PyReference {
    states: Arc<[State]>,
    dt: f64,
    q: Py<PyArray2<f64>>,
    qd: Py<PyArray2<f64>>,
    /// `t`, `q_ref`, `qd_ref` of a complete run, `(N,)` and `(2, N)`: made at most once.
    outputs: OnceLock<[Py<PyAny>; 3]>,
}

impl PyReference {
    /// The samples.
    pub fn states(&self) -> &Arc<[State]> {
        &self.states
    }

    /// `t`, `q_ref` and `qd_ref` of the first `n` steps of a run on this reference, as
    /// the runner records them (`t = k dt`); the shared arrays when `n` is every step.
    pub fn series<'py>(&self, py: Python<'py>, n: usize) -> PyResult<[Bound<'py, PyAny>; 3]> {
        let make = |n: usize| -> PyResult<[Py<PyAny>; 3]> {
            let t: Vec<f64> = (0..n).map(|k| k as f64 * self.dt).collect();
            let pick = |f: fn(&State) -> (f64, f64)| -> PyResult<Py<PyAny>> {
                let first = self.states.iter().take(n).map(|x| f(x).0);
                let second = self.states.iter().take(n).map(|x| f(x).1);
                let a = Array2::from_shape_vec((2, n), first.chain(second).collect())
                    .map_err(|e| config_error(py, format!("internal shape error: {e}")))?;
                Ok(frozen(a.into_pyarray(py))?.into_any().unbind())
            };
            Ok([
                frozen(Array1::from(t).into_pyarray(py))?
                    .into_any()
                    .unbind(),
                pick(|x| (x.q.x, x.q.y))?,
                pick(|x| (x.qd.x, x.qd.y))?,
            ])
        };
        let steps = self.states.len() - 1;
        let arrays = if n == steps {
            match self.outputs.get() {
                Some(a) => a.each_ref().map(|a| a.clone_ref(py)),
                None => {
                    let a = make(n)?;
                    let copy = a.each_ref().map(|a| a.clone_ref(py));
                    // A concurrent caller may have set it first: same values either way.
                    let _ = self.outputs.set(a);
                    copy
                }
            }
        } else {
            make(n)?
        };
        Ok(arrays.map(|a| a.into_bound(py)))
    }
}

#[pymethods]
impl PyReference {
    /// Samples from angles `q` and velocities `qd` (rad, rad/s), both of shape
    /// `(2, N + 1)`, at period `dt` (s). The arrays are copied.
    #[new]
    fn new(
        py: Python<'_>,
        q: PyReadonlyArray2<'_, f64>,
        qd: PyReadonlyArray2<'_, f64>,
        dt: Real,
    ) -> PyResult<Self> {
        let (qa, qda) = (q.as_array(), qd.as_array());
        if qa.nrows() != 2 || qa.shape() != qda.shape() || qa.ncols() < 2 {
            return Err(config_error(
                py,
                format!(
                    "reference q and qd must both have shape (2, N+1) with N >= 1; got {:?} and {:?}",
                    qa.shape(),
                    qda.shape()
                ),
            ));
        }
        if qa.ncols() > MAX_STEPS + 1 {
            return Err(config_error(
                py,
                format!(
                    "reference has {} samples; at most {} (MAX_STEPS + 1) are allowed",
                    qa.ncols(),
                    MAX_STEPS + 1
                ),
            ));
        }
        let dt = dt.0;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PyExoError(exo_core::Error::InvalidParam {
                name: "dt",
                value: dt,
                expected: "a finite number > 0",
            })
            .into());
        }
        let (q0, q1, v0, v1) = (qa.row(0), qa.row(1), qda.row(0), qda.row(1));
        let states: Arc<[State]> = q0
            .iter()
            .zip(q1.iter())
            .zip(v0.iter().zip(v1.iter()))
            .map(|((a, b), (c, d))| State::from_array([*a, *b, *c, *d]))
            .collect();
        Ok(Self {
            states,
            dt,
            q: frozen(qa.to_owned().into_pyarray(py))?.unbind(),
            qd: frozen(qda.to_owned().into_pyarray(py))?.unbind(),
            outputs: OnceLock::new(),
        })
    }

    /// Reference angles, shape `(2, N + 1)`, rad (read-only).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.q.bind(py).clone()
    }

    /// Reference velocities, shape `(2, N + 1)`, rad/s (read-only).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.qd.bind(py).clone()
    }

    /// Sampling period, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// Control steps N (one fewer than the samples).
    #[getter]
    fn steps(&self) -> usize {
        self.states.len() - 1
    }

    fn __repr__(&self) -> String {
        format!("Reference(steps={}, dt={})", self.states.len() - 1, self.dt)
    }
}

/// One run's inputs, validated by the core when built and immutable afterwards.
/// `obj` as a job: `ConfigError` naming `what` and the type otherwise (pyo3's own
/// conversion raises a `TypeError`, which the bad-input rules do not allow).
///
/// # Errors
/// `ConfigError` if `obj` is not a `Job`.
pub fn job_of<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyJob>> {
    match obj.cast::<PyJob>() {
        Ok(job) => Ok(job.clone()),
        Err(_) => Err(config_error(
            obj.py(),
            format!(
                "{what} must be an exoctl._core.Job, got a {}",
                obj.get_type().name()?
            ),
        )),
    }
}

/// The jobs of a sequence (a list or tuple, not a string), each checked by [`job_of`].
///
/// # Errors
/// `ConfigError` naming `jobs` or the index of the first item that is not a `Job`.
pub fn jobs_of<'py>(jobs: &Bound<'py, PyAny>) -> PyResult<Vec<Bound<'py, PyJob>>> {
    let py = jobs.py();
    let seq = jobs
        .cast::<pyo3::types::PySequence>()
        .ok()
        .filter(|_| !jobs.is_instance_of::<pyo3::types::PyString>());
    let Some(seq) = seq else {
        return Err(config_error(
            py,
            format!(
                "jobs must be a sequence of exoctl._core.Job, got a {}",
                jobs.get_type().name()?
            ),
        ));
    };
    let n = seq.len()?;
    (0..n)
        .map(|i| job_of(&seq.get_item(i)?, &format!("jobs[{i}]")))
        .collect()
}

#[pyclass(name = "Job", module = "exoctl._core", frozen)]
pub struct PyJob {
    job: Job,
    reference: Py<PyReference>,
}

impl PyJob {
    /// The core job.
    pub fn job(&self) -> &Job {
        &self.job
    }

    /// Its reference object.
    pub fn reference<'py>(&self, py: Python<'py>) -> &Bound<'py, PyReference> {
        self.reference.bind(py)
    }
}

/// The disturbance `kind`; `table` takes its samples, shape `(2, N)` (hip, knee).
fn disturbance_from(
    py: Python<'_>,
    kind: &str,
    amplitude: f64,
    frequency: f64,
    samples: Option<&PyReadonlyArray2<'_, f64>>,
) -> PyResult<Disturbance> {
    match (kind, samples) {
        ("table", Some(a)) => {
            let a = a.as_array();
            if a.nrows() != 2 {
                return Err(config_error(
                    py,
                    format!(
                        "disturbance_samples must have shape (2, N), got {:?}",
                        a.shape()
                    ),
                ));
            }
            let values: Arc<[nalgebra::Vector2<f64>]> = a
                .row(0)
                .iter()
                .zip(a.row(1).iter())
                .map(|(h, k)| nalgebra::Vector2::new(*h, *k))
                .collect();
            Disturbance::table(values).map_err(|e| PyExoError(e).into())
        }
        (_, Some(_)) => Err(config_error(
            py,
            format!("disturbance_samples are for disturbance 'table', not {kind:?}"),
        )),
        _ => Disturbance::from_name(kind, amplitude, frequency).map_err(|e| PyExoError(e).into()),
    }
}

/// `Some([f64; 2])` from an optional pair of reals.
fn pair(py: Python<'_>, name: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<[f64; 2]>> {
    match v {
        Some(v) if !v.is_none() => reals::<2>(py, name, v).map(Some),
        _ => Ok(None),
    }
}

/// The safety limits from their optional parts (shared with `check_limits`).
pub fn safety_from(
    py: Python<'_>,
    max_torque: Option<&Bound<'_, PyAny>>,
    max_rate: Option<&Bound<'_, PyAny>>,
    joint_min: Option<&Bound<'_, PyAny>>,
    joint_max: Option<&Bound<'_, PyAny>>,
) -> PyResult<Safety> {
    Safety::from_parts(
        pair(py, "max_torque", max_torque)?,
        pair(py, "max_rate", max_rate)?,
        pair(py, "joint_min", joint_min)?,
        pair(py, "joint_max", joint_max)?,
    )
    .map_err(|e| PyExoError(e).into())
}

#[pymethods]
impl PyJob {
    /// Builds and validates a job; see the stub for the arguments.
    #[new]
    #[pyo3(signature = (*, reference, leg, controller, params = None, true_leg = None, plant = Some("continuous"), substeps = Count(2), initial_error = None, disturbance = "none", amplitude = Real(0.0), frequency = Real(0.0), max_torque = None, max_rate = None, joint_min = None, joint_max = None, disturbance_samples = None, sensing = None, actuation = None, joints = None), text_signature = "(*, reference, leg, controller, params=None, true_leg=None, plant='continuous', substeps=2, initial_error=None, disturbance='none', amplitude=0.0, frequency=0.0, max_torque=None, max_rate=None, joint_min=None, joint_max=None, disturbance_samples=None, sensing=None, actuation=None, joints=None)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        reference: Bound<'_, PyReference>,
        leg: PyLeg,
        controller: &str,
        params: Option<Bound<'_, PyDict>>,
        true_leg: Option<PyLeg>,
        plant: Option<&str>,
        substeps: Count,
        initial_error: Option<Bound<'_, PyAny>>,
        disturbance: &str,
        amplitude: Real,
        frequency: Real,
        max_torque: Option<Bound<'_, PyAny>>,
        max_rate: Option<Bound<'_, PyAny>>,
        joint_min: Option<Bound<'_, PyAny>>,
        joint_max: Option<Bound<'_, PyAny>>,
        disturbance_samples: Option<PyReadonlyArray2<'_, f64>>,
        sensing: Option<Bound<'_, PyDict>>,
        actuation: Option<Bound<'_, PyDict>>,
        joints: Option<Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let r = reference.get();
        let dt = r.dt;
        let config = config_from_dict(py, controller, params.as_ref())?;
        // The same check `Job::new` makes, first, so the message says which controller.
        config
            .validate(dt)
            .map_err(|e| config_error(py, format!("controller `{}`: {}", config.name(), e)))?;
        let e0 = match initial_error {
            Some(v) if !v.is_none() => reals::<4>(py, "initial_error", &v)?,
            _ => [0.0; 4],
        };
        let plant = plant
            .map(|name| {
                let n = to_u32(substeps.0, |n| PlantKind::from_name(name, n).map(|_| ()))?;
                PlantKind::from_name(name, n).map_err(|e| PyErr::from(PyExoError(e)))
            })
            .transpose()?;
        let scenario = Scenario {
            nominal: leg.0,
            true_leg: true_leg.unwrap_or(leg).0,
            controller: config,
            plant,
            disturbance: disturbance_from(
                py,
                disturbance,
                amplitude.0,
                frequency.0,
                disturbance_samples.as_ref(),
            )?,
            // A Reference has at least 2 samples (checked when it was built).
            x0: initial_state(
                r.states.first().unwrap_or(&State::default()),
                &State::from_array(e0),
            ),
            dt,
        };
        let safety = safety_from(
            py,
            max_torque.as_ref(),
            max_rate.as_ref(),
            joint_min.as_ref(),
            joint_max.as_ref(),
        )?;
        let realism = realism_from(py, sensing.as_ref(), actuation.as_ref(), joints.as_ref())?;
        let job = Job::new(scenario, safety, Arc::clone(&r.states))
            .and_then(|j| j.with_realism(realism))
            .map_err(PyExoError)?;
        Ok(Self {
            job,
            reference: reference.unbind(),
        })
    }

    /// The reference this job runs on.
    #[getter(reference)]
    fn reference_getter(&self, py: Python<'_>) -> Py<PyReference> {
        self.reference.clone_ref(py)
    }

    /// Controller name.
    #[getter]
    fn controller(&self) -> &'static str {
        self.job.scenario().controller.name()
    }

    /// Every controller parameter in effect (defaults with the overrides applied).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_to_dict(py, &self.job.scenario().controller)
    }

    /// The built-in plant's name, or None when a plant object must be given to run.
    #[getter]
    fn plant(&self) -> Option<&'static str> {
        self.job.scenario().plant.map(|k| k.name())
    }

    /// Control steps N.
    #[getter]
    fn steps(&self) -> usize {
        self.job.steps()
    }

    /// Sampling period, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.job.scenario().dt
    }

    /// Initial state `x(0) = x_d(0) − e0`, `(q1, q2, q̇1, q̇2)`.
    #[getter]
    fn x0(&self) -> [f64; 4] {
        self.job.scenario().x0.to_array()
    }

    /// The controller's nominal leg.
    #[getter]
    fn leg(&self) -> PyLeg {
        PyLeg(self.job.scenario().nominal)
    }

    /// The built-in plant's leg.
    #[getter]
    fn true_leg(&self) -> PyLeg {
        PyLeg(self.job.scenario().true_leg)
    }

    fn __repr__(&self) -> String {
        let sc = self.job.scenario();
        format!(
            "Job(controller={:?}, plant={:?}, steps={}, dt={})",
            sc.controller.name(),
            sc.plant.map(|k| k.name()),
            self.job.steps(),
            sc.dt
        )
    }
}
