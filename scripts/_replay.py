"""The built-in continuous plant driven open loop, for comparisons with the OpenSim plants.

``exoctl._core`` runs its plants only inside the closed-loop ``simulate``; it has no call
that advances the plant by one period under a given torque. This replays the plant's
algorithm (classical RK4, one step per period, torque held) on the core's own ``M``, ``C``
and ``G``; ``tests/test_opensim.py::test_open_loop_helper_is_the_builtin_plant`` checks it
against ``_core.simulate``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

import exoctl


def builtin_open_loop(
    leg: exoctl.Leg,
    x0: Sequence[float],
    tau: NDArray[np.float64],
    dt: float,
    substeps: int = 1,
) -> NDArray[np.float64]:
    """States ``x(k)``, shape (4, N), of the built-in RK4 plant under torques ``tau`` (2, N).

    Parameters
    ----------
    leg : exoctl.Leg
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

    def f(x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        q, qd = x[:2], x[2:]
        rhs = u - leg.coriolis(q, qd) @ qd - leg.gravity(q)
        return np.concatenate([qd, np.linalg.solve(leg.mass_matrix(q), rhs)])

    h = dt / substeps
    x = np.array(x0, dtype=np.float64)
    out = np.empty((4, tau.shape[1]))
    for k in range(tau.shape[1]):
        out[:, k] = x
        u = tau[:, k]
        for _ in range(substeps):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            k4 = f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return out
