//! Python bindings of exo-core: the extension module `exoctl._core`.
//!
//! Only wrappers live here: each function validates and converts its arguments, calls
//! the core, and converts back. No controller or model math is written in this crate.

mod controller;
mod errors;
mod leg;
mod params;
mod sim;

use pyo3::prelude::*;

/// exoctl's compiled core: leg model, controllers, plants and the closed-loop runner.
#[pymodule]
mod _core {
    use super::*;

    #[pymodule_export]
    use crate::controller::PyController;
    #[pymodule_export]
    use crate::errors::{DivergenceError, ExoError, JointLimitError};
    #[pymodule_export]
    use crate::leg::PyLeg;
    #[pymodule_export]
    use crate::sim::{
        batch_threads, check_controller, controller_defaults, disturbance_series,
        exoskeleton_limits, integrate, simulate, simulate_batch, step_latencies,
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("ConfigError", errors::config_error_type(m.py())?)?;
        m.add(
            "NonFiniteInputError",
            errors::non_finite_input_error_type(m.py())?,
        )?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("DEFAULT_SUBSTEPS", exo_core::plant::DEFAULT_SUBSTEPS)?;
        Ok(())
    }
}
