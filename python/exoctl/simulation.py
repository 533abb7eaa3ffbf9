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

from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from exoctl import _core
from exoctl.result import SERIES, Result
from exoctl.scenario import Scenario

__all__ = ["SERIES", "Result", "reference_trajectory", "simulate", "simulate_batch"]

Array = NDArray[np.float64]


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


def _core_kwargs(
    scenario: Scenario, reference: tuple[Array, Array] | None = None
) -> dict[str, Any]:
    """The keyword arguments of ``exoctl._core.simulate`` for `scenario`."""
    q_ref, qd_ref = reference_trajectory(scenario) if reference is None else reference
    x_d0 = np.array([q_ref[0, 0], q_ref[1, 0], qd_ref[0, 0], qd_ref[1, 0]])
    x0 = np.ascontiguousarray(x_d0 - np.asarray(scenario.initial_error, dtype=np.float64))
    leg = scenario.leg.build()
    true_leg = leg if scenario.true_leg is None else scenario.true_leg.build()
    return {
        "leg": leg,
        "true_leg": true_leg,
        "controller": scenario.controller,
        "params": scenario.core_params(),
        "plant": scenario.plant,
        "substeps": scenario.substeps,
        "q_ref": q_ref,
        "qd_ref": qd_ref,
        "x0": x0,
        "dt": scenario.dt,
        "disturbance": scenario.disturbance.kind,
        "amplitude": scenario.disturbance.amplitude,
        "frequency": scenario.disturbance.frequency,
        **scenario.limits.to_core(),
    }


def _with_controller(exc: _core.ConfigError, scenario: Scenario) -> _core.ConfigError:
    # The core checks the controller parameters' ranges; say which controller.
    return _core.ConfigError(f"controller {scenario.controller!r}: {exc}")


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
    JointLimitError
        If the scenario has a joint range and a joint leaves it (``partial`` as above).
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"simulate() needs a Scenario, got {type(scenario).__name__}")
    if scenario.plant.startswith("opensim-"):
        from exoctl.opensim_plant import simulate_opensim

        return simulate_opensim(scenario)
    kwargs = _core_kwargs(scenario)
    try:
        out = _core.simulate(**kwargs)
    except _core.ConfigError as exc:
        raise _with_controller(exc, scenario) from None
    return Result.from_arrays(scenario, out)


@overload
def simulate_batch(
    scenarios: Sequence[Scenario], *, on_error: Literal["raise"] = "raise"
) -> list[Result]: ...
@overload
def simulate_batch(
    scenarios: Sequence[Scenario], *, on_error: Literal["return"]
) -> list[Result | _core.ExoError]: ...
def simulate_batch(
    scenarios: Sequence[Scenario], *, on_error: Literal["raise", "return"] = "raise"
) -> list[Result] | list[Result | _core.ExoError]:
    """Run many scenarios on every core, with the GIL released for the whole batch.

    Each run is bit-identical to ``simulate(scenario)``; results come back in input order.
    Scenarios that share a reference (same :class:`~exoctl.ReferenceSpec`, ``dt`` and
    ``duration``) share one sampling of it, and their ``t``, ``q_ref`` and ``qd_ref``
    arrays are the same read-only arrays. Runs on an OpenSim plant (``plant =
    "opensim-..."``) step in Python and run one after another, after the others.

    Parameters
    ----------
    scenarios : sequence of Scenario
        What to run.
    on_error : {"raise", "return"}
        What a run that fails does. ``"raise"`` (default): every run still completes,
        then the exception of the first failing scenario is raised, as :func:`simulate`
        would raise it (``DivergenceError``, ``JointLimitError`` or ``ConfigError``),
        with its message prefixed by ``scenarios[i]:`` and two more attributes:
        ``index`` (``i``) and ``results`` (the whole list as ``"return"`` gives it).
        ``"return"``: no exception; a failed run's slot holds its exception instead of a
        :class:`Result` (with ``partial`` results for a stopped run).

    Returns
    -------
    list of Result
        One per scenario (with ``on_error="return"``, a failed run's exception instead).

    Raises
    ------
    TypeError
        If an item is not a Scenario.
    ConfigError, DivergenceError, JointLimitError
        With ``on_error="raise"``, for the first failing scenario (see above).
    OSError
        If a reference file cannot be read.

    Examples
    --------
    >>> import exoctl
    >>> base = exoctl.Scenario.paper()
    >>> runs = exoctl.simulate_batch([base.replace(controller=c) for c in ("csmc", "ftsmc")])
    >>> [r.controller for r in runs], runs[0].q.shape
    (['csmc', 'ftsmc'], (2, 3000))
    """
    if on_error not in ("raise", "return"):
        raise ValueError(f'on_error must be "raise" or "return", got {on_error!r}')
    scenarios = list(scenarios)
    for i, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise TypeError(f"scenarios[{i}] is not a Scenario but a {type(sc).__name__}")
    # Runs of the built-in plants go to the core's parallel batch; OpenSim plants step in
    # Python (they hold the GIL) and run one after another.
    in_core = [i for i, sc in enumerate(scenarios) if not sc.plant.startswith("opensim-")]
    references: dict[tuple[Any, float, int], tuple[Array, Array]] = {}
    jobs = []
    for i in in_core:
        sc = scenarios[i]
        key = (sc.reference, sc.dt, sc.n_steps)
        if key not in references:
            references[key] = reference_trajectory(sc)
        jobs.append(_core_kwargs(sc, references[key]))
    slots: list[Result | _core.ExoError | None] = [None] * len(scenarios)
    for i, out in zip(in_core, _core.simulate_batch(jobs), strict=True):
        sc = scenarios[i]
        if isinstance(out, _core.ConfigError):
            slots[i] = _with_controller(out, sc)
        elif isinstance(out, _core.ExoError):
            slots[i] = out
        else:
            slots[i] = Result.from_arrays(sc, out)
    for i, sc in enumerate(scenarios):
        if slots[i] is None:
            try:
                slots[i] = simulate(sc)
            except _core.ExoError as failure:
                slots[i] = failure
    results = [r for r in slots if r is not None]
    first_error = next((i for i, r in enumerate(results) if isinstance(r, _core.ExoError)), None)
    if first_error is None:
        return results
    if on_error == "return":
        return results
    first = results[first_error]
    assert isinstance(first, _core.ExoError)
    raise _annotated(first, first_error, results) from None


def _annotated(
    exc: _core.ExoError, index: int, results: list[Result | _core.ExoError]
) -> _core.ExoError:
    """A copy of `exc` (same type and attributes) saying which scenario failed."""
    new = type(exc)(f"scenarios[{index}]: {exc}")
    for name, value in vars(exc).items():
        setattr(new, name, value)
    new.index = index  # type: ignore[attr-defined]
    new.results = results  # type: ignore[attr-defined]
    return new
