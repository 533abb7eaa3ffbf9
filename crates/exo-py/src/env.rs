//! `EnvBatch`: the core's reinforcement-learning environments (`exo_core::env`), writing
//! observations and outcomes into NumPy arrays that the Python layer (`exoctl.envs`)
//! allocates once and reuses.

use exo_core::env::{ActionMode, BatchOut, EnvBatch, EnvConfig, Reward};
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::prelude::*;

use crate::convert::{Count, Real, reals};
use crate::errors::{PyExoError, config_error, stop_error};
use crate::job::PyJob;

/// What `EnvBatch.step` returns.
type Outcome<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    u8,
    Option<Py<PyAny>>,
);

/// Environments over a set of jobs, stepped one control step per call by the core.
#[pyclass(name = "EnvBatch", module = "exoctl._core")]
pub struct PyEnvBatch {
    batch: EnvBatch,
}

/// `&mut [T]` of a writeable contiguous array, or a `ConfigError` naming it.
macro_rules! slice_mut {
    ($py:expr, $a:expr, $name:literal) => {
        $a.as_slice_mut()
            .map_err(|_| config_error($py, concat!("`", $name, "` must be a contiguous array")))?
    };
}

/// `&[T]` of a contiguous array, or a `ConfigError` naming it.
macro_rules! slice {
    ($py:expr, $a:expr, $name:literal) => {
        $a.as_slice()
            .map_err(|_| config_error($py, concat!("`", $name, "` must be a contiguous array")))?
    };
}

impl PyEnvBatch {
    /// Environment `env`'s observation as a new array.
    fn observation<'py>(&self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut buf = [0.0; MAX_OBS];
        let out = buf
            .get_mut(..self.batch.obs_dim())
            .ok_or_else(|| config_error(py, "internal error: observation too long"))?;
        self.batch.observe(env, out).map_err(PyExoError)?;
        Ok(PyArray1::from_slice(py, out))
    }
}

/// The longest observation ([`exo_core::env::EnvConfig::obs_dim`]).
const MAX_OBS: usize = 14;

#[pymethods]
impl PyEnvBatch {
    /// Builds `num_envs` environments over `jobs` (each on a built-in plant), all at
    /// step 0 of job 0; see the stub for the arguments.
    #[new]
    #[pyo3(signature = (jobs, num_envs, *, action, observe_sliding = false, position_weight, velocity_weight, rate_weight, stop_penalty), text_signature = "(jobs, num_envs, *, action, observe_sliding=False, position_weight, velocity_weight, rate_weight, stop_penalty)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        jobs: Vec<Bound<'_, PyJob>>,
        num_envs: Count,
        action: &str,
        observe_sliding: bool,
        position_weight: Bound<'_, PyAny>,
        velocity_weight: Bound<'_, PyAny>,
        rate_weight: Bound<'_, PyAny>,
        stop_penalty: Real,
    ) -> PyResult<Self> {
        let action = match action {
            "torque" => ActionMode::Torque,
            "residual" => ActionMode::Residual,
            other => {
                return Err(config_error(
                    py,
                    format!("action must be \"torque\" or \"residual\", got {other:?}"),
                ));
            }
        };
        let config = EnvConfig {
            action,
            observe_sliding,
            reward: Reward {
                position: reals::<2>(py, "position_weight", &position_weight)?,
                velocity: reals::<2>(py, "velocity_weight", &velocity_weight)?,
                rate: reals::<2>(py, "rate_weight", &rate_weight)?,
                stop_penalty: stop_penalty.0,
            },
        };
        let jobs = jobs.iter().map(|j| j.get().job().clone()).collect();
        let count = usize::try_from(num_envs.0).unwrap_or(usize::MAX);
        let batch = EnvBatch::new(jobs, count, config).map_err(PyExoError)?;
        Ok(Self { batch })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    /// Number of jobs an environment can be reset to.
    #[getter]
    fn num_jobs(&self) -> usize {
        self.batch.jobs().len()
    }

    /// Numbers in one observation: 12, or 14 with the sliding variable.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    /// Control steps N of each job.
    #[getter]
    fn steps(&self) -> Vec<usize> {
        self.batch.jobs().iter().map(|j| j.steps()).collect()
    }

    /// `(job, step)`: the job environment `env` runs and the steps it has done.
    fn position(&self, env: usize) -> Result<(usize, usize), PyExoError> {
        Ok(self.batch.position(env)?)
    }

    /// Starts environment `env` at step 0 of job `job`; returns its observation.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        env: usize,
        job: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.batch.reset(env, job).map_err(PyExoError)?;
        self.observation(py, env)
    }

    /// One control step of environment `env` under `action` (2 torques, N·m); returns
    /// `(observation, reward, terminated, truncated, stop code, stop error)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        env: usize,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Outcome<'py>> {
        let a = reals::<2>(py, "action", action)?;
        let r = self.batch.step(env, a).map_err(PyExoError)?;
        let obs = self.observation(py, env)?;
        let error = r
            .stop
            .as_ref()
            .map(|e| stop_error(py, e, None).into_value(py).into_any());
        Ok((
            obs,
            r.reward,
            r.terminated,
            r.truncated,
            r.stop_code(),
            error,
        ))
    }

    /// Every environment one step, with next-step autoreset: an environment whose
    /// `reset_to` entry is a job index (>= 0) is reset to it instead (action ignored,
    /// reward 0, flags false). Writes each environment's row of the outputs.
    #[allow(clippy::too_many_arguments)]
    fn step_all(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        reset_to: PyReadonlyArray1<'_, i64>,
        mut obs: PyReadwriteArray2<'_, f64>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut stop: PyReadwriteArray1<'_, u8>,
    ) -> PyResult<()> {
        let out = BatchOut {
            obs: slice_mut!(py, obs, "obs"),
            reward: slice_mut!(py, reward, "reward"),
            terminated: slice_mut!(py, terminated, "terminated"),
            truncated: slice_mut!(py, truncated, "truncated"),
            stop: slice_mut!(py, stop, "stop"),
        };
        let actions = slice!(py, actions, "actions");
        let reset_to = slice!(py, reset_to, "reset_to");
        Ok(self
            .batch
            .step_all(actions, reset_to, out)
            .map_err(PyExoError)?)
    }

    fn __repr__(&self) -> String {
        format!(
            "EnvBatch(num_envs={}, num_jobs={}, obs_dim={})",
            self.batch.len(),
            self.batch.jobs().len(),
            self.batch.obs_dim()
        )
    }
}
