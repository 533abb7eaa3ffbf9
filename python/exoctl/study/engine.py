"""Runs of a study reduced to rows: the row schema and the one function that executes runs.

:func:`run_chunk` is the only place a study runs simulations. Today it calls
:func:`exoctl.simulate_batch` (the core's multi-core batch, traces kept for the chunk only)
and computes the indicators with :mod:`exoctl.metrics`; a metrics-only mode of the core
can replace its body without changing anything else, since every consumer reads
:data:`SCHEMA`.

Windows (``e = q_ref - q``, samples ``k = 0..N-1`` at ``t_k = k T``):

- ``*_rmse``, ``*_mae``, ``*_mte``: exoctl's window, every sample ``k = 0..N-1``
  (:mod:`exoctl.metrics`; ``e(0)`` is the initial error);
- ``*_rmse_paper`` ...: the paper's sums start at ``k = 1``; exoctl does not record
  ``x(N)``, so these use ``k = 1..N-1`` (the initial error left out);
- ``*_late_max``: ``max |e(k)|`` over ``t_k >= duration / 2`` (1.5 s of the paper's 3 s),
  after the initial error has decayed (the quantity of ``scripts/sweep_memory.py``'s rule).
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

from exoctl import metrics

__all__ = ["METRICS", "OUTCOMES", "SCHEMA", "Column", "execute", "row_metrics", "run_chunk"]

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


def _joint_columns() -> list[Column]:
    out = []
    per_joint = [
        ("rmse", "rad", "RMSE of q_ref - q over k = 0..N-1 (exoctl's window)"),
        ("mae", "rad", "mean |q_ref - q| over k = 0..N-1"),
        ("mte", "rad", "max |q_ref - q| over k = 0..N-1 (Table 1's MTE)"),
        ("rmse_paper", "rad", "RMSE over k = 1..N-1 (the paper's sum from k = 1; no e(0))"),
        ("mae_paper", "rad", "mean |e| over k = 1..N-1"),
        ("mte_paper", "rad", "max |e| over k = 1..N-1"),
        ("late_max", "rad", "max |e| over t >= duration / 2"),
        ("peak_tau", "N·m", "max |tau(k)|"),
        ("peak_dtau", "N·m/s", "max |tau(k) - tau(k-1)| / T"),
        ("chattering", "N·m per step", "mean |tau(k) - tau(k-1)| over k = 1..N-1"),
        ("energy", "J", "actuator energy sum_k |tau(k) qd(k)| T (ZOH torque, step-start speed)"),
    ]
    for joint in ("hip", "knee"):
        for key, unit, text in per_joint:
            out.append(Column(f"{joint}_{key}", unit, f"{joint}: {text}"))
    return out


#: The metric columns, in table order (NaN for a run whose outcome is not ``ok``).
METRIC_COLUMNS: tuple[Column, ...] = (
    *_joint_columns(),
    Column(
        "saturated",
        "1",
        "fraction of steps with a joint at its torque or torque-rate limit (0 without limits)",
    ),
)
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


def _saturated(tau: np.ndarray, dt: float, limits: Any) -> float:
    hit = np.zeros(tau.shape[1], dtype=bool)
    # The recorded torque is the delivered one; at a limit it equals the limit exactly,
    # up to the rounding of the rate limit's tau(k-1) + max_rate * T.
    if limits.max_torque is not None:
        cap = np.asarray(limits.max_torque)[:, None]
        hit |= np.any(np.abs(tau) >= cap * (1.0 - 1e-12), axis=0)
    if limits.max_rate is not None:
        cap = np.asarray(limits.max_rate)[:, None] * dt
        hit[1:] |= np.any(np.abs(np.diff(tau, axis=1)) >= cap * (1.0 - 1e-9), axis=0)
    return float(np.mean(hit))


def row_metrics(result: Any) -> dict[str, Any]:
    """The metric columns of one finished run.

    Parameters
    ----------
    result : exoctl.Result
        Needs N >= 2 samples.

    Returns
    -------
    dict
        :data:`METRICS` keys, ``outcome = "ok"``.
    """
    sc = result.scenario
    e, tau, dt = result.e, result.tau, sc.dt
    n = e.shape[1]
    late = e[:, math.ceil(n / 2) :]
    cols = {
        "rmse": metrics.rmse(e),
        "mae": metrics.mae(e),
        "mte": metrics.max_error(e),
        "rmse_paper": metrics.rmse(e[:, 1:]),
        "mae_paper": metrics.mae(e[:, 1:]),
        "mte_paper": metrics.max_error(e[:, 1:]),
        "late_max": metrics.max_error(late),
        "peak_tau": metrics.peak_torque(tau),
        "peak_dtau": np.max(np.abs(np.diff(tau, axis=1)), axis=1) / dt,
        "chattering": metrics.chattering(tau),
        "energy": np.sum(np.abs(tau * result.qd), axis=1) * dt,
    }
    row: dict[str, Any] = {}
    for j, joint in enumerate(("hip", "knee")):
        for key, values in cols.items():
            row[f"{joint}_{key}"] = float(values[j])
    row["saturated"] = _saturated(tau, dt, sc.limits)
    row.update(outcome="ok", stop_step=-1, error="")
    return row


def run_chunk(scenarios: Sequence[Any]) -> list[dict[str, Any]]:
    """Run scenarios and reduce each to its row of :data:`RUN_COLUMNS`.

    The only function of the study layer that simulates. Memory is that of one chunk's
    traces (about 340 KB per 3 s run), freed when it returns.

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    list of dict
        One row per scenario, in order; a failed run has NaN metrics, its outcome, step
        and message.
    """
    from exoctl import _core
    from exoctl.simulation import simulate_batch

    rows = []
    for out in simulate_batch(list(scenarios), on_error="return"):
        if isinstance(out, _core.DivergenceError):
            rows.append(_nan_row("diverged", int(out.step), str(out)))
        elif isinstance(out, _core.JointLimitError):
            rows.append(_nan_row("joint_limit", int(out.step), str(out)))
        elif isinstance(out, _core.ExoError):
            rows.append(_nan_row("config_error", -1, str(out)))
        else:
            rows.append(row_metrics(out))
    return rows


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
