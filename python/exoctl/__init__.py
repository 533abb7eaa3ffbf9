"""exoctl: gait-tracking sliding-mode control of a 2-DOF (hip, knee) lower-limb exoskeleton.

The dynamics and the three discrete sliding-mode controllers (CSMC, FTSMC and the paper's
adaptive fractional-order fast terminal SMC, AFOFTSMC) run in the compiled core,
:mod:`exoctl._core`; this package holds the scenario description, reference trajectories,
metrics, plots and the ``exoctl`` command.

Examples
--------
>>> import exoctl
>>> sc = exoctl.Scenario.paper().replace(controller="csmc")
>>> res = exoctl.simulate(sc)
>>> res.q.shape
(2, 3000)
>>> rows = exoctl.metrics.table({"csmc": res})
"""

from __future__ import annotations

from exoctl import metrics, plants, reference
from exoctl._core import (
    ConfigError,
    Controller,
    DivergenceError,
    ExoError,
    JointLimitError,
    LegParams,
    NonFiniteInputError,
    PlantError,
    __version__,
    controller_defaults,
    controller_params,
)
from exoctl.result import Result
from exoctl.scenario import (
    ActuationSpec,
    DisturbanceSpec,
    ExoLinks,
    JointSpec,
    LegScale,
    LegSpec,
    LimitsSpec,
    ModelSpec,
    Params,
    ReferenceSpec,
    Scenario,
    SensingSpec,
)
from exoctl.simulation import job_for, simulate, simulate_batch
from exoctl.study import Study, run_study
from exoctl.tuning import TuneSpec, tune

__all__ = [
    "ActuationSpec",
    "ConfigError",
    "Controller",
    "DisturbanceSpec",
    "DivergenceError",
    "ExoError",
    "ExoLinks",
    "JointLimitError",
    "JointSpec",
    "LegParams",
    "LegScale",
    "LegSpec",
    "LimitsSpec",
    "ModelSpec",
    "NonFiniteInputError",
    "Params",
    "PlantError",
    "ReferenceSpec",
    "Result",
    "Scenario",
    "SensingSpec",
    "Study",
    "TuneSpec",
    "__version__",
    "controller_defaults",
    "controller_params",
    "job_for",
    "metrics",
    "plants",
    "reference",
    "run_study",
    "simulate",
    "simulate_batch",
    "tune",
]
