//! `Controller`: one control update per call, for loops that live outside exoctl
//! (OpenSim co-simulation, hardware, other simulators).

use exo_core::prelude::*;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::PyExoError;
use crate::leg::PyLeg;
use crate::params::{config_from_dict, config_to_dict};

type Pair = (f64, f64);

/// A discrete sliding-mode controller stepped from Python.
#[pyclass(name = "Controller", module = "exoctl._core")]
pub struct PyController {
    name: String,
    dt: f64,
    leg: PyLeg,
    config: ControllerConfig,
    inner: AnyController,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (name, params = None, leg = None, dt = 0.001))]
    fn new(
        py: Python<'_>,
        name: &str,
        params: Option<Bound<'_, PyDict>>,
        leg: Option<PyLeg>,
        dt: f64,
    ) -> PyResult<Self> {
        let leg = leg.unwrap_or(PyLeg(LegParams::paper_subject()));
        let cfg = config_from_dict(py, name, params.as_ref())?;
        let inner = cfg.build(leg.0, dt).map_err(PyExoError)?;
        Ok(Self {
            name: cfg.name().to_owned(),
            dt,
            leg,
            config: cfg,
            inner,
        })
    }

    /// One control update from the measured state `x = [q1, q2, q̇1, q̇2]`, the reference
    /// now and one step ahead; returns `((τ_hip, τ_knee), (s_hip, s_knee))`.
    ///
    /// Never raises for finite input; non-finite input gives non-finite output.
    fn step(&mut self, x: [f64; 4], x_ref: [f64; 4], x_ref_next: [f64; 4]) -> (Pair, Pair) {
        let out = self.inner.step(
            &State::from_array(x),
            &State::from_array(x_ref),
            &State::from_array(x_ref_next),
        );
        ((out.tau.x, out.tau.y), (out.s.x, out.s.y))
    }

    /// Forgets the fractional memory and any prediction.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Controller name: `csmc`, `ftsmc` or `afoftsmc`.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Sampling period, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The nominal leg the controller's model uses.
    #[getter]
    fn leg(&self) -> PyLeg {
        self.leg
    }

    /// Every parameter in effect (the defaults with the overrides given applied).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_to_dict(py, &self.config)
    }

    fn __repr__(&self) -> String {
        format!("Controller(name={:?}, dt={})", self.name, self.dt)
    }
}
