//! Python bindings of exo-core: the extension module `exoctl._core`.
//!
//! Only wrappers live here: each function validates and converts its arguments, calls
//! the core, and converts back. No controller or model math is written in this crate.

mod controller;
mod convert;
mod env;
mod errors;
mod gil;
mod job;
mod leg;
mod params;
mod plant;
mod realism;
mod sim;

use pyo3::prelude::*;

/// exoctl's compiled core: leg model, controllers, plants and the closed-loop runner.
#[pymodule]
mod _core {
    use super::*;

    #[pymodule_export]
    use crate::controller::PyController;
    #[pymodule_export]
    use crate::env::PyEnvBatch;
    #[pymodule_export]
    use crate::errors::{DivergenceError, ExoError, JointLimitError, PlantError};
    #[pymodule_export]
    use crate::job::{PyJob, PyReference};
    #[pymodule_export]
    use crate::leg::PyLeg;
    #[pymodule_export]
    use crate::params::controller_params;
    #[pymodule_export]
    use crate::realism::check_realism;
    #[pymodule_export]
    use crate::sim::{
        batch_threads, check_controller, check_disturbance, check_limits, check_plant,
        controller_defaults, disturbance_series, exoskeleton_limits, integrate, simulate,
        simulate_batch, step_latencies, steps_for, summarize, summarize_batch,
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        use exo_core::prelude::*;
        m.add("ConfigError", errors::config_error_type(m.py())?)?;
        m.add(
            "NonFiniteInputError",
            errors::non_finite_input_error_type(m.py())?,
        )?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("DEFAULT_SUBSTEPS", DEFAULT_SUBSTEPS)?;
        m.add("MAX_SUBSTEPS", MAX_SUBSTEPS)?;
        m.add("MAX_STEPS", MAX_STEPS)?;
        m.add("MAX_BATCH_STEPS", exo_core::sim::MAX_BATCH_STEPS)?;
        m.add("MAX_MEMORY", exo_core::fractional::MAX_MEMORY)?;
        // The core's name lists: the Python layer validates against these, not copies.
        m.add("CONTROLLERS", ControllerConfig::NAMES.to_vec())?;
        m.add("PLANTS", PlantKind::NAMES.to_vec())?;
        m.add("DISTURBANCES", Disturbance::NAMES.to_vec())?;
        // A study's metric columns `(name, unit, description)` and run outcomes.
        m.add("METRIC_COLUMNS", sim::metric_columns())?;
        m.add("OUTCOMES", exo_core::summary::Outcome::NAMES.to_vec())?;
        m.add("VELOCITY_ESTIMATORS", Velocity::NAMES.to_vec())?;
        m.add("MAX_DELAY", exo_core::actuation::MAX_DELAY)?;
        m.add("LEVANT_LAMBDA0", exo_core::sensing::LEVANT_LAMBDA0)?;
        m.add("LEVANT_LAMBDA1", exo_core::sensing::LEVANT_LAMBDA1)?;
        m.add("ENV_STOPS", exo_core::env::stop::NAMES.to_vec())?;
        Ok(())
    }
}
