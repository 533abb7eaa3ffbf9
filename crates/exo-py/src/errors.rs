//! The Python exception tree and the mapping of `exo_core::Error` onto it.
//!
//! `ExoError` is the root. `ConfigError` also derives from `ValueError`, so code that
//! catches `ValueError` for bad arguments keeps working; pyo3's `create_exception!`
//! takes a single base, so that class is built with `type()` when the module loads.

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

pyo3::create_exception!(
    exoctl._core,
    ExoError,
    PyException,
    "Base class of every error exoctl raises."
);
pyo3::create_exception!(
    exoctl._core,
    DivergenceError,
    ExoError,
    "A run produced a non-finite state or torque. Attributes: step, t, partial."
);

pyo3::create_exception!(
    exoctl._core,
    JointLimitError,
    ExoError,
    "A joint left its allowed range and the run stopped safely. Attributes: step, t, joint, q, partial."
);

pyo3::create_exception!(
    exoctl._core,
    PlantError,
    ExoError,
    "A plant object raised during a run: the run stopped at that step. Attributes: step, t, partial; the plant's exception is the __cause__."
);

static CONFIG_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static NON_FINITE_INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// An exception class `name(ExoError, ValueError)` in `exoctl._core`, created once per
/// interpreter in `cell`.
fn value_error_type<'py>(
    py: Python<'py>,
    cell: &'static PyOnceLock<Py<PyType>>,
    name: &str,
    doc: &str,
) -> PyResult<&'py Bound<'py, PyType>> {
    cell.get_or_try_init(py, || {
        let namespace = PyDict::new(py);
        namespace.set_item("__module__", "exoctl._core")?;
        namespace.set_item("__doc__", doc)?;
        let bases = PyTuple::new(
            py,
            [
                py.get_type::<ExoError>().into_any(),
                py.get_type::<PyValueError>().into_any(),
            ],
        )?;
        let ty = py
            .get_type::<PyType>()
            .call1((name, bases, namespace))?
            .cast_into::<PyType>()?;
        Ok::<_, PyErr>(ty.unbind())
    })
    .map(|t| t.bind(py))
}

/// The `ConfigError(ExoError, ValueError)` class.
pub fn config_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    value_error_type(
        py,
        &CONFIG_ERROR,
        "ConfigError",
        "An invalid parameter, argument or input file: the message names it, its value and the allowed range.",
    )
}

/// The `NonFiniteInputError(ExoError, ValueError)` class: its own class, not a
/// `ConfigError`, so that a control loop can catch a bad sensor sample (and carry on)
/// apart from a configuration mistake (which should stop it).
pub fn non_finite_input_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    value_error_type(
        py,
        &NON_FINITE_INPUT_ERROR,
        "NonFiniteInputError",
        "Controller.step refused a sample with a NaN or infinite component (or, for AFOFTSMC, one whose tracking error overflows); the controller is unchanged. Attributes: input ('x', 'x_ref', 'x_ref_next'; 'x_ref - x' or 'x_ref_next - f(x)' for an overflow), component (0..3 of [q_hip, q_knee, qd_hip, qd_knee], 0..1 for an overflow), value.",
    )
}

/// A `ConfigError` with `msg`.
pub fn config_error(py: Python<'_>, msg: impl Into<String>) -> PyErr {
    match config_error_type(py) {
        Ok(ty) => PyErr::from_type(ty.clone(), msg.into()),
        Err(e) => e,
    }
}

/// Newtype so that `exo_core::Error` can convert into `PyErr` (orphan rule).
#[derive(Debug)]
pub struct PyExoError(pub exo_core::Error);

impl From<exo_core::Error> for PyExoError {
    fn from(e: exo_core::Error) -> Self {
        Self(e)
    }
}

impl From<PyExoError> for PyErr {
    fn from(e: PyExoError) -> Self {
        // Runs that end early carry partial results where the caller has them (see
        // `stop_error`); here there are none, and every other error is a bad input.
        Python::attach(|py| stop_error(py, &e.0, None))
    }
}

/// The error for a run that ended early (`Diverged` or `JointLimit`), with its partial
/// results; any other error maps as usual.
pub fn stop_error(
    py: Python<'_>,
    e: &exo_core::Error,
    partial: Option<Bound<'_, PyDict>>,
) -> PyErr {
    match *e {
        exo_core::Error::Diverged { step, t } => {
            divergence_error(py, &e.to_string(), step, t, partial)
        }
        exo_core::Error::JointLimit { step, t, joint, q } => {
            let err = JointLimitError::new_err(e.to_string());
            let value = err.value(py);
            let set = || -> PyResult<()> {
                value.setattr("step", step)?;
                value.setattr("t", t)?;
                value.setattr("joint", joint)?;
                value.setattr("q", q)?;
                match partial {
                    Some(p) => value.setattr("partial", p),
                    None => value.setattr("partial", py.None()),
                }
            };
            match set() {
                Ok(()) => err,
                Err(e) => e,
            }
        }
        exo_core::Error::NonFiniteInput {
            input,
            component,
            value,
        } => {
            let err = match non_finite_input_error_type(py) {
                Ok(ty) => PyErr::from_type(ty.clone(), e.to_string()),
                Err(e) => return e,
            };
            let set = || -> PyResult<()> {
                let v = err.value(py);
                v.setattr("input", input)?;
                v.setattr("component", component)?;
                v.setattr("value", value)
            };
            match set() {
                Ok(()) => err,
                Err(e) => e,
            }
        }
        _ => config_error(py, e.to_string()),
    }
}

/// A `DivergenceError` carrying the step, time and the partial results.
fn divergence_error(
    py: Python<'_>,
    msg: &str,
    step: usize,
    t: f64,
    partial: Option<Bound<'_, PyDict>>,
) -> PyErr {
    let err = DivergenceError::new_err(msg.to_owned());
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("step", step)?;
        value.setattr("t", t)?;
        match partial {
            Some(p) => value.setattr("partial", p)?,
            None => value.setattr("partial", py.None())?,
        }
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A `PlantError` for a plant's exception `cause` at `step`, with the partial results.
pub fn plant_error(
    py: Python<'_>,
    step: usize,
    t: f64,
    cause: PyErr,
    partial: Bound<'_, PyDict>,
) -> PyErr {
    let err = PlantError::new_err(format!(
        "the plant raised at step {step} (t = {t} s): {}: {}",
        cause
            .get_type(py)
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".to_owned()),
        cause.value(py)
    ));
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("step", step)?;
        value.setattr("t", t)?;
        value.setattr("partial", partial)?;
        Ok(())
    };
    match set() {
        Ok(()) => {
            err.set_cause(py, Some(cause));
            err
        }
        Err(e) => e,
    }
}
