//! Controller parameters to and from Python dicts.
//!
//! Each parameter struct is described once, by a table of named field references; both
//! `controller_defaults` and the parsing of user dicts walk that table, so a name cannot
//! exist in one direction and not the other.

use exo_core::prelude::*;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{PyExoError, config_error};

/// A mutable reference to one parameter field, typed by how Python spells it.
enum Field<'a> {
    Scalar(&'a mut f64),
    /// A number, or the paper's odd-integer ratio as a string `"q/p"`.
    OddRatio(&'a mut f64),
    PerJoint(&'a mut [f64; 2]),
    Count(&'a mut usize),
    FtsmcLaw(&'a mut FtsmcLaw),
    FractionalAt(&'a mut FractionalAt),
    Kernel(&'a mut FractionalKernel),
}

fn csmc_fields(p: &mut CsmcParams) -> Vec<(&'static str, Field<'_>)> {
    vec![
        ("c", Field::PerJoint(&mut p.c)),
        ("q_c", Field::PerJoint(&mut p.q_c)),
        ("eps", Field::PerJoint(&mut p.eps)),
    ]
}

fn ftsmc_fields(p: &mut FtsmcParams) -> Vec<(&'static str, Field<'_>)> {
    vec![
        ("c1", Field::PerJoint(&mut p.c1)),
        ("c2", Field::PerJoint(&mut p.c2)),
        ("alpha", Field::Scalar(&mut p.alpha)),
        ("q_c", Field::PerJoint(&mut p.q_c)),
        ("eps", Field::PerJoint(&mut p.eps)),
        ("law", Field::FtsmcLaw(&mut p.law)),
    ]
}

fn afoftsmc_fields(p: &mut AfoftsmcParams) -> Vec<(&'static str, Field<'_>)> {
    vec![
        ("c1", Field::PerJoint(&mut p.c1)),
        ("c2", Field::PerJoint(&mut p.c2)),
        ("lambda", Field::Scalar(&mut p.lambda)),
        ("beta", Field::OddRatio(&mut p.beta)),
        ("eps", Field::Scalar(&mut p.eps)),
        ("m", Field::Scalar(&mut p.m)),
        ("delta", Field::Scalar(&mut p.delta)),
        ("sigma", Field::PerJoint(&mut p.sigma)),
        ("alpha", Field::Scalar(&mut p.alpha)),
        ("memory", Field::Count(&mut p.memory)),
        ("fractional_at", Field::FractionalAt(&mut p.fractional_at)),
        ("fractional_kernel", Field::Kernel(&mut p.fractional_kernel)),
    ]
}

fn default_config(name: &str) -> PyResult<ControllerConfig> {
    ControllerConfig::default_for(name).map_err(|e| PyExoError(e).into())
}

fn with_fields<R>(
    cfg: &mut ControllerConfig,
    f: impl FnOnce(Vec<(&'static str, Field<'_>)>) -> R,
) -> R {
    match cfg {
        ControllerConfig::Csmc(p) => f(csmc_fields(p)),
        ControllerConfig::Ftsmc(p) => f(ftsmc_fields(p)),
        ControllerConfig::Afoftsmc(p) => f(afoftsmc_fields(p)),
    }
}

fn law_name(l: FtsmcLaw) -> &'static str {
    match l {
        FtsmcLaw::Consistent => "consistent",
        FtsmcLaw::Literal => "literal",
    }
}

fn fractional_at_name(f: FractionalAt) -> &'static str {
    match f {
        FractionalAt::Next => "next",
        FractionalAt::Current => "current",
    }
}

fn kernel_name(k: FractionalKernel) -> &'static str {
    match k {
        FractionalKernel::Exact => "exact",
        FractionalKernel::Soe => "soe",
    }
}

/// The defaults of controller `name` as a dict.
pub fn defaults_dict<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    config_to_dict(py, &default_config(name)?)
}

/// Every parameter of `cfg` as a dict, in the form `config_from_dict` accepts.
pub fn config_to_dict<'py>(
    py: Python<'py>,
    cfg: &ControllerConfig,
) -> PyResult<Bound<'py, PyDict>> {
    let mut cfg = cfg.clone();
    let d = PyDict::new(py);
    with_fields(&mut cfg, |fields| -> PyResult<()> {
        for (key, field) in fields {
            match field {
                Field::Scalar(v) | Field::OddRatio(v) => d.set_item(key, *v)?,
                Field::PerJoint(v) => d.set_item(key, v.to_vec())?,
                Field::Count(v) => d.set_item(key, *v)?,
                Field::FtsmcLaw(v) => d.set_item(key, law_name(*v))?,
                Field::FractionalAt(v) => d.set_item(key, fractional_at_name(*v))?,
                Field::Kernel(v) => d.set_item(key, kernel_name(*v))?,
            }
        }
        Ok(())
    })?;
    Ok(d)
}

