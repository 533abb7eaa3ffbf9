//! `LegParams`: the Python face of `exo_core::leg::LegParams` (one name in both).

use exo_core::leg::{LegParams, LinkMass};
use nalgebra::{Matrix2, Vector2};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::Real;
use crate::errors::PyExoError;

/// Parameters of the 2-link swing leg (SI units; inertias about each segment's COM).
#[pyclass(
    name = "LegParams",
    module = "exoctl._core",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, Copy, PartialEq)]
pub struct PyLeg(pub LegParams);

fn matrix_to_py<'py>(py: Python<'py>, m: &Matrix2<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    // nalgebra is column-major; numpy wants rows.
    let rows = vec![m.m11, m.m12, m.m21, m.m22];
    Array2::from_shape_vec((2, 2), rows)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyRuntimeError::new_err(format!("internal shape error: {e}")))
}

#[pymethods]
impl PyLeg {
    #[new]
    // Literal defaults so that the text signature shows them; a unit test pins them to
    // the core's constants.
    #[pyo3(signature = (m1, m2, l1, l2, lc1, lc2, i1, i2, g = Real(9.81)), text_signature = "(m1, m2, l1, l2, lc1, lc2, i1, i2, g=9.81)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        m1: Real,
        m2: Real,
        l1: Real,
        l2: Real,
        lc1: Real,
        lc2: Real,
        i1: Real,
        i2: Real,
        g: Real,
    ) -> Result<Self, PyExoError> {
        Ok(Self(LegParams::new(
            m1.0, m2.0, l1.0, l2.0, lc1.0, lc2.0, i1.0, i2.0, g.0,
        )?))
    }

    /// A leg from body mass (kg) and height (m) by Winter's anthropometric table.
    #[staticmethod]
    #[pyo3(signature = (body_mass = Real(72.6), height = Real(1.814)), text_signature = "(body_mass=72.6, height=1.814)")]
    fn winter(body_mass: Real, height: Real) -> Result<Self, PyExoError> {
        Ok(Self(LegParams::winter(body_mass.0, height.0)?))
    }

    /// The leg with an exoskeleton link added to each segment (parallel-axis theorem).
    #[pyo3(signature = (thigh_mass = 0.0, thigh_com = 0.0, thigh_inertia = 0.0, shank_mass = 0.0, shank_com = 0.0, shank_inertia = 0.0))]
    fn with_exo(
        &self,
        thigh_mass: f64,
        thigh_com: f64,
        thigh_inertia: f64,
        shank_mass: f64,
        shank_com: f64,
        shank_inertia: f64,
    ) -> Result<Self, PyExoError> {
        let thigh = LinkMass {
            mass: thigh_mass,
            com: thigh_com,
            inertia: thigh_inertia,
        };
        let shank = LinkMass {
            mass: shank_mass,
            com: shank_com,
            inertia: shank_inertia,
        };
        Ok(Self(self.0.with_exo(thigh, shank)?))
    }

    /// The leg scaled: masses x `mass`, lengths x `length`, inertias x
    /// `mass * length**2 * inertia`.
    #[pyo3(signature = (mass = Real(1.0), length = Real(1.0), inertia = Real(1.0)), text_signature = "($self, mass=1.0, length=1.0, inertia=1.0)")]
    fn scaled(&self, mass: Real, length: Real, inertia: Real) -> Result<Self, PyExoError> {
        Ok(Self(self.0.scaled(mass.0, length.0, inertia.0)?))
    }

    #[getter]
    fn m1(&self) -> f64 {
        self.0.m1
    }
    #[getter]
    fn m2(&self) -> f64 {
        self.0.m2
    }
    #[getter]
    fn l1(&self) -> f64 {
        self.0.l1
    }
    #[getter]
    fn l2(&self) -> f64 {
        self.0.l2
    }
    #[getter]
    fn lc1(&self) -> f64 {
        self.0.lc1
    }
    #[getter]
    fn lc2(&self) -> f64 {
        self.0.lc2
    }
    #[getter]
    fn i1(&self) -> f64 {
        self.0.i1
    }
    #[getter]
    fn i2(&self) -> f64 {
        self.0.i2
    }
    #[getter]
    fn g(&self) -> f64 {
        self.0.g
    }

    /// The parameters as a dict of floats.
    // Python API name; `self` is a frozen pyclass reference, not a Copy value.
    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.0;
        let d = PyDict::new(py);
        for (k, v) in [
            ("m1", p.m1),
            ("m2", p.m2),
            ("l1", p.l1),
            ("l2", p.l2),
            ("lc1", p.lc1),
            ("lc2", p.lc2),
            ("i1", p.i1),
            ("i2", p.i2),
            ("g", p.g),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Inertia matrix M(q), shape (2, 2).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: [f64; 2],
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_to_py(py, &self.0.mass_matrix(&Vector2::from(q)))
    }

    /// Coriolis matrix C(q, q̇) in Christoffel form, shape (2, 2).
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: [f64; 2],
        qd: [f64; 2],
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_to_py(py, &self.0.coriolis(&Vector2::from(q), &Vector2::from(qd)))
    }

    /// Gravity vector G(q), shape (2,).
    fn gravity<'py>(&self, py: Python<'py>, q: [f64; 2]) -> Bound<'py, PyArray1<f64>> {
        let g = self.0.gravity(&Vector2::from(q));
        vec![g.x, g.y].into_pyarray(py)
    }

    /// Potential energy V(q), J.
    fn potential(&self, q: [f64; 2]) -> f64 {
        self.0.potential(&Vector2::from(q))
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇, J.
    fn kinetic(&self, q: [f64; 2], qd: [f64; 2]) -> f64 {
        self.0.kinetic(&Vector2::from(q), &Vector2::from(qd))
    }

    fn __hash__(&self) -> u64 {
        // Equal legs (eq compares every field) hash equally: hash the bit patterns.
        let p = &self.0;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for v in [p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g] {
            // 0.0 and -0.0 are equal, so they must hash alike.
            let bits = if v == 0.0 { 0 } else { v.to_bits() };
            h = (h ^ bits).wrapping_mul(0x0100_0000_01b3);
        }
        h
    }

    /// Pickling (and `copy`): rebuilt from the nine parameters.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, pyo3::types::PyTuple>)> {
        let p = slf.get().0;
        let args = pyo3::types::PyTuple::new(
            slf.py(),
            [p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g],
        )?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        let p = &self.0;
        format!(
            "LegParams(m1={:?}, m2={:?}, l1={:?}, l2={:?}, lc1={:?}, lc2={:?}, i1={:?}, i2={:?}, g={:?})",
            p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g
        )
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn signature_defaults_match_core_constants() {
        assert_eq!(exo_core::leg::STANDARD_GRAVITY, 9.81);
        assert_eq!(exo_core::leg::PAPER_BODY_MASS, 72.6);
        assert_eq!(exo_core::leg::PAPER_HEIGHT, 1.814);
    }
}
