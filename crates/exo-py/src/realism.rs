//! The `[sensing]`, `[actuation]` and `[joints]` sections of a scenario as the core takes
//! them: plain dicts (Python's `to_table` of the spec dataclasses) read into
//! `exo_core::sim::Realism`, with the core's checks. One reader for `Job` and
//! `check_realism`, so a scenario is judged the same when it is built and when it runs.

use exo_core::prelude::*;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{Count, Real, count, reals, to_u32};
use crate::errors::{PyExoError, config_error};

/// A section's dict, its unknown keys refused.
struct Section<'a, 'py> {
    name: &'static str,
    dict: Option<&'a Bound<'py, PyDict>>,
}

impl<'py> Section<'_, 'py> {
    fn check_keys(&self, py: Python<'py>, allowed: &[&str]) -> PyResult<()> {
        let Some(d) = self.dict else { return Ok(()) };
        for key in d.keys() {
            let k: String = key.extract().unwrap_or_default();
            if !allowed.contains(&k.as_str()) {
                return Err(config_error(
                    py,
                    format!(
                        "[{}] unknown key {:?} (allowed: {})",
                        self.name,
                        k.chars().take(80).collect::<String>(),
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    fn get(&self, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        match self.dict {
            Some(d) => Ok(d.get_item(key)?.filter(|v| !v.is_none())),
            None => Ok(None),
        }
    }

    fn label(&self, key: &str) -> String {
        format!("{}.{key}", self.name)
    }

    fn real(&self, py: Python<'py>, key: &str, default: f64) -> PyResult<f64> {
        match self.get(key)? {
            Some(v) => v
                .extract::<Real>()
                .map(|r| r.0)
                .map_err(|e| config_error(py, format!("`{}`: {}", self.label(key), e.value(py)))),
            None => Ok(default),
        }
    }

    fn pair(&self, py: Python<'py>, key: &str, default: [f64; 2]) -> PyResult<[f64; 2]> {
        match self.get(key)? {
            Some(v) => reals::<2>(py, &self.label(key), &v),
            None => Ok(default),
        }
    }

    fn count(&self, py: Python<'py>, key: &str, default: u64) -> PyResult<u64> {
        match self.get(key)? {
            Some(v) => count(py, &self.label(key), &v),
            None => Ok(default),
        }
    }
}

fn sensing(py: Python<'_>, dict: Option<&Bound<'_, PyDict>>) -> PyResult<SensingSpec> {
    let s = Section {
        name: "sensing",
        dict,
    };
    s.check_keys(
        py,
        &[
            "counts",
            "noise",
            "velocity",
            "cutoff",
            "lipschitz",
            "lambda0",
            "lambda1",
            "seed",
        ],
    )?;
    let counts = match s.get("counts")? {
        Some(v) => {
            let wrong = || {
                config_error(
                    py,
                    "`sensing.counts` must be a sequence of 2 integers (counts per revolution)",
                )
            };
            let items: Vec<Bound<'_, PyAny>> = v
                .try_iter()
                .map_err(|_| wrong())?
                .take(3)
                .collect::<PyResult<_>>()
                .map_err(|_| wrong())?;
            if items.len() != 2 {
                return Err(wrong());
            }
            let mut out = [0u32; 2];
            for (slot, item) in out.iter_mut().zip(&items) {
                let c = item.extract::<Count>().map_err(|_| wrong())?.0;
                *slot = to_u32(c, |c| {
                    SensingSpec {
                        counts: Some([c; 2]),
                        ..SensingSpec::OFF
                    }
                    .validate()
                })?;
            }
            Some(out)
        }
        None => None,
    };
    let name: String = match s.get("velocity")? {
        Some(v) => v
            .extract()
            .map_err(|_| config_error(py, "`sensing.velocity` must be a string"))?,
        None => "true".to_owned(),
    };
    let velocity = Velocity::from_name(
        &name,
        s.real(py, "cutoff", 50.0)?,
        s.real(py, "lipschitz", 100.0)?,
        s.real(py, "lambda0", exo_core::sensing::LEVANT_LAMBDA0)?,
        s.real(py, "lambda1", exo_core::sensing::LEVANT_LAMBDA1)?,
    )
    .map_err(PyExoError)?;
    Ok(SensingSpec {
        counts,
        noise: s.pair(py, "noise", [0.0; 2])?,
        velocity,
        seed: s.count(py, "seed", 0)?,
    })
}

fn actuation(py: Python<'_>, dict: Option<&Bound<'_, PyDict>>) -> PyResult<ActuationSpec> {
    let s = Section {
        name: "actuation",
        dict,
    };
    s.check_keys(py, &["delay", "bandwidth"])?;
    let bandwidth = match s.get("bandwidth")? {
        Some(_) => Some(s.real(py, "bandwidth", f64::NAN)?),
        None => None,
    };
    Ok(ActuationSpec {
        delay: to_u32(s.count(py, "delay", 0)?, |delay| {
            ActuationSpec {
                delay,
                ..ActuationSpec::IDEAL
            }
            .validate()
        })?,
        bandwidth,
    })
}

fn joints(py: Python<'_>, dict: Option<&Bound<'_, PyDict>>) -> PyResult<JointLoad> {
    let s = Section {
        name: "joints",
        dict,
    };
    s.check_keys(
        py,
        &[
            "coulomb",
            "viscous",
            "velocity_scale",
            "stiffness",
            "damping",
            "rest",
        ],
    )?;
    let none = JointLoad::NONE;
    Ok(JointLoad {
        coulomb: s.pair(py, "coulomb", none.coulomb)?,
        viscous: s.pair(py, "viscous", none.viscous)?,
        velocity_scale: s.real(py, "velocity_scale", none.velocity_scale)?,
        stiffness: s.pair(py, "stiffness", none.stiffness)?,
        damping: s.pair(py, "damping", none.damping)?,
        rest: s.pair(py, "rest", none.rest)?,
    })
}

/// The three sections read and validated by the core.
pub fn realism_from(
    py: Python<'_>,
    sensing_dict: Option<&Bound<'_, PyDict>>,
    actuation_dict: Option<&Bound<'_, PyDict>>,
    joints_dict: Option<&Bound<'_, PyDict>>,
) -> PyResult<Realism> {
    let r = Realism {
        sensing: sensing(py, sensing_dict)?,
        actuation: actuation(py, actuation_dict)?,
        joints: joints(py, joints_dict)?,
    };
    r.validate().map_err(PyExoError)?;
    Ok(r)
}

/// Checks the `[sensing]`, `[actuation]` and `[joints]` sections as a job would.
#[pyfunction]
#[pyo3(signature = (sensing = None, actuation = None, joints = None))]
pub fn check_realism(
    py: Python<'_>,
    sensing: Option<Bound<'_, PyDict>>,
    actuation: Option<Bound<'_, PyDict>>,
    joints: Option<Bound<'_, PyDict>>,
) -> PyResult<()> {
    realism_from(py, sensing.as_ref(), actuation.as_ref(), joints.as_ref()).map(|_| ())
}
