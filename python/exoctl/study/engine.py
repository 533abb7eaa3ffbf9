"""Runs of a study reduced to rows: the row schema and the one function that executes runs.

:func:`run_chunk` is the only place a study runs simulations: the core's batch in metrics
mode (``exoctl._core.summarize_batch``), which reduces each run to its row as it runs and
keeps no trace, so a chunk's memory does not grow with the runs' length. The metric
columns, their units and their windows are defined once, in the core
(``exo_core::summary``); :data:`METRIC_COLUMNS` reads them from ``_core.METRIC_COLUMNS``.

Windows (``e = q_ref - q``, samples ``k = 0..N-1`` at ``t_k = k T``):

- ``*_rmse``, ``*_mae``, ``*_mte``: exoctl's window, every sample ``k = 0..N-1``
  (as :mod:`exoctl.metrics` computes them on a trace; ``e(0)`` is the initial error);
- ``*_rmse_paper`` ...: the paper's sums start at ``k = 1``; exoctl does not record
  ``x(N)``, so these use ``k = 1..N-1`` (the initial error left out);
- ``*_late_max``: ``max |e(k)|`` over ``t_k >= duration / 2`` (1.5 s of the paper's 3 s),
  after the initial error has decayed (the quantity of ``scripts/sweep_memory.py``'s rule);
- ``saturated``: the fraction of steps at which a joint's delivered torque is at its
  torque limit (to 1e-12 relative) or its change at the rate limit (to 1e-9).

They agree with :mod:`exoctl.metrics` on the run's trace to about 1e-15 relative (the sums
are accumulated in another order); ``tests/test_summary.py`` checks 1e-12.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exoctl import _core

__all__ = [
    "METRICS",
    "OUTCOMES",
    "SCHEMA",
    "Column",
    "Prepared",
    "execute",
    "finish",
    "prepare",
    "run_chunk",
]

#: ``outcome`` values: the run finished, produced non-finite numbers, left its joint
#: range (stopped safely), or its scenario does not build.
OUTCOMES = ("ok", "diverged", "joint_limit", "config_error")


@dataclass(frozen=True)
class Column:
    """One column of the results table.

    Attributes
    ----------
    name : str
    unit : str
        SI unit, ``"1"`` for a ratio, ``""`` for labels.
    description : str
    dtype : {"float64", "int64", "string"}
    """

    name: str
    unit: str
    description: str
    dtype: str = "float64"


#: The metric columns, in table order (NaN for a run whose outcome is not ``ok``): the
#: core's list, ``(name, unit, description)`` each.
METRIC_COLUMNS: tuple[Column, ...] = tuple(Column(*c) for c in _core.METRIC_COLUMNS)
#: Metric names.
METRICS = tuple(c.name for c in METRIC_COLUMNS)

#: Every column :func:`run_chunk` returns, metrics then the outcome.
RUN_COLUMNS: tuple[Column, ...] = (
    *METRIC_COLUMNS,
    Column("outcome", "", "ok | diverged | joint_limit | config_error", "string"),
    Column("stop_step", "1", "step at which a failed run stopped; -1 if it did not", "int64"),
    Column("error", "", "the failure's message ('' for ok)", "string"),
)

#: The whole row, in table order; factor columns (named by field path) go after ``run``.
SCHEMA: tuple[Column, ...] = (
    Column("run", "1", "run number in the study's design order", "int64"),
    # -- factor columns are inserted here, one per field path, then:
    Column("replicate", "1", "replicate number (0 without a replicates factor)", "int64"),
    Column("sample", "1", "draw (design point) index within the replicate", "int64"),
    Column("seed", "1", "the study's seed (draws: SeedSequence(seed, spawn_key=...))", "int64"),
    *RUN_COLUMNS,
    Column("scenario_hash", "", "SHA-256 of the run's resolved scenario, canonical JSON", "string"),
    Column("exoctl_version", "", "exoctl version that computed the row", "string"),
    Column("wall_time", "s", "the chunk's wall time / its runs (amortised per run)"),
)


def _nan_row(outcome: str, stop_step: int, error: str) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(METRICS, math.nan)
    row.update(outcome=outcome, stop_step=stop_step, error=error)
    return row


def _metric_row(metrics: np.ndarray, outcome: str, stop_step: int, error: str) -> dict[str, Any]:
    if outcome == "ok":
        row: dict[str, Any] = dict(zip(METRICS, metrics.tolist(), strict=True))
        row.update(outcome=outcome, stop_step=-1, error="")
        return row
    if outcome not in OUTCOMES:  # the core's "error": the run could not start
        return _nan_row("config_error", -1, error)
    return _nan_row(outcome, stop_step, error)


class Prepared:
    """A chunk made ready to run: its scenarios' jobs built (the Python half of a chunk).

    Attributes
    ----------
    rows : list of dict or None
        One slot per run; filled already for a run that could not be built.
    in_core : list of (int, Job)
        Slots and jobs of runs on core plants (one ``summarize_batch``).
    in_python : list of (int, Job, Scenario)
        Runs on Python plants (OpenSim), run one after another.
    seconds : float
        Wall time spent preparing.
    """

    def __init__(self, n: int) -> None:
        self.rows: list[dict[str, Any] | None] = [None] * n
        self.in_core: list[tuple[int, Any]] = []
        self.in_python: list[tuple[int, Any, Any]] = []
        self.seconds = 0.0

    def add(self, i: int, scenario: Any) -> None:
        """Make slot `i`'s job from `scenario` (or its config_error row)."""
        from exoctl import plants
        from exoctl.simulation import job_for

        try:
            job = job_for(scenario)
            if plants.get(scenario.plant).in_core:
                self.in_core.append((i, job))
            else:
                self.in_python.append((i, job, scenario))
        except _core.ExoError as exc:
            self.rows[i] = _nan_row("config_error", -1, str(exc))
        except OSError as exc:
            self.rows[i] = _nan_row("config_error", -1, f"cannot read the reference: {exc}")

    def run(self) -> list[dict[str, Any]]:
        """Run the jobs in the core's metrics mode; every slot's row, in order."""
        from exoctl import plants

        rows = self.rows
        for i, job, sc in self.in_python:
            try:
                out = _core.summarize(job, plant=plants.get(sc.plant).build(sc))
            except _core.ExoError as exc:
                rows[i] = _nan_row("config_error", -1, str(exc))
            else:
                rows[i] = _metric_row(
                    out["metrics"], out["outcome"], out["stop_step"], out["error"]
                )
        batch = _core.summarize_batch([job for _, job in self.in_core])
        steps = batch["stop_step"].tolist()
        for n, (i, _) in enumerate(self.in_core):
            rows[i] = _metric_row(
                batch["metrics"][n], batch["outcome"][n], steps[n], batch["error"][n]
            )
        return [r for r in rows if r is not None]


