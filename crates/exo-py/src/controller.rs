//! `Controller`: one control update per call, for loops that live outside exoctl
//! (OpenSim co-simulation, hardware, other simulators).

use exo_core::control::{ControllerState, Snapshot};
use exo_core::prelude::*;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use crate::convert::{Real, describe, reals};
use crate::errors::{PyExoError, config_error};
use crate::leg::PyLeg;
use crate::params::{config_from_dict, config_to_dict};

type Pair = (f64, f64);

/// `__getstate__`'s value: `(format version, counters, values as little-endian f64 bytes)`.
type PyState<'py> = (u32, Vec<u64>, Bound<'py, PyBytes>);

/// A discrete sliding-mode controller stepped from Python.
#[pyclass(name = "Controller", module = "exoctl._core")]
#[derive(Clone)]
pub struct PyController {
    name: String,
    dt: f64,
    leg: PyLeg,
    config: ControllerConfig,
    inner: AnyController,
}

/// `state` as `__getstate__` wrote it, or a `ConfigError` saying what is wrong.
fn state_from_py(py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<ControllerState> {
    let bad = |what: &str| {
        config_error(
            py,
            format!(
                "invalid Controller state: {what}; expected the tuple (version, counters, values bytes) that __getstate__ returns"
            ),
        )
    };
    let (version, counters, values): (u32, Vec<u64>, Vec<u8>) = state
        .cast::<PyTuple>()
        .map_err(|_| bad("not a tuple"))
        .and_then(|t| {
            if t.len() == 3 {
                Ok(t)
            } else {
                Err(bad(&format!("a tuple of {} items", t.len())))
            }
        })?
        .extract()
        .map_err(|_| bad("wrong item types"))?;
    if values.len() % 8 != 0 {
        return Err(bad(&format!(
            "{} value bytes, not a whole number of f64",
            values.len()
        )));
    }
    let values = values
        .chunks_exact(8)
        .map(|b| {
            let mut word = [0u8; 8];
            word.copy_from_slice(b);
            f64::from_le_bytes(word)
        })
        .collect();
    Ok(ControllerState {
        version,
        counters,
        values,
    })
}

/// A `LegParams`, or anything whose `build()` gives one (`exoctl.LegSpec`): the leg and
/// the recipe for it are both accepted where a leg is expected.
fn leg_of(py: Python<'_>, leg: &Bound<'_, PyAny>) -> PyResult<PyLeg> {
    if let Ok(l) = leg.extract::<PyLeg>() {
        return Ok(l);
    }
    let built = leg
        .getattr("build")
        .and_then(|build| build.call0())
        .map_err(|e| {
            if e.is_instance_of::<crate::errors::ExoError>(py) {
                e
            } else {
                crate::errors::config_error(
                    py,
                    format!(
                        "leg must be an exoctl.LegParams or an exoctl.LegSpec, got {}",
                        crate::convert::describe(&leg.as_borrowed())
                    ),
                )
            }
        })?;
    built
        .extract::<PyLeg>()
        .map_err(|_| crate::errors::config_error(py, "leg.build() must return an exoctl.LegParams"))
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (name, params = None, leg = None, dt = Real(0.001)), text_signature = "(name, params=None, leg=None, dt=0.001)")]
    fn new(
        py: Python<'_>,
        name: &Bound<'_, PyAny>,
        params: Option<Bound<'_, PyAny>>,
        leg: Option<Bound<'_, PyAny>>,
        dt: Real,
    ) -> PyResult<Self> {
        let dt = dt.0;
        // Wrong types are configuration mistakes too, not TypeErrors from the binding.
        let name: String = name.extract().map_err(|_| {
            config_error(
                py,
                format!(
                    "a controller's name must be a str, got {}",
                    describe(&name.as_borrowed())
                ),
            )
        })?;
        let params = match params {
            Some(p) if !p.is_none() => Some(p.cast_into::<PyDict>().map_err(|e| {
                config_error(
                    py,
                    format!(
                        "params must be a dict of parameter values, got {}",
                        describe(&e.into_inner().as_borrowed())
                    ),
                )
            })?),
            _ => None,
        };
        let name = name.as_str();
        let leg = match leg {
            None => PyLeg(LegParams::paper_subject()),
            Some(leg) => leg_of(py, &leg)?,
        };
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
    /// A sample with a component that is NaN, infinite or beyond ±1e6 (the core's
    /// `MAX_SAMPLE`) raises `NonFiniteInputError` and leaves
    /// the controller exactly as it was: the next call gives what it would have given
    /// had the bad sample never been passed. Each argument is 4 real numbers (a sequence
    /// or a float64 array); anything else (bools, complex, strings, another length) is a
    /// `ConfigError`.
    fn step(
        &mut self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        x_ref: &Bound<'_, PyAny>,
        x_ref_next: &Bound<'_, PyAny>,
    ) -> PyResult<(Pair, Pair)> {
        let x = reals::<4>(py, "x", x)?;
        let x_ref = reals::<4>(py, "x_ref", x_ref)?;
        let x_ref_next = reals::<4>(py, "x_ref_next", x_ref_next)?;
        let out = self
            .inner
            .try_step(
                &State::from_array(x),
                &State::from_array(x_ref),
                &State::from_array(x_ref_next),
            )
            .map_err(PyExoError)?;
        Ok(((out.tau.x, out.tau.y), (out.s.x, out.s.y)))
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

    /// An independent controller with the same parameters and internal state.
    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// The internal state (fractional memory, prediction): `(version, counters, values)`,
    /// with the values as little-endian f64 bytes, exact to the bit.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyState<'py> {
        let s = self.inner.snapshot();
        let bytes: Vec<u8> = s.values.iter().flat_map(|v| v.to_le_bytes()).collect();
        (s.version, s.counters, PyBytes::new(py, &bytes))
    }

    /// Restores a state from `__getstate__` of a controller with the same parameters.
    /// A state that does not fit raises `ConfigError` and resets the controller.
    fn __setstate__(&mut self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        // One rule for every state that does not fit, malformed or mismatched: the
        // controller is reset, never left holding what it had before the failed call.
        let state = state_from_py(py, state).inspect_err(|_| self.inner.reset())?;
        Ok(self.inner.restore(&state).map_err(PyExoError)?)
    }

    /// Pickle support: rebuilt from name, parameters, leg and dt, then the state restored.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyType>,
        (String, Bound<'py, PyDict>, PyLeg, f64),
        PyState<'py>,
    )> {
        let py = slf.py();
        let this = slf.borrow();
        Ok((
            slf.get_type(),
            (
                this.name.clone(),
                config_to_dict(py, &this.config)?,
                this.leg,
                this.dt,
            ),
            this.__getstate__(py),
        ))
    }

    fn __repr__(&self) -> String {
        format!("Controller(name={:?}, dt={})", self.name, self.dt)
    }
}
