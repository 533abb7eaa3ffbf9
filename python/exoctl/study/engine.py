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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exoctl import _core

__all__ = ["METRICS", "OUTCOMES", "SCHEMA", "Column", "execute", "run_chunk"]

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
    Column("scenario_hash", "", "SHA-256 of the run's resolved scenario, canonical TOML", "string"),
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


def run_chunk(scenarios: Sequence[Any]) -> list[dict[str, Any]]:
    """Run scenarios in the core's metrics mode and reduce each to its row of
    :data:`RUN_COLUMNS`.

    The only function of the study layer that simulates. Runs on core plants go to
    ``_core.summarize_batch`` (every core, GIL released); runs on Python plants (OpenSim)
    go one after another through ``_core.summarize`` with their plant object. No trace
    is kept: memory is a few hundred bytes per run besides the scenarios.

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    list of dict
        One row per scenario, in order; a failed run has NaN metrics, its outcome, step
        and message.
    """
    from exoctl import plants
    from exoctl.simulation import job_for

    rows: list[dict[str, Any] | None] = [None] * len(scenarios)
    in_core: list[tuple[int, Any]] = []
    for i, sc in enumerate(scenarios):
        try:
            job = job_for(sc)
            entry = plants.get(sc.plant)
            if entry.in_core:
                in_core.append((i, job))
            else:
                out = _core.summarize(job, plant=entry.build(sc))
                rows[i] = _metric_row(
                    out["metrics"], out["outcome"], out["stop_step"], out["error"]
                )
        except _core.ExoError as exc:
            rows[i] = _nan_row("config_error", -1, str(exc))
        except OSError as exc:
            rows[i] = _nan_row("config_error", -1, f"cannot read the reference: {exc}")
    batch = _core.summarize_batch([job for _, job in in_core])
    steps = batch["stop_step"].tolist()
    for n, (i, _) in enumerate(in_core):
        rows[i] = _metric_row(batch["metrics"][n], batch["outcome"][n], steps[n], batch["error"][n])
    return [r for r in rows if r is not None]


def node_id() -> str:
    """Where a chunk ran: the Ray node id inside a Ray worker, else ``local:HOST:PID``."""
    ray = sys.modules.get("ray")  # never imported here: importing ray takes seconds
    if ray is not None and ray.is_initialized():
        return str(ray.get_runtime_context().get_node_id())
    return f"local:{socket.gethostname()}:{os.getpid()}"


def execute(docs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Build each scenario document and run the buildable ones through :func:`run_chunk`.

    The unit of work of every backend (a Ray task calls this in its worker).

    Parameters
    ----------
    docs : sequence of mapping
        :meth:`exoctl.Scenario.to_dict` documents (reference paths absolute).

    Returns
    -------
    dict
        ``rows`` (one per document, :data:`RUN_COLUMNS`), ``node`` (:func:`node_id`),
        ``wall_time`` (s, the whole chunk).
    """
    import time

    from exoctl import _core
    from exoctl.scenario import Scenario

    start = time.perf_counter()
    rows: list[dict[str, Any] | None] = [None] * len(docs)
    built, where = [], []
    for i, doc in enumerate(docs):
        try:
            built.append(Scenario.from_dict(doc, source="scenario"))
            where.append(i)
        except _core.ConfigError as exc:
            rows[i] = _nan_row("config_error", -1, str(exc))
    for i, row in zip(where, run_chunk(built), strict=True):
        rows[i] = row
    return {
        "rows": rows,
        "node": node_id(),
        "wall_time": time.perf_counter() - start,
    }