def run_chunk(scenarios: Sequence[Any]) -> list[dict[str, Any]]:
    """Run scenarios in the core's metrics mode and reduce each to its row of
    :data:`RUN_COLUMNS`.

    The only function of the study layer that simulates (with :class:`Prepared`, its two
    halves). Runs on core plants go to ``_core.summarize_batch`` (every core, GIL
    released); runs on Python plants (OpenSim) go one after another through
    ``_core.summarize`` with their plant object. No trace is kept: memory is a few
    hundred bytes per run besides the scenarios.

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    list of dict
        One row per scenario, in order; a failed run has NaN metrics, its outcome, step
        and message.
    """
    prepared = Prepared(len(scenarios))
    for i, sc in enumerate(scenarios):
        prepared.add(i, sc)
    return prepared.run()


def node_id() -> str:
    """Where a chunk ran: the Ray node id inside a Ray worker, else ``local:HOST:PID``."""
    ray = sys.modules.get("ray")  # never imported here: importing ray takes seconds
    if ray is not None and ray.is_initialized():
        return str(ray.get_runtime_context().get_node_id())
    return f"local:{socket.gethostname()}:{os.getpid()}"


def prepare(docs: Sequence[Mapping[str, Any]]) -> Prepared:
    """Build each scenario document and its job: the first half of :func:`execute`.

    Pure Python, so a local study prepares the next chunk in a thread while the core runs
    this one with the GIL released.
    """
    from exoctl.scenario import Scenario

    start = time.perf_counter()
    prepared = Prepared(len(docs))
    for i, doc in enumerate(docs):
        try:
            sc = Scenario.from_dict(doc, source="scenario")
        except _core.ConfigError as exc:
            prepared.rows[i] = _nan_row("config_error", -1, str(exc))
        else:
            prepared.add(i, sc)
    prepared.seconds = time.perf_counter() - start
    return prepared


def finish(prepared: Prepared) -> dict[str, Any]:
    """Run a prepared chunk: the second half of :func:`execute`, same result."""
    start = time.perf_counter()
    rows = prepared.run()
    return {
        "rows": rows,
        "node": node_id(),
        "wall_time": prepared.seconds + time.perf_counter() - start,
    }


def execute(docs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Build each scenario document and run the buildable ones in the core's metrics mode.

    The unit of work of every backend (a Ray task calls this in its worker):
    ``finish(prepare(docs))``.

    Parameters
    ----------
    docs : sequence of mapping
        :meth:`exoctl.Scenario.to_dict` documents (reference paths absolute).

    Returns
    -------
    dict
        ``rows`` (one per document, :data:`RUN_COLUMNS`), ``node`` (:func:`node_id`),
        ``wall_time`` (s, the whole chunk: preparing and running).
    """
    return finish(prepare(docs))
