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

from exoctl import metrics, reference
from exoctl._core import (
    ConfigError,
    Controller,
    DivergenceError,
    ExoError,
    JointLimitError,
    Leg,
    NonFiniteInputError,
    __version__,
    controller_defaults,
)
from exoctl.scenario import (
    DisturbanceSpec,
    ExoLinks,
    LegParams,
    LegSpec,
    LimitsSpec,
    Params,
    ReferenceSpec,
    Scenario,
)
from exoctl.simulation import Result, simulate, simulate_batch

__all__ = [
    "ConfigError",
    "Controller",
    "DisturbanceSpec",
    "DivergenceError",
    "ExoError",
    "ExoLinks",
    "JointLimitError",
    "Leg",
    "LegParams",
    "LegSpec",
    "LimitsSpec",
    "NonFiniteInputError",
    "Params",
    "ReferenceSpec",
    "Result",
    "Scenario",
    "__version__",
    "controller_defaults",
    "metrics",
    "reference",
    "simulate",
    "simulate_batch",
]
