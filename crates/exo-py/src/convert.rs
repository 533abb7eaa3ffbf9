//! Strict conversion of Python arguments: what the core gets is what the user meant.
//!
//! pyo3's `f64` extraction accepts `True` (as 1.0) and anything with `__float__`; a
//! period `dt=True` must not become one second. [`Real`] refuses `bool` (and, like
//! `float()`, complex and strings) and accepts Python and NumPy reals.

use exo_core::Error;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyComplex};

use crate::errors::{PyExoError, config_error};

/// A real number that is not a `bool`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Real(pub f64);

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        // The common case first, without any attribute lookup: a Python float.
        if let Ok(f) = ob.cast::<pyo3::types::PyFloat>() {
            return Ok(Self(f.value()));
        }
        let py = ob.py();
        let refuse = || config_error(py, format!("expected a real number, got {}", describe(&ob)));
        // bools are ints to Python and complex numbers have `__float__` in NumPy: both
        // are refused, as are NumPy scalars of those kinds (`np.True_`, `np.complex64`).
        let numpy_kind = ob
            .getattr("dtype")
            .and_then(|d| d.getattr("kind"))
            .and_then(|k| k.extract::<String>())
            .ok();
        if ob.is_instance_of::<PyBool>()
            || ob.is_instance_of::<PyComplex>()
            || matches!(numpy_kind.as_deref(), Some("b" | "c"))
        {
            return Err(refuse());
        }
        ob.extract::<f64>().map(Self).map_err(|_| refuse())
    }
}

/// `repr(value) (type)`, the repr cut to 80 characters.
pub fn describe(ob: &Borrowed<'_, '_, PyAny>) -> String {
    let text = ob
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".to_owned());
    let cut: String = text.chars().take(80).collect();
    let more = if cut.len() < text.len() { "…" } else { "" };
    let ty = ob
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_owned());
    format!("{cut}{more} ({ty})")
}

/// `[Real; N]` from any sequence of N reals (a contiguous float64 array without a copy).
pub fn reals<const N: usize>(
    py: Python<'_>,
    name: &str,
    ob: &Bound<'_, PyAny>,
) -> PyResult<[f64; N]> {
    // The hot path of hardware loops and environments: no per-item conversion.
    if let Ok(a) = ob.cast::<PyArray1<f64>>() {
        if let Ok(ro) = a.try_readonly() {
            if let Ok(slice) = ro.as_slice() {
                if let Ok(out) = <[f64; N]>::try_from(slice) {
                    return Ok(out);
                }
            }
        }
    }
    let wrong = || {
        config_error(
            py,
            format!(
                "`{name}` must be a sequence of {N} real numbers, got {}",
                describe(&ob.as_borrowed())
            ),
        )
    };
    if ob.is_instance_of::<pyo3::types::PyString>() {
        return Err(wrong());
    }
    // At most N + 1 items are read: a huge or endless iterable is refused, not drained.
    let items: Vec<Bound<'_, PyAny>> = ob
        .try_iter()
        .map_err(|_| wrong())?
        .take(N + 1)
        .collect::<PyResult<_>>()
        .map_err(|_| wrong())?;
    if items.len() != N {
        return Err(wrong());
    }
    let mut out = [0.0; N];
    for (slot, item) in out.iter_mut().zip(&items) {
        *slot = item
            .extract::<Real>()
            .map_err(|e| config_error(py, format!("`{name}`: {}", e.value(py))))?
            .0;
    }
    Ok(out)
}

/// A non-negative integer that is not a `bool` (nor a float such as 2.0 or 2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Count(pub u64);

impl<'a, 'py> FromPyObject<'a, 'py> for Count {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let py = ob.py();
        let refuse = || {
            config_error(
                py,
                format!("expected a non-negative integer, got {}", describe(&ob)),
            )
        };
        if ob.is_instance_of::<PyBool>() || ob.is_instance_of::<pyo3::types::PyFloat>() {
            return Err(refuse());
        }
        // `__index__` accepts Python and NumPy integers only.
        let index = ob.call_method0("__index__").map_err(|_| refuse())?;
        index.extract::<u64>().map(Self).map_err(|_| {
            if index.lt(0).unwrap_or(true) {
                refuse()
            } else {
                // Non-negative, so the trouble is its size: say so, not "non-negative".
                config_error(
                    py,
                    format!("expected an integer below 2^64, got {}", describe(&ob)),
                )
            }
        })
    }
}

/// `v` for one of the core's `u32` fields, whose rule is `validate`. A value above
/// `u32::MAX` gets the core's refusal of `u32::MAX`, quoting `v` itself (saturating
/// alone quoted 4294967295 for 2^40).
pub fn to_u32(v: u64, validate: impl Fn(u32) -> Result<(), Error>) -> PyResult<u32> {
    let Ok(n) = u32::try_from(v) else {
        return Err(match validate(u32::MAX) {
            Err(Error::InvalidParam { name, expected, .. }) => PyExoError(Error::InvalidParam {
                name,
                value: v as f64,
                expected,
            }),
            Err(other) => PyExoError(other),
            Ok(()) => return Ok(u32::MAX),
        }
        .into());
    };
    Ok(n)
}

/// [`Count`] of the argument `name`, its refusal naming it.
pub fn count(py: Python<'_>, name: &str, ob: &Bound<'_, PyAny>) -> PyResult<u64> {
    ob.extract::<Count>()
        .map(|c| c.0)
        .map_err(|e| config_error(py, format!("`{name}`: {}", e.value(py))))
}
