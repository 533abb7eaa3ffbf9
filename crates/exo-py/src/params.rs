//! Controller parameters to and from Python dicts, and what each one means.
//!
//! Each parameter struct is described once, by a table of named field references with
//! each field's unit, meaning and paper equation; `controller_defaults`,
//! `controller_params` (hence `exoctl params NAME`) and the parsing of user dicts all walk
//! that table, so a name cannot exist in one direction and not the other, nor lack its
//! description.
//!
//! Units follow from the surfaces: every sliding variable contains the velocity error
//! with coefficient 1 (eqs. 15, 50, 52), so `s` is in rad/s for all three controllers and
//! each gain's unit is whatever makes its term rad/s.

use exo_core::prelude::*;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyList, PyString};

use crate::convert::{Count, Real, describe, reals};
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

/// One parameter: its Python name, its field, and what a user reads about it.
struct Param<'a> {
    name: &'static str,
    field: Field<'a>,
    /// SI unit; `1` for dimensionless numbers, `-` for string choices.
    unit: &'static str,
    /// The paper's equation(s) where the parameter appears, e.g. `(19)`.
    equation: &'static str,
    /// One line.
    meaning: &'static str,
}

const fn param<'a>(
    name: &'static str,
    field: Field<'a>,
    unit: &'static str,
    equation: &'static str,
    meaning: &'static str,
) -> Param<'a> {
    Param {
        name,
        field,
        unit,
        equation,
        meaning,
    }
}

fn csmc_fields(p: &mut CsmcParams) -> Vec<Param<'_>> {
    vec![
        param(
            "c",
            Field::PerJoint(&mut p.c),
            "1/s",
            "(50)",
            "surface slopes c of s = c e + de/dt",
        ),
        param(
            "q_c",
            Field::PerJoint(&mut p.q_c),
            "1/s",
            "(49)",
            "reaching rates of (1 - q_c T) s; not in the paper, default AFOFTSMC's sigma",
        ),
        param(
            "eps",
            Field::PerJoint(&mut p.eps),
            "rad/s^2",
            "(49)",
            "switching gains of the eps T sgn(s) term",
        ),
    ]
}

fn ftsmc_fields(p: &mut FtsmcParams) -> Vec<Param<'_>> {
    vec![
        param(
            "c1",
            Field::PerJoint(&mut p.c1),
            "1/s",
            "(52)",
            "linear slopes of s = c1 e + de/dt + c2 |e|^alpha sgn(e)",
        ),
        param(
            "c2",
            Field::PerJoint(&mut p.c2),
            "rad^(1-alpha)/s",
            "(52)",
            "terminal gains of the surface's |e|^alpha sgn(e) term",
        ),
        param(
            "alpha",
            Field::Scalar(&mut p.alpha),
            "1",
            "(52)",
            "terminal exponent in (0, 1); not in the paper, default AFOFTSMC's beta",
        ),
        param(
            "q_c",
            Field::PerJoint(&mut p.q_c),
            "1/s",
            "(51)",
            "reaching rates of (1 - q_c T) s; not in the paper, default as CSMC",
        ),
        param(
            "eps",
            Field::PerJoint(&mut p.eps),
            "rad/s^2",
            "(51)",
            "switching gains of the eps T sgn(s) term",
        ),
        param(
            "law",
            Field::FtsmcLaw(&mut p.law),
            "-",
            "(51)",
            "\"consistent\": law derived from (52); \"literal\": (51) as printed (anti-stable)",
        ),
    ]
}

fn afoftsmc_fields(p: &mut AfoftsmcParams) -> Vec<Param<'_>> {
    vec![
        param(
            "c1",
            Field::PerJoint(&mut p.c1),
            "1/s",
            "(15)",
            "linear slopes of s = c1 e + de/dt + c2 D^lambda[|e|^beta sgn(e)]",
        ),
        param(
            "c2",
            Field::PerJoint(&mut p.c2),
            "rad^(1-beta)·s^(lambda-1)",
            "(15)",
            "gains of the surface's fractional term",
        ),
        param(
            "lambda",
            Field::Scalar(&mut p.lambda),
            "1",
            "(11), (15)",
            "order of the Grünwald-Letnikov operator D^lambda (< 0: an integral)",
        ),
        param(
            "beta",
            Field::OddRatio(&mut p.beta),
            "1",
            "(15)",
            "terminal exponent q/p, q and p odd, 0 < beta < 1 (\"3/5\" accepted)",
        ),
        param(
            "eps",
            Field::Scalar(&mut p.eps),
            "rad/s",
            "(19)",
            "adaptation width of P = 1 - exp(-(s/eps)^(2m)); large eps: nearly dead-beat",
        ),
        param(
            "m",
            Field::Scalar(&mut p.m),
            "1",
            "(19)",
            "adaptation exponent of P = 1 - exp(-(s/eps)^(2m))",
        ),
        param(
            "delta",
            Field::Scalar(&mut p.delta),
            "(rad/s)^(-alpha)/s",
            "(19)",
            "gain of Phi = delta |s| in the reaching term T P Phi |s|^alpha sgn(s)",
        ),
        param(
            "sigma",
            Field::PerJoint(&mut p.sigma),
            "1/s",
            "(19)",
            "reaching rates of Q = 1 - sigma T (needs 0 < sigma T < 1)",
        ),
        param(
            "alpha",
            Field::Scalar(&mut p.alpha),
            "1",
            "(19)",
            "reaching exponent in (0, 1) of the |s|^alpha sgn(s) term",
        ),
        param(
            "memory",
            Field::Count(&mut p.memory),
            "samples",
            "(13)",
            "memory length L of D^lambda; not in the paper, default from scripts/sweep_memory.py",
        ),
        param(
            "fractional_at",
            Field::FractionalAt(&mut p.fractional_at),
            "-",
            "(18)",
            "step of D^lambda in u_eq: \"next\" (k+1, obeys (19) exactly) or \"current\" (k)",
        ),
        param(
            "fractional_kernel",
            Field::Kernel(&mut p.fractional_kernel),
            "-",
            "(13)",
            "\"exact\": the finite GL sum, O(L) per step; \"soe\": exponential sum, O(1) in L",
        ),
    ]
}

