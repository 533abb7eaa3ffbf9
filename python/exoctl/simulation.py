"""Run a :class:`~exoctl.Scenario` through the compiled core and wrap the output.

The Python side only prepares inputs: it fits the reference, samples it (and its analytic
velocity) at ``t_k = k * dt`` for ``k = 0..N`` (the controllers look one step ahead, so
``x_d(N)`` is needed for step ``N - 1``), forms ``x0 = x_d(0) - e0`` and builds the legs.
Dynamics and control laws run in Rust (``exoctl._core.simulate``). The OpenSim plants
(``"opensim-leg"``, ``"opensim-human"``) run the Rust controller per step against OpenSim
instead (:func:`exoctl.opensim_plant.simulate_opensim`) and return the same
:class:`Result`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exoctl import _core
from exoctl._validate import readonly
from exoctl.scenario import Scenario

__all__ = ["SERIES", "Result", "reference_trajectory", "simulate"]

#: The per-step series of a run, each of shape (2, N), in this order.
SERIES = ("q", "qd", "q_ref", "qd_ref", "tau", "s", "disturbance")

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Result:
    """The samples of one closed-loop run. Time is the last axis; arrays are read-only.

    Sample ``k`` is at time ``t[k] = k * dt``, ``k = 0..N-1``.

    Raises
    ------
    ValueError
        If ``t`` is not 1-D or a series does not have shape ``(2, len(t))``.

    Attributes
    ----------
    scenario : Scenario
        The scenario that was run.
    t : ndarray, shape (N,)
        Time, s.
    q, qd : ndarray, shape (2, N)
        Joint angles (rad) and velocities (rad/s): ``[0]`` hip, ``[1]`` knee.
    q_ref, qd_ref : ndarray, shape (2, N)
        Reference angles and velocities.
    tau : ndarray, shape (2, N)
        Control torque ``u(k)`` applied from ``t_k`` to ``t_{k+1}``, N·m.
    s : ndarray, shape (2, N)
        The controller's sliding variable ``s(k)``.
    disturbance : ndarray, shape (2, N)
        External torque ``xi(k)`` added to the plant input, N·m.
    """

    scenario: Scenario
    t: Array
    q: Array
    qd: Array
    q_ref: Array
    qd_ref: Array
    tau: Array
    s: Array
    disturbance: Array

    def __post_init__(self) -> None:
        t = np.ascontiguousarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"Result.t must be 1-D, got shape {t.shape}")
        object.__setattr__(self, "t", readonly(t))
        for name in SERIES:
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if a.shape != (2, t.shape[0]):
                raise ValueError(f"Result.{name} must have shape (2, {t.shape[0]}), got {a.shape}")
            object.__setattr__(self, name, readonly(a))

    @classmethod
    def from_arrays(cls, scenario: Scenario, arrays: Mapping[str, Array]) -> Result:
        """Wrap the dict returned by ``exoctl._core.simulate`` (or a ``.partial`` one).

        Parameters
        ----------
        scenario : Scenario
            The scenario that produced the arrays.
        arrays : mapping
            Keys ``"t"`` and :data:`SERIES`; other keys are ignored.

        Returns
        -------
        Result

        Raises
        ------
        ValueError
            If a key is missing or a shape is wrong.
        """
        missing = [k for k in ("t", *SERIES) if k not in arrays]
        if missing:
            raise ValueError(f"simulation output lacks {', '.join(missing)}")
        return cls(scenario, arrays["t"], *(arrays[k] for k in SERIES))

    @property
    def n_steps(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def e(self) -> Array:
        """Tracking error ``q_ref - q``, shape (2, N), rad."""
        return self.q_ref - self.q

    @property
    def ed(self) -> Array:
        """Velocity tracking error ``qd_ref - qd``, shape (2, N), rad/s."""
        return self.qd_ref - self.qd

    @property
    def controller(self) -> str:
        """Name of the controller that was run."""
        return self.scenario.controller


def reference_trajectory(scenario: Scenario) -> tuple[Array, Array]:
    """Sample the scenario's reference at ``t_k = k * dt``, ``k = 0..N``.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    q_ref, qd_ref : ndarray, shape (2, N + 1)
        Angles and analytic velocities, C-contiguous float64.

    Raises
    ------
    ConfigError
        If the reference file is invalid or cannot support the harmonic count.
    OSError
        If the reference file cannot be read.
    """
    series = scenario.reference.series()
    t = np.arange(scenario.n_steps + 1, dtype=np.float64) * scenario.dt
    return series.position(t), series.velocity(t)


def simulate(scenario: Scenario) -> Result:
    """Run one closed-loop simulation.

    Parameters
    ----------
    scenario : Scenario
        What to run; see :class:`~exoctl.Scenario`.

    Returns
    -------
    Result

    Raises
    ------
    ConfigError
        For invalid controller parameters (checked by the core) or reference data;
        ``exoctl.opensim_plant.OpenSimNotInstalledError`` (a ConfigError and ImportError)
        for an OpenSim plant without ``opensim`` installed.
    DivergenceError
        If the state, torque or sliding variable stops being finite; its ``partial``
        attribute holds the steps done (``Result.from_arrays(scenario, err.partial)``
        wraps them).
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"simulate() needs a Scenario, got {type(scenario).__name__}")
    if scenario.plant.startswith("opensim-"):
        from exoctl.opensim_plant import simulate_opensim

        return simulate_opensim(scenario)
    q_ref, qd_ref = reference_trajectory(scenario)
    x_d0 = np.array([q_ref[0, 0], q_ref[1, 0], qd_ref[0, 0], qd_ref[1, 0]])
    x0 = np.ascontiguousarray(x_d0 - np.asarray(scenario.initial_error, dtype=np.float64))
    leg = scenario.leg.build()
    true_leg = leg if scenario.true_leg is None else scenario.true_leg.build()
    try:
        out = _core.simulate(
            leg=leg,
            true_leg=true_leg,
            controller=scenario.controller,
            params=scenario.core_params(),
            plant=scenario.plant,
            substeps=scenario.substeps,
            q_ref=q_ref,
            qd_ref=qd_ref,
            x0=x0,
            dt=scenario.dt,
            disturbance=scenario.disturbance.kind,
            amplitude=scenario.disturbance.amplitude,
            frequency=scenario.disturbance.frequency,
            **scenario.limits.to_core(),
        )
    except _core.ConfigError as exc:
        # The core checks the controller parameters' ranges; say which controller.
        raise _core.ConfigError(f"controller {scenario.controller!r}: {exc}") from None
    return Result.from_arrays(scenario, out)