fn extract_per_joint(py: Python<'_>, key: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok([x, x]);
    }
    v.extract::<[f64; 2]>().map_err(|_| {
        config_error(
            py,
            format!("parameter `{key}` must be a number or a pair [hip, knee] of numbers, got {v}"),
        )
    })
}

fn set_field(py: Python<'_>, key: &str, field: Field<'_>, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let wrong = |what: &str| config_error(py, format!("parameter `{key}` must be {what}, got {v}"));
    match field {
        Field::Scalar(slot) => *slot = v.extract::<f64>().map_err(|_| wrong("a number"))?,
        Field::OddRatio(slot) => {
            *slot = match v.extract::<f64>() {
                Ok(x) => x,
                Err(_) => {
                    let text: String = v
                        .extract()
                        .map_err(|_| wrong("a number or a ratio \"q/p\" of odd integers"))?;
                    let (q, p) = text
                        .split_once('/')
                        .and_then(|(q, p)| Some((q.trim().parse().ok()?, p.trim().parse().ok()?)))
                        .ok_or_else(|| wrong("a number or a ratio \"q/p\" of odd integers"))?;
                    AfoftsmcParams::beta_from_odd_ratio(q, p).map_err(PyExoError)?
                }
            }
        }
        Field::PerJoint(slot) => *slot = extract_per_joint(py, key, v)?,
        Field::Count(slot) => {
            // Reject floats like 100.5 instead of truncating them silently.
            *slot = v
                .extract::<usize>()
                .map_err(|_| wrong("a non-negative integer"))?
        }
        Field::FtsmcLaw(slot) => {
            *slot = match v.extract::<String>().as_deref() {
                Ok("consistent") => FtsmcLaw::Consistent,
                Ok("literal") => FtsmcLaw::Literal,
                _ => return Err(wrong("\"consistent\" or \"literal\"")),
            }
        }
        Field::FractionalAt(slot) => {
            *slot = match v.extract::<String>().as_deref() {
                Ok("next") => FractionalAt::Next,
                Ok("current") => FractionalAt::Current,
                _ => return Err(wrong("\"next\" or \"current\"")),
            }
        }
        Field::Kernel(slot) => {
            *slot = match v.extract::<String>().as_deref() {
                Ok("exact") => FractionalKernel::Exact,
                Ok("soe") => FractionalKernel::Soe,
                _ => return Err(wrong("\"exact\" or \"soe\"")),
            }
        }
    }
    Ok(())
}

/// Controller `name`'s defaults overridden by `overrides`; unknown keys are errors.
///
/// Range checks are the core's, at build time.
pub fn config_from_dict(
    py: Python<'_>,
    name: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<ControllerConfig> {
    let mut cfg = default_config(name)?;
    let Some(overrides) = overrides else {
        return Ok(cfg);
    };
    with_fields(&mut cfg, |fields| -> PyResult<()> {
        let mut fields: Vec<_> = fields.into_iter().map(|(k, f)| (k, Some(f))).collect();
        for (k, v) in overrides.iter() {
            let key: String = k.extract().map_err(|_| {
                config_error(py, format!("parameter names must be strings, got {k}"))
            })?;
            let known: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
            let Some((_, slot)) = fields.iter_mut().find(|(n, _)| *n == key) else {
                return Err(config_error(
                    py,
                    format!(
                        "unknown parameter `{key}` for controller `{name}`; known: {}",
                        known.join(", ")
                    ),
                ));
            };
            match slot.take() {
                Some(field) => set_field(py, &key, field, &v)?,
                None => return Err(config_error(py, format!("parameter `{key}` given twice"))),
            }
        }
        Ok(())
    })?;
    Ok(cfg)
}
