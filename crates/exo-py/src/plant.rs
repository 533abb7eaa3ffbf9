//! A Python object as a core [`Plant`]: the runner drives it like the built-in plants.
//!
//! The object needs `reset(x0)` and `step(tau) -> x`: `x0` and `x` are
//! `(q1, q2, q̇1, q̇2)` (a NumPy array is passed; any sequence of 4 reals may come back),
//! `tau` the torque held at the joints over the step (control plus disturbance), N·m.
//! A Python exception in either ends the run at that step: it is kept here and raised by
//! the binding as the cause of a `PlantError` carrying the partial results.

use exo_core::prelude::*;
use nalgebra::Vector2;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{Real, reals};
use crate::errors::config_error;

/// A Python plant, stepped with the GIL held.
pub struct PyPlant<'py> {
    obj: Bound<'py, PyAny>,
    /// `obj.step`, looked up once.
    step: Bound<'py, PyAny>,
    dt: f64,
    /// The exception that stopped the run, if one did.
    pub error: Option<PyErr>,
}

impl<'py> PyPlant<'py> {
    /// Wraps `obj` for runs at period `dt`.
    ///
    /// # Errors
    /// `ConfigError` unless `obj` has callable `reset` and `step`.
    pub fn new(obj: Bound<'py, PyAny>, dt: f64) -> PyResult<Self> {
        let py = obj.py();
        for method in ["reset", "step"] {
            let ok = obj
                .getattr(method)
                .map(|m| m.is_callable())
                .unwrap_or(false);
            if !ok {
                let ty = obj.get_type().name()?;
                return Err(config_error(
                    py,
                    format!(
                        "plant: a {ty} is not a plant: it needs methods reset(x0) and step(tau) -> x"
                    ),
                ));
            }
        }
        let step = obj.getattr("step")?;
        Ok(Self {
            obj,
            step,
            dt,
            error: None,
        })
    }

    fn fail(&mut self, err: PyErr, step: usize) -> exo_core::Error {
        self.error = Some(err);
        exo_core::Error::PlantFailed {
            step,
            t: step as f64 * self.dt,
        }
    }

    fn state(&self, x: &Bound<'py, PyAny>) -> PyResult<State> {
        let py = x.py();
        // The usual cases without a Python-level iteration or a failed conversion (each
        // costs microseconds, and an OpenSim step is only tens of them): a tuple of four
        // floats, or a float64 array.
        if let Ok(t) = x.cast::<PyTuple>() {
            if let (4, Ok(q1), Ok(q2), Ok(v1), Ok(v2)) = (
                t.len(),
                t.get_item(0).and_then(|v| v.extract::<Real>()),
                t.get_item(1).and_then(|v| v.extract::<Real>()),
                t.get_item(2).and_then(|v| v.extract::<Real>()),
                t.get_item(3).and_then(|v| v.extract::<Real>()),
            ) {
                return Ok(State::from_array([q1.0, q2.0, v1.0, v2.0]));
            }
        } else if let Ok(a) = x.cast::<PyArray1<f64>>() {
            if let Ok(&[q1, q2, v1, v2]) = a.readonly().as_slice() {
                return Ok(State::from_array([q1, q2, v1, v2]));
            }
        }
        reals::<4>(py, "the state returned by plant.step", x).map(State::from_array)
    }
}

impl Plant for PyPlant<'_> {
    fn dt(&self) -> f64 {
        self.dt
    }

    fn reset(&mut self, x0: &State) -> Result<(), exo_core::Error> {
        let py = self.obj.py();
        let x0 = PyArray1::from_slice(py, &x0.to_array());
        match self.obj.call_method1("reset", (x0,)) {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(e, 0)),
        }
    }

    fn step(&mut self, tau: &Vector2<f64>, k: usize) -> Result<State, exo_core::Error> {
        let py = self.obj.py();
        let tau = PyArray1::from_slice(py, &[tau.x, tau.y]);
        let next = self.step.call1((tau,)).and_then(|x| self.state(&x));
        next.map_err(|e| self.fail(e, k))
    }
}
