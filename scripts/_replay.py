"""The built-in continuous plant driven open loop, for comparisons with the OpenSim plants."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

import exoctl
from exoctl import _core


def builtin_open_loop(
    leg: exoctl.LegParams,
    x0: Sequence[float],
    tau: NDArray[np.float64],
    dt: float,
    substeps: int = _core.DEFAULT_SUBSTEPS,
) -> NDArray[np.float64]:
    """States ``x(k)``, shape (4, N), of the built-in RK4 plant under torques ``tau`` (2, N).

    A thin view of ``exoctl._core.integrate`` (the core's own plant), keeping the states
    at the start of each period, as a closed-loop ``Result`` records them.

    Parameters
    ----------
    leg : exoctl.LegParams
        The plant's leg.
    x0 : sequence of 4 floats
        Initial state.
    tau : ndarray, shape (2, N)
        Joint torque held over each period (control plus disturbance), N·m.
    dt : float
        Period, s.
    substeps : int
        RK4 steps per period (the built-in plant's ``substeps``).
    """
    out = _core.integrate(
        leg=leg,
        x0=list(x0),
        tau=np.ascontiguousarray(tau, dtype=np.float64),
        dt=dt,
        substeps=substeps,
    )
    return np.vstack([out["q"][:, :-1], out["qd"][:, :-1]])
