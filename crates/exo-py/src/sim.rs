//! `simulate` and `controller_defaults`.

use exo_core::prelude::*;
use numpy::ndarray::{Array1, Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
    let reference = reference_states(py, q_ref.as_array(), qd_ref.as_array())?;
    let scenario = Scenario {
        nominal: leg.0,
        true_leg: true_leg.0,
        controller: config_from_dict(py, controller, params.as_ref())?,
        plant: plant_kind(py, plant, substeps)?,
        disturbance: self::disturbance(py, disturbance, amplitude, frequency)?,
        x0: State::from_array(x0),
        dt,
    };
    let steps = reference.len().saturating_sub(1);
    let (trace, outcome) = py.detach(move || {
        let mut trace = Trace::new(steps);
        let outcome = exo_core::sim::simulate_with(&scenario, &safety, &reference, &mut trace);
        (trace, outcome)
    });
    match outcome {
        Ok(()) => trace_to_dict(py, trace),
        Err(e @ (exo_core::Error::Diverged { .. } | exo_core::Error::JointLimit { .. })) => {
            let partial = trace_to_dict(py, trace)?;
            Err(stop_error(py, &e, Some(partial)))
        }
        Err(e) => Err(PyExoError(e).into()),
    }
}
