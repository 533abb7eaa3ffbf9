"""Performance indicators of the paper's Table 1, plus torque effort and chattering.

Pure NumPy. Every function takes time-last arrays, shape ``(..., N)`` (usually ``(2, N)``:
hip, knee), and reduces the last axis. With ``e(k) = q_ref(k) - q(k)`` over all ``N``
samples of a run (Section 4):

- ``RMSE = sqrt(mean(e(k)^2))``
- ``MAE  = mean(|e(k)|)``
- ``MTE  = max(|e(k)|)`` (maximum tracking error, :func:`max_error`)

so ``MAE <= RMSE <= MTE`` always. The paper sums over ``k = 1..N``; exoctl's samples are
``k = 0..N-1`` with ``e(0)`` the initial error, which is the knee maximum error of Table 1
(errata item 16). Two indicators the paper shows only as figures:

- peak torque ``max |u(k)|`` (N·m, Fig. 4)
- chattering ``mean |u(k) - u(k-1)|`` over ``k = 1..N-1`` (N·m per step)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exoctl._validate import config_error

__all__ = [
    "COLUMNS",
    "HEADS",
    "UNITS",
    "Row",
    "chattering",
    "format_table",
    "mae",
    "max_error",
    "peak_torque",
    "rmse",
    "summarize",
    "table",
]

Array = NDArray[np.float64]

#: Short column titles of :func:`format_table`, in the order of :meth:`Row.values`.
HEADS = (
    "hip RMSE",
    "hip MAE",
    "hip MTE",
    "knee RMSE",
    "knee MAE",
    "knee MTE",
    "hip |u|max",
    "knee |u|max",
    "hip chat",
    "knee chat",
)


class _RunLike(Protocol):
    """What :func:`summarize` needs of a run (:class:`exoctl.Result` has it)."""

    @property
    def e(self) -> Array: ...

    @property
    def tau(self) -> Array: ...

    @property
    def controller(self) -> str: ...


def _series(x: ArrayLike, name: str, min_samples: int = 1) -> Array:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0:
        raise config_error(f"{name} must have a time axis (last), got a scalar")
    if a.shape[-1] < min_samples:
        # ConfigError (a ValueError): a metric of no samples is a caller's mistake.
        raise config_error(
            f"{name} needs at least {min_samples} sample(s) on its last axis, got shape {a.shape}"
        )
    return a


def rmse(e: ArrayLike) -> Array:
    """Root-mean-square of `e` over the last (time) axis.

    Parameters
    ----------
    e : array_like, shape (..., N)
        Tracking error samples.

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    ConfigError
        (a ValueError) If `e` is a scalar or has no samples.

    Examples
    --------
    >>> rmse([[3.0, -4.0]])
    array([3.53553391])
    """
    a = _series(e, "e")
    # Scale by max|e| first so that squaring neither underflows (|e| < 1e-154 would give
    # RMSE 0 < MAE) nor overflows (a diverging run); non-finite input stays non-finite.
    peak = np.max(np.abs(a), axis=-1, keepdims=True)
    scale = np.where((peak > 0.0) & np.isfinite(peak), peak, 1.0)
    out: Array = scale[..., 0] * np.sqrt(np.mean((a / scale) ** 2, axis=-1))
    return out


def mae(e: ArrayLike) -> Array:
    """Mean absolute value of `e` over the last (time) axis.

    Parameters
    ----------
    e : array_like, shape (..., N)
        Tracking error samples.

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    ConfigError
        (a ValueError) If `e` is a scalar or has no samples.

    Examples
    --------
    >>> mae([[3.0, -4.0]])
    array([3.5])
    """
    out: Array = np.mean(np.abs(_series(e, "e")), axis=-1)
    return out


def max_error(e: ArrayLike) -> Array:
    """Maximum absolute value of `e` over the last (time) axis (Table 1's MTE).

    Parameters
    ----------
    e : array_like, shape (..., N)
        Tracking error samples.

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    ConfigError
        (a ValueError) If `e` is a scalar or has no samples.

    Examples
    --------
    >>> max_error([[3.0, -4.0]])
    array([4.])
    """
    out: Array = np.max(np.abs(_series(e, "e")), axis=-1)
    return out


def peak_torque(tau: ArrayLike) -> Array:
    """Largest absolute torque over the last (time) axis.

    Parameters
    ----------
    tau : array_like, shape (..., N)
        Control torque samples, N·m.

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    ConfigError
        (a ValueError) If `tau` is a scalar or has no samples.
    """
    out: Array = np.max(np.abs(_series(tau, "tau")), axis=-1)
    return out


def chattering(tau: ArrayLike) -> Array:
    """Mean absolute step-to-step torque change, ``mean |u(k) - u(k-1)|``, k = 1..N-1.

    Parameters
    ----------
    tau : array_like, shape (..., N)
        Control torque samples, N·m.

    Returns
    -------
    ndarray, shape (...)
        N·m per step.

    Raises
    ------
    ConfigError
        (a ValueError) If `tau` has fewer than 2 samples.

    Examples
    --------
    >>> chattering([[0.0, 1.0, -1.0]])
    array([1.5])
    """
    out: Array = np.mean(np.abs(np.diff(_series(tau, "tau", 2), axis=-1)), axis=-1)
    return out


@dataclass(frozen=True)
class Row:
    """The indicators of one run. Errors in rad, torques in N·m.

    Attributes
    ----------
    controller : str
        Row label (the controller name by default).
    hip_rmse, hip_mae, hip_max, knee_rmse, knee_mae, knee_max : float
        Table 1's RMSE, MAE and MTE per joint.
    hip_peak_torque, knee_peak_torque : float
        ``max |u|`` per joint.
    hip_chattering, knee_chattering : float
        ``mean |u(k) - u(k-1)|`` per joint.
    """

    controller: str
    hip_rmse: float
    hip_mae: float
    hip_max: float
    knee_rmse: float
    knee_mae: float
    knee_max: float
    hip_peak_torque: float
    knee_peak_torque: float
    hip_chattering: float
    knee_chattering: float

    def as_dict(self) -> dict[str, Any]:
        """Return the row as a dict, keys in :data:`COLUMNS` order."""
        return asdict(self)

    def values(self) -> tuple[float, ...]:
        """Return the numeric fields in :data:`COLUMNS` order (without ``controller``)."""
        return tuple(getattr(self, c) for c in COLUMNS[1:])


#: Field names of :class:`Row`, in order.
COLUMNS = tuple(f.name for f in fields(Row))

#: Units of the numeric :data:`COLUMNS`.
UNITS = {
    c: {"rmse": "rad", "mae": "rad", "max": "rad", "peak_torque": "N·m"}.get(
        c.split("_", 1)[1], "N·m per step"
    )
    for c in COLUMNS[1:]
}


def summarize(result: _RunLike, label: str | None = None) -> Row:
    """Compute every indicator of one run.

    Parameters
    ----------
    result : Result
        Anything with ``e`` and ``tau`` of shape (2, N), N >= 2, and ``controller``.
    label : str, optional
        Row label; defaults to ``result.controller``.

    Returns
    -------
    Row

    Raises
    ------
    ConfigError
        (a ValueError) If the arrays do not have shape (2, N) with N >= 2.
    """
    e = _series(result.e, "e", 0)
    if e.shape[-1] < 2:
        # Chattering is a difference of samples. A run that stopped at its first step has
        # no metrics: the CLI writes no row for it, and a partial row here would be NaN.
        raise config_error(
            f"a run of {e.shape[-1]} sample(s) has no metrics (they need 2); a run stopped "
            "before its second step has only its stop to report"
        )
    tau = _series(result.tau, "tau", 2)
    if e.ndim != 2 or e.shape[0] != 2 or tau.shape != e.shape:
        raise config_error(f"e and tau must both have shape (2, N), got {e.shape} and {tau.shape}")
    r, a, m = rmse(e), mae(e), max_error(e)
    p, c = peak_torque(tau), chattering(tau)
    return Row(
        controller=result.controller if label is None else label,
        hip_rmse=float(r[0]),
        hip_mae=float(a[0]),
        hip_max=float(m[0]),
        knee_rmse=float(r[1]),
        knee_mae=float(a[1]),
        knee_max=float(m[1]),
        hip_peak_torque=float(p[0]),
        knee_peak_torque=float(p[1]),
        hip_chattering=float(c[0]),
        knee_chattering=float(c[1]),
    )


def table(results: Mapping[str, _RunLike] | _RunLike) -> list[Row]:
    """One :class:`Row` per run.

    Parameters
    ----------
    results : mapping of str to Result, or one Result
        Runs keyed by row label (e.g. ``{"csmc": r1, "ftsmc": r2}``), in display order.

    Returns
    -------
    list of Row
    """
    if isinstance(results, Mapping):
        for label, r in results.items():
            _require_run(r, f"results[{label!r}]")
        return [summarize(r, label) for label, r in results.items()]
    _require_run(results, "results")
    return [summarize(results)]


def _require_run(run: object, where: str) -> None:
    # A failed slot of `simulate_batch(..., on_error="return")` is an exception, not a
    # run: say which slot, and how to keep its steps, instead of an AttributeError.
    if isinstance(run, BaseException):
        raise ValueError(
            f"{where} is a failed run ({type(run).__name__}: {str(run)[:120]}); "
            "use Result.from_arrays(scenario, err.partial) for the steps it kept"
        )


def _cell(x: float, width: int, digits: int) -> str:
    if math.isfinite(x) and x != 0.0 and abs(x) < 10.0 ** (1 - digits):
        return f"{x:>{width}.2e}"
    return f"{x:>{width}.{digits}f}"


def format_table(rows: Sequence[Row], *, digits: int = 4) -> str:
    """Format rows as an aligned text table: Table 1's errors, then torque indicators.

    Parameters
    ----------
    rows : sequence of Row
    digits : int
        Decimals shown; nonzero values below ``10**(1 - digits)`` use exponent notation,
        so that at least two significant digits show.

    Returns
    -------
    str
        Lines separated by newlines, no trailing newline.
    """
    label_w = max([len("controller"), *(len(r.controller) for r in rows)])
    w = max(digits + 4, 9)
    heads = HEADS
    w = max(w, *(len(h) for h in heads))
    lines = [
        f"{'':<{label_w}}  {'tracking error (rad)':^{6 * (w + 1) - 1}}  "
        f"{'torque (N·m) and chattering (N·m/step)':^{4 * (w + 1) - 1}}",
        f"{'controller':<{label_w}}  "
        + " ".join(f"{h:>{w}}" for h in heads[:6])
        + "  "
        + " ".join(f"{h:>{w}}" for h in heads[6:]),
    ]
    for r in rows:
        vals = r.values()
        lines.append(
            f"{r.controller:<{label_w}}  "
            + " ".join(_cell(x, w, digits) for x in vals[:6])
            + "  "
            + " ".join(_cell(x, w, digits) for x in vals[6:])
        )
    return "\n".join(line.rstrip() for line in lines)
