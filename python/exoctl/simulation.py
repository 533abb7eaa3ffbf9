"""Run a :class:`~exoctl.Scenario` through the compiled core and wrap the output.

The Python side builds and explains; the core validates and runs. :func:`job_for` turns
a scenario into an ``exoctl._core.Job``: the reference is fitted and sampled (with its
analytic velocity) at ``t_k = k * dt`` for ``k = 0..N`` — the controllers look one step
ahead, so ``x_d(N)`` is needed for step ``N - 1`` — once per reference, time grid and file
version (:func:`reference_for` caches it), and the legs are built. Every run then goes
through the one Rust runner: on a core plant with the GIL released, or on a Python plant
object (a registered one such as the OpenSim plants of :mod:`exoctl.plants.opensim`, or
one given as ``plant=``), stepped by the same loop with the same safety limits,
divergence checks, partial results and Ctrl-C.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from exoctl import _core, _progress, _validate, plants
from exoctl._codec import to_table
from exoctl.result import SERIES, Result
from exoctl.scenario import ReferenceSpec, Scenario

__all__ = [
    "SERIES",
    "Result",
    "job_for",
    "reference_for",
    "reference_trajectory",
    "simulate",
    "simulate_batch",
]

Array = NDArray[np.float64]


def _file_version(path: str | None) -> tuple[int, int] | None:
    """Modification time and size of a reference file: a changed file is read anew."""
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None  # the loader reports the error
    return (st.st_mtime_ns, st.st_size)


#: The largest spacing of doubles allowed near ``start + duration``, as a fraction of dt.
START_RESOLUTION = 1e-6


@functools.lru_cache(maxsize=32)
def _reference(
    spec: ReferenceSpec, dt: float, steps: int, version: tuple[int, int] | None, start: float
) -> _core.Reference:
    series = spec.series()
    # `start + t` is `t` exactly for start = 0: runs from the start are unchanged.
    t = start + np.arange(steps + 1, dtype=np.float64) * dt
    return _core.Reference(series.position(t), series.velocity(t), dt)


def reference_for(scenario: Scenario, *, start: float = 0.0) -> _core.Reference:
    """The scenario's reference sampled at ``t_k = k * dt``, ``k = 0..N``, shared.

    Scenarios with the same :class:`~exoctl.ReferenceSpec`, ``dt`` and ``duration`` get the
    same object (the file is read and fitted once, and read again only if it changed),
    and so do their runs' ``t``, ``q_ref`` and ``qd_ref`` arrays.

    Parameters
    ----------
    scenario : Scenario
    start : float
        Where in the reference the run starts, s: the samples are those of
        ``start + t_k`` (another phase of the stride; :mod:`exoctl.envs` draws
        episodes so). Default 0.

    Returns
    -------
    exoctl._core.Reference

    Raises
    ------
    ConfigError
        If the reference file is invalid or cannot support the harmonic count, or
        ``|start|`` is so large that ``start + t_k`` no longer resolves ``dt``
        (:data:`START_RESOLUTION`).
    OSError
        If the reference file cannot be read.
    """
    spec = scenario.reference
    start = _validate.real("start", start)
    # t_k = start + k dt must still resolve the time step: a start so far out that the
    # spacing of doubles there is coarse would freeze or jitter the reference silently.
    latest = START_RESOLUTION * scenario.dt / np.finfo(np.float64).eps - scenario.duration
    if not abs(start) <= latest:
        raise _validate.config_error(
            f"start = {start!r} s is too far from 0: times start + k*dt would not resolve "
            f"dt = {scenario.dt!r} s to {START_RESOLUTION:g} of it; keep |start| <= "
            f"{latest:.4g} s (a phase within the stride is enough: the reference repeats)"
        )
    return _reference(spec, scenario.dt, scenario.n_steps, _file_version(spec.path), start)


def reference_trajectory(scenario: Scenario) -> tuple[Array, Array]:
    """The reference angles and analytic velocities at ``t_k = k * dt``, ``k = 0..N``.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    q_ref, qd_ref : ndarray, shape (2, N + 1)
        Read-only float64 arrays (those of :func:`reference_for`).
    """
    ref = reference_for(scenario)
    return ref.q, ref.qd


def _needs_scenario(caller: str, value: object) -> None:
    """Refuse anything but a Scenario with a ConfigError, as every other bad input (a
    plain TypeError escaped the CLI's and the callers' ConfigError handling)."""
    if not isinstance(value, Scenario):
        hint = " (build one with Scenario.from_dict)" if isinstance(value, Mapping) else ""
        raise _validate.config_error(
            f"{caller} needs an exoctl.Scenario, got {_validate.shown(value)} "
            f"({type(value).__name__}){hint}"
        )


def job_for(scenario: Scenario, *, start: float = 0.0) -> _core.Job:
    """The core's validated job for `scenario` (its plant: the built-in one, or none for
    a Python plant, which is given to each run).

    Parameters
    ----------
    scenario : Scenario
    start : float
        Where in the reference the run starts, s (see :func:`reference_for`).

    Returns
    -------
    exoctl._core.Job

    Raises
    ------
    ConfigError
        For anything the core refuses (the message names the field) or an invalid
        reference file.
    """
    _needs_scenario("job_for()", scenario)
    entry = plants.get(scenario.plant)
    disturbance = scenario.disturbance
    samples = disturbance.samples()
    return _core.Job(
        reference=reference_for(scenario, start=start),
        leg=scenario.leg.build(),
        true_leg=None if scenario.true_leg is None else scenario.true_leg.build(),
        controller=scenario.controller,
        params=scenario.core_params(),
        plant=scenario.plant if entry.in_core else None,
        substeps=scenario.substeps,
        initial_error=scenario.initial_error,
        disturbance=disturbance.kind,
        amplitude=disturbance.amplitude,
        frequency=disturbance.frequency,
        **scenario.limits.to_core(),
        disturbance_samples=samples,
        sensing=_section(scenario.sensing),
        actuation=_section(scenario.actuation),
        joints=_section(scenario.joints),
    )


def _section(spec: object | None) -> dict[str, object] | None:
    """A realism section as the core reads it (None: the ideal part)."""
    return None if spec is None else to_table(spec)


def simulate(
    scenario: Scenario,
    *,
    plant: plants.PlantProtocol | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Result:
    """Run one closed-loop simulation.

    Parameters
    ----------
    scenario : Scenario
        What to run; see :class:`~exoctl.Scenario`.
    plant : object, optional
        Run against this plant instead of the one the scenario names: any object with
        ``reset(x0)`` and ``step(tau) -> x`` (:class:`exoctl.plants.PlantProtocol`). It
        is reset to the scenario's initial state, gets the torque the motors deliver
        plus the disturbance, and is driven by the same runner as the built-in plants
        (limits, divergence checks, joint-range stop, Ctrl-C).
    progress : callable, optional
        ``progress(done, total)``, in steps: called with ``done = 0`` at the start, about
        every 20 ms while the run goes on (from the calling thread, with the GIL), and
        with ``done = total`` when it completes; ``done`` never decreases. An exception
        it raises stops the run and propagates. Without it the built-in plants run as
        before, with no step counter at all.

    Returns
    -------
    Result

    Raises
    ------
    ConfigError
        For invalid inputs (checked by the core) or reference data;
        ``exoctl.plants.opensim.OpenSimNotInstalledError`` (a ConfigError and ImportError)
        for an OpenSim plant without ``opensim`` installed.
    DivergenceError
        If the state, torque or sliding variable stops being finite; its ``partial``
        attribute holds the steps done (``Result.from_arrays(scenario, err.partial)``
        wraps them).
    JointLimitError
        If the scenario has a joint range and a joint leaves it (``partial`` as above).
    PlantError
        If the plant object raised; the plant's exception is the ``__cause__``,
        ``partial`` as above.

    Examples
    --------
    Bring your own simulator: a plant is two methods.

    >>> import numpy as np, exoctl
    >>> class Frozen:                     # a leg that never moves
    ...     def reset(self, x0): self.x = np.array(x0)
    ...     def step(self, tau): return self.x
    >>> res = exoctl.simulate(exoctl.Scenario.paper().replace(duration=0.01), plant=Frozen())
    >>> res.q.shape
    (2, 10)
    """
    _needs_scenario("simulate()", scenario)
    progress = _progress.checked(progress)
    job = job_for(scenario)
    if plant is None:
        plant = plants.get(scenario.plant).build(scenario)
    out = _core.simulate(job, plant=plant, progress=progress)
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
        would raise it (``DivergenceError``, ``JointLimitError``, ``PlantError`` or
        ``ConfigError``, bad input of that one scenario included),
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
    ConfigError
        If `scenarios` is not a sequence (an item that is not a Scenario fails in its
        own slot), or if the runs have more than ``exoctl._core.MAX_BATCH_STEPS`` steps
        in all (every trace is kept: use :mod:`exoctl.study` for larger studies); both
        before anything runs.
    ConfigError, DivergenceError, JointLimitError, PlantError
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
    _validate.choice("simulate_batch() on_error", on_error, ("raise", "return"))
    if isinstance(scenarios, (Scenario, str, bytes, Mapping)) or not isinstance(
        scenarios, Sequence
    ):
        raise _core.ConfigError(
            f"simulate_batch() needs a sequence of Scenarios, got {type(scenarios).__name__}"
        )
    scenarios = list(scenarios)
    slots: list[Result | _core.ExoError | None] = [None] * len(scenarios)
    # Core plants go to the core's parallel batch; Python plants hold the GIL and run one
    # after another. A scenario whose job cannot be built fails in its own slot.
    in_core: list[tuple[int, _core.Job]] = []
    for i, sc in enumerate(scenarios):
        try:
            if not isinstance(sc, Scenario):
                raise _core.ConfigError(f"not a Scenario but a {type(sc).__name__}")
            if plants.get(sc.plant).in_core:
                in_core.append((i, job_for(sc)))
        except _core.ExoError as failure:
            slots[i] = failure
        except OSError as failure:
            # An unreadable reference file is this scenario's bad input, not the batch's.
            unreadable = _core.ConfigError(f"cannot read the reference: {failure}")
            unreadable.__cause__ = failure
            slots[i] = unreadable
    outs = _core.simulate_batch([job for _, job in in_core])
    for (i, _), out in zip(in_core, outs, strict=True):
        slots[i] = out if isinstance(out, _core.ExoError) else Result.from_arrays(scenarios[i], out)
    for i, sc in enumerate(scenarios):
        if slots[i] is None:
            try:
                slots[i] = simulate(sc)
            except _core.ExoError as failure:
                slots[i] = failure
    results = [r for r in slots if r is not None]
    first_error = next((i for i, r in enumerate(results) if isinstance(r, _core.ExoError)), None)
    if first_error is None or on_error == "return":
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
    new.__cause__ = exc.__cause__
    return new