fn default_config(name: &str) -> PyResult<ControllerConfig> {
    ControllerConfig::default_for(name).map_err(|e| PyExoError(e).into())
}

fn with_fields<R>(cfg: &mut ControllerConfig, f: impl FnOnce(Vec<Param<'_>>) -> R) -> R {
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

/// The Python value of `field`, in the form `config_from_dict` accepts.
fn field_value<'py>(py: Python<'py>, field: &Field<'_>) -> PyResult<Bound<'py, PyAny>> {
    Ok(match field {
        Field::Scalar(v) | Field::OddRatio(v) => PyFloat::new(py, **v).into_any(),
        Field::PerJoint(v) => PyList::new(py, v.iter())?.into_any(),
        Field::Count(v) => (**v).into_pyobject(py)?.into_any(),
        Field::FtsmcLaw(v) => PyString::new(py, law_name(**v)).into_any(),
        Field::FractionalAt(v) => PyString::new(py, fractional_at_name(**v)).into_any(),
        Field::Kernel(v) => PyString::new(py, kernel_name(**v)).into_any(),
    })
}

/// Every parameter of `cfg` as a dict, in the form `config_from_dict` accepts.
pub fn config_to_dict<'py>(
    py: Python<'py>,
    cfg: &ControllerConfig,
) -> PyResult<Bound<'py, PyDict>> {
    let mut cfg = cfg.clone();
    let d = PyDict::new(py);
    with_fields(&mut cfg, |params| -> PyResult<()> {
        for p in params {
            d.set_item(p.name, field_value(py, &p.field)?)?;
        }
        Ok(())
    })?;
    Ok(d)
}

/// Every parameter of controller `name` (case-insensitive), in order: a list of dicts
/// with keys `name`, `default`, `unit`, `meaning` (one line) and `equation` (the paper's
/// equation numbers). `exoctl params NAME` prints it.
#[pyfunction]
pub fn controller_params<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyList>> {
    let mut cfg = default_config(name)?;
    let list = PyList::empty(py);
    with_fields(&mut cfg, |params| -> PyResult<()> {
        for p in params {
            let d = PyDict::new(py);
            d.set_item("name", p.name)?;
            d.set_item("default", field_value(py, &p.field)?)?;
            d.set_item("unit", p.unit)?;
            d.set_item("meaning", p.meaning)?;
            d.set_item("equation", p.equation)?;
            list.append(d)?;
        }
        Ok(())
    })?;
    Ok(list)
}

fn extract_per_joint(py: Python<'_>, key: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    if let Ok(x) = v.extract::<Real>() {
        return Ok([x.0, x.0]);
    }
    reals::<2>(py, key, v).map_err(|_| {
        config_error(
            py,
            format!(
                "parameter `{key}` must be a number or a pair [hip, knee] of numbers, got {}",
                describe(&v.as_borrowed())
            ),
        )
    })
}

fn set_field(py: Python<'_>, key: &str, field: Field<'_>, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let wrong = |what: &str| {
        config_error(
            py,
            format!(
                "parameter `{key}` must be {what}, got {}",
                describe(&v.as_borrowed())
            ),
        )
    };
    match field {
        // `Real` and `Count` refuse bools (`eps=True` is not 1.0) and complex numbers.
        Field::Scalar(slot) => *slot = v.extract::<Real>().map_err(|_| wrong("a number"))?.0,
        Field::OddRatio(slot) => {
            *slot = match v.extract::<Real>() {
                Ok(x) => x.0,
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
                .extract::<Count>()
                .ok()
                .and_then(|c| usize::try_from(c.0).ok())
                .ok_or_else(|| wrong("a non-negative integer"))?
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
    let canonical = cfg.name();
    with_fields(&mut cfg, |params| -> PyResult<()> {
        let mut fields: Vec<_> = params
            .into_iter()
            .map(|p| (p.name, Some(p.field)))
            .collect();
        for (k, v) in overrides.iter() {
            let key: String = k.extract().map_err(|_| {
                config_error(py, format!("parameter names must be strings, got {k}"))
            })?;
            let known: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
            let Some((_, slot)) = fields.iter_mut().find(|(n, _)| *n == key) else {
                return Err(config_error(
                    py,
                    format!(
                        "unknown parameter `{key}` for controller `{canonical}`; known: {}",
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
