"""Gait reference trajectories: file loaders and a periodic Fourier-series fit.

The controllers need the desired joint angles *and* velocities at every control step
(every 1 ms in the paper), while gait data come as joint angles sampled at 60 Hz. exoctl
fits one stride with a truncated Fourier series, which is periodic by construction (the
3 s run covers about 2.4 strides), smooth, and has exact analytic derivatives:

    q_j(t) = a_j0 + sum_{h=1..H} [a_jh cos(h w t) + b_jh sin(h w t)],   w = 2 pi / P.

Joint convention (the same everywhere in exoctl): ``q[0]`` is hip flexion (positive in
flexion, thigh relative to the pelvis) and ``q[1]`` is the knee angle of the shank relative
to the thigh, **negative in flexion** (OpenSim's ``knee_angle_r``). Angles are in radians.

The bundled stride (:func:`load_bundled`) is one right-leg gait cycle of OpenSim's
subject01; see ``exoctl/data/README.md`` for its source and licence. Its last row is the
heel strike that starts the next cycle, so :func:`fit_cycle` drops it (``closed=True``) and
uses the period ``spacing x kept rows`` = 74/60 s.

:data:`DEFAULT_HARMONICS` was chosen with ``scripts/fit_reference.py``; see its docstring.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exoctl._validate import config_error, integer, readonly

__all__ = [
    "BUNDLED_CSV",
    "DEFAULT_HARMONICS",
    "FourierSeries",
    "GaitSamples",
    "cycle_period",
    "fit_cycle",
    "fit_fourier",
    "load",
    "load_bundled",
    "load_csv",
    "load_mot",
]

#: Harmonics of the default reference fit, chosen with ``scripts/fit_reference.py``: the
#: smallest count whose leave-one-out RMS error is within 10 % of its minimum over 1..20
#: harmonics at both joints. Max residual at the samples 0.30 deg (hip), 0.21 deg (knee);
#: RMS 0.09 / 0.08 deg. More harmonics lower the in-sample residual but not the
#: leave-one-out error (< 3 % better, then worse), i.e. they fit noise.
DEFAULT_HARMONICS = 12

#: File name of the bundled stride inside the package's ``data`` directory.
BUNDLED_CSV = "healthy_gait_hip_knee.csv"

_CSV_COLUMNS = ("time_s", "hip_flexion_rad", "knee_flexion_rad")
_MOT_HIP = "hip_flexion_r"
_MOT_KNEE = "knee_angle_r"
# Relative tolerance on the sample spacing when deriving a period from the data; the
# bundled CSV stores time with 6 decimals, so its spacing varies by about 6e-5 relative.
_UNIFORM_RTOL = 1e-3


Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GaitSamples:
    """Joint angles sampled in time, in the exoctl joint convention.

    Arrays are stored as read-only float64 views.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times in seconds, strictly increasing.
    q : ndarray, shape (2, n)
        ``q[0]`` hip flexion, ``q[1]`` knee angle (negative in flexion), radians.
    source : str
        Where the samples came from (file name), for messages and plots.
    """

    t: Array
    q: Array
    source: str

    def __post_init__(self) -> None:
        t, q = _check_samples(self.t, self.q, self.source)
        object.__setattr__(self, "t", readonly(t))
        object.__setattr__(self, "q", readonly(q))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def window(self, start: float, stop: float) -> GaitSamples:
        """Return the samples with ``start <= t <= stop``.

        Both ends are widened by a quarter of the median sample spacing, so times copied
        with rounding (e.g. 0.616667 for 37/60 s) still select the intended samples.

        Parameters
        ----------
        start, stop : float
            Window ends in seconds, ``start < stop``.

        Returns
        -------
        GaitSamples

        Raises
        ------
        ConfigError
            If the window is empty, reversed or not finite.
        """
        if not (math.isfinite(start) and math.isfinite(stop) and start < stop):
            raise config_error(
                f"{self.source}: reference window must be finite with start < stop, "
                f"got ({start!r}, {stop!r})"
            )
        pad = 0.25 * float(np.median(np.diff(self.t))) if len(self) > 1 else 0.0
        keep = (self.t >= start - pad) & (self.t <= stop + pad)
        if np.count_nonzero(keep) < 2:
            raise config_error(
                f"{self.source}: reference window ({start!r}, {stop!r}) holds fewer than "
                f"2 samples (data cover {self.t[0]:.6g}..{self.t[-1]:.6g} s)"
            )
        return GaitSamples(self.t[keep], self.q[:, keep], f"{self.source}[{start}:{stop}]")


def _check_samples(t: ArrayLike, q: ArrayLike, source: str) -> tuple[Array, Array]:
    t_arr = np.ascontiguousarray(t, dtype=np.float64)
    q_arr = np.ascontiguousarray(q, dtype=np.float64)
    if t_arr.ndim != 1:
        raise config_error(f"{source}: time must be 1-D, got shape {t_arr.shape}")
    if q_arr.shape != (2, t_arr.shape[0]):
        raise config_error(
            f"{source}: angles must have shape (2, {t_arr.shape[0]}), got {q_arr.shape}"
        )
    if t_arr.shape[0] < 2:
        raise config_error(f"{source}: need at least 2 samples, got {t_arr.shape[0]}")
    if not np.all(np.isfinite(t_arr)):
        raise config_error(f"{source}: time has non-finite values")
    bad = np.flatnonzero(np.diff(t_arr) <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise config_error(
            f"{source}: time must be strictly increasing; sample {i + 1} "
            f"(t = {float(t_arr[i + 1])!r}) does not follow sample {i} (t = {float(t_arr[i])!r})"
        )
    if not np.all(np.isfinite(q_arr)):
        j, i = (int(v) for v in np.argwhere(~np.isfinite(q_arr))[0])
        joint = ("hip", "knee")[j]
        raise config_error(f"{source}: {joint} angle at sample {i} is not finite")
    return t_arr, q_arr


# --------------------------------------------------------------------------- loaders


def load_csv(path: str | Path) -> GaitSamples:
    """Load a CSV file with columns ``time_s, hip_flexion_rad, knee_flexion_rad``.

    This is the format of the bundled stride: angles in radians, knee **flexion**
    positive. The knee is converted to exoctl's convention, ``q2 = -knee_flexion``.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        If the header differs, a value does not parse, or the samples are invalid
        (see :class:`GaitSamples`).
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    return _parse_csv(path.read_text(encoding="utf-8"), str(path))


def load_bundled() -> GaitSamples:
    """Load the bundled stride of OpenSim's subject01 (75 rows, 60 Hz, radians).

    Returns
    -------
    GaitSamples
        All 75 rows, including the last one (the next heel strike).
    """
    text = (
        resources.files("exoctl").joinpath("data").joinpath(BUNDLED_CSV).read_text(encoding="utf-8")
    )
    return _parse_csv(text, BUNDLED_CSV)


def _parse_csv(text: str, source: str) -> GaitSamples:
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None or tuple(c.strip() for c in header) != _CSV_COLUMNS:
        raise config_error(
            f"{source}: line 1: expected the header {','.join(_CSV_COLUMNS)}, got "
            f"{','.join(header) if header else 'an empty file'}"
        )
    rows: list[tuple[float, float, float]] = []
    for row in reader:
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 3:
            raise config_error(f"{source}: line {line}: expected 3 values, got {len(row)}")
        try:
            t, hip, knee = (float(c) for c in row)
        except ValueError as exc:
            raise config_error(f"{source}: line {line}: {exc}") from None
        rows.append((t, hip, knee))
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    q = np.vstack([data[:, 1], -data[:, 2]])
    return GaitSamples(data[:, 0], q, source)


def load_mot(
    path: str | Path,
    *,
    window: tuple[float, float] | None = None,
) -> GaitSamples:
    """Load an OpenSim motion/storage file (``.mot``, ``.sto``) with the right leg's angles.

    The header's ``inDegrees=yes|no`` line decides the units; the columns used are
    ``time``, ``hip_flexion_r`` and ``knee_angle_r``. OpenSim's ``knee_angle_r`` is
    negative in flexion, which is exoctl's ``q2`` already, so only units are converted.

    Parameters
    ----------
    path : str or Path
        The motion file.
    window : (float, float), optional
        Keep only samples with ``start <= t <= stop`` (see :meth:`GaitSamples.window`),
        e.g. one stride out of a longer trial.

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        If the header has no ``endheader`` or no ``inDegrees`` line, a column is
        missing, a row does not parse, or the samples are invalid.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    samples = _parse_mot(path.read_text(encoding="utf-8"), str(path))
    return samples if window is None else samples.window(*window)


def _parse_mot(text: str, source: str) -> GaitSamples:
    lines = text.splitlines()
    in_degrees: bool | None = None
    end = None
    for n, raw in enumerate(lines):
        line = raw.strip()
        if line.lower() == "endheader":
            end = n
            break
        key, sep, value = line.partition("=")
        if sep and key.strip().lower() == "indegrees":
            flag = value.strip().lower()
            if flag not in ("yes", "no"):
                raise config_error(
                    f"{source}: line {n + 1}: inDegrees must be 'yes' or 'no', got {value!r}"
                )
            in_degrees = flag == "yes"
    if end is None:
        raise config_error(f"{source}: no 'endheader' line; not an OpenSim .mot/.sto file")
    if in_degrees is None:
        raise config_error(
            f"{source}: the header has no inDegrees=yes/no line, so the units are unknown"
        )
    if end + 1 >= len(lines):
        raise config_error(f"{source}: no column labels after 'endheader'")
    labels = lines[end + 1].split()
    columns = []
    for name in ("time", _MOT_HIP, _MOT_KNEE):
        if name not in labels:
            raise config_error(
                f"{source}: line {end + 2}: missing column {name!r} (columns: {', '.join(labels)})"
            )
        columns.append(labels.index(name))
    rows: list[list[float]] = []
    for n in range(end + 2, len(lines)):
        fields = lines[n].split()
        if not fields:
            continue
        if len(fields) != len(labels):
            raise config_error(
                f"{source}: line {n + 1}: expected {len(labels)} values, got {len(fields)}"
            )
        try:
            rows.append([float(fields[c]) for c in columns])
        except ValueError as exc:
            raise config_error(f"{source}: line {n + 1}: {exc}") from None
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    q = data[:, 1:].T
    if in_degrees:
        q = np.deg2rad(q)
    return GaitSamples(data[:, 0], q, source)


def load(
    path: str | Path | None = None, *, window: tuple[float, float] | None = None
) -> GaitSamples:
    """Load gait samples from a file, choosing the loader by file extension.

    Parameters
    ----------
    path : str or Path, optional
        ``.csv`` (see :func:`load_csv`), ``.mot`` or ``.sto`` (see :func:`load_mot`).
        ``None`` loads the bundled stride.
    window : (float, float), optional
        Keep only samples in this time window (see :meth:`GaitSamples.window`).

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        For an unknown extension or invalid file contents.
    OSError
        If the file cannot be read.
    """
    if path is None:
        samples = load_bundled()
    else:
        suffix = Path(path).suffix.lower()
        if suffix == ".csv":
            samples = load_csv(path)
        elif suffix in (".mot", ".sto"):
            samples = load_mot(path)
        else:
            raise config_error(
                f"{path}: unknown reference file type {suffix!r}; expected .csv, .mot or .sto"
            )
    return samples if window is None else samples.window(*window)


# --------------------------------------------------------------------------- Fourier fit


@dataclass(frozen=True, eq=False)
class FourierSeries:
    """A periodic trajectory ``q(t)`` for both joints as a truncated Fourier series.

    Attributes
    ----------
    period : float
        Period ``P`` in seconds.
    mean : ndarray, shape (2,)
        Constant terms ``a_j0``.
    cos, sin : ndarray, shape (2, H)
        Coefficients ``a_jh`` and ``b_jh`` of ``cos(h w t)`` and ``sin(h w t)``,
        ``h = 1..H``, ``w = 2 pi / P``.
    """

    period: float
    mean: Array
    cos: Array
    sin: Array

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise config_error(f"Fourier period must be finite and > 0, got {self.period!r}")
        mean = np.ascontiguousarray(self.mean, dtype=np.float64)
        a = np.ascontiguousarray(self.cos, dtype=np.float64)
        b = np.ascontiguousarray(self.sin, dtype=np.float64)
        if mean.shape != (2,) or a.ndim != 2 or a.shape[0] != 2 or b.shape != a.shape:
            raise config_error(
                "Fourier coefficients must have shapes mean (2,), cos (2, H), sin (2, H); "
                f"got {mean.shape}, {a.shape}, {b.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise config_error("Fourier coefficients must be finite")
        for name, arr in (("mean", mean), ("cos", a), ("sin", b)):
            object.__setattr__(self, name, readonly(arr))

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``H``."""
        return int(self.cos.shape[1])

    @property
    def omega(self) -> float:
        """Fundamental angular frequency ``2 pi / P`` in rad/s."""
        return 2.0 * math.pi / self.period

    def derivative(self, t: ArrayLike, order: int = 0) -> Array:
        """Evaluate the `order`-th time derivative of ``q`` at times `t`.

        Parameters
        ----------
        t : array_like, shape (n,) or scalar
            Times in seconds (any real values; the series is periodic).
        order : int
            0 for position (rad), 1 for velocity (rad/s), 2 for acceleration (rad/s^2),
            and so on; the derivatives are analytic.

        Returns
        -------
        ndarray, shape (2, n)
            Time-last, C-contiguous float64.

        Raises
        ------
        ConfigError
            If `order` is negative or `t` is not 1-D / finite.
        """
        order = integer("order", order, minimum=0)
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise config_error("evaluation times must be a finite scalar or 1-D array")
        w = np.arange(1, self.harmonics + 1, dtype=np.float64) * self.omega  # (H,)
        phase = np.outer(w, tt)  # (H, n)
        cos_p, sin_p = np.cos(phase), np.sin(phase)
        # d^r/dt^r [a cos(wt) + b sin(wt)] = w^r [a c_r(wt) + b s_r(wt)], where (c_r, s_r)
        # cycles through (cos, sin), (-sin, cos), (-cos, -sin), (sin, -cos) with period 4.
        c_r, s_r = (cos_p, sin_p) if order % 2 == 0 else (-sin_p, cos_p)
        scale = (1.0 if order % 4 < 2 else -1.0) * w**order  # (H,)
        out = (self.cos * scale) @ c_r + (self.sin * scale) @ s_r
        if order == 0:
            out += self.mean[:, None]
        return np.ascontiguousarray(out)

    def position(self, t: ArrayLike) -> Array:
        """Joint angles ``q(t)``, shape (2, n), rad. See :meth:`derivative`."""
        return self.derivative(t, 0)

    def velocity(self, t: ArrayLike) -> Array:
        """Joint velocities ``dq/dt``, shape (2, n), rad/s. See :meth:`derivative`."""
        return self.derivative(t, 1)

    def acceleration(self, t: ArrayLike) -> Array:
        """Joint accelerations ``d2q/dt2``, shape (2, n), rad/s^2. See :meth:`derivative`."""
        return self.derivative(t, 2)


def fit_fourier(
    t: ArrayLike,
    q: ArrayLike,
    *,
    harmonics: int,
    period: float,
) -> FourierSeries:
    """Least-squares fit of a Fourier series with `harmonics` harmonics and given period.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, strictly increasing and finite.
    q : array_like, shape (2, n)
        Joint angles at those times.
    harmonics : int
        Number of harmonics ``H >= 0``; the fit has ``2H + 1`` coefficients per joint.
    period : float
        Period ``P > 0`` in seconds.

    Returns
    -------
    FourierSeries

    Raises
    ------
    ConfigError
        If the inputs are invalid, there are fewer than ``2H + 1`` samples, or the
        samples do not determine the coefficients (e.g. repeated phases).
    """
    t_arr, q_arr = _check_samples(t, q, "reference samples")
    harmonics = integer("harmonics", harmonics, minimum=0)
    if isinstance(period, bool) or not (math.isfinite(period) and period > 0.0):
        raise config_error(f"reference period must be finite and > 0, got {period!r}")
    n = t_arr.shape[0]
    unknowns = 2 * harmonics + 1
    if n < unknowns:
        raise config_error(f"{harmonics} harmonics need at least {unknowns} samples, got {n}")
    phase = np.outer(t_arr, np.arange(1, harmonics + 1) * (2.0 * math.pi / period))
    design = np.hstack([np.ones((n, 1)), np.cos(phase), np.sin(phase)])
    coef, _, rank, _ = np.linalg.lstsq(design, q_arr.T, rcond=None)
    if rank < unknowns:
        raise config_error(
            f"the samples do not determine {harmonics} harmonics with period {period!r} s "
            f"(rank {rank} < {unknowns}): too few distinct phases"
        )
    return FourierSeries(
        period=float(period),
        mean=coef[0],
        cos=coef[1 : harmonics + 1].T,
        sin=coef[harmonics + 1 :].T,
    )


def cycle_period(samples: GaitSamples, *, closed: bool = True) -> tuple[GaitSamples, float]:
    """Return one cycle's distinct samples and its period, derived from the sample times.

    Parameters
    ----------
    samples : GaitSamples
        Uniformly sampled stride.
    closed : bool
        ``True`` if the last sample is the first sample of the next cycle (as in the
        bundled stride, whose last row is the next heel strike): it is dropped.

    Returns
    -------
    cycle : GaitSamples
        The kept samples.
    period : float
        ``spacing x number of kept samples``, with the mean sample spacing.

    Raises
    ------
    ConfigError
        If the samples are not uniformly spaced (relative spread > 1e-3), or too few.
    """
    dt = np.diff(samples.t)
    spacing = float((samples.t[-1] - samples.t[0]) / (len(samples) - 1))
    spread = float(np.max(np.abs(dt - spacing))) / spacing
    if spread > _UNIFORM_RTOL:
        raise config_error(
            f"{samples.source}: samples are not uniformly spaced (spacing varies by "
            f"{spread:.2%}), so the period cannot be derived from them"
        )
    kept = GaitSamples(samples.t[:-1], samples.q[:, :-1], samples.source) if closed else samples
    return kept, spacing * len(kept)


def fit_cycle(
    samples: GaitSamples,
    harmonics: int = DEFAULT_HARMONICS,
    *,
    closed: bool = True,
) -> FourierSeries:
    """Fit one uniformly sampled gait cycle with a periodic Fourier series.

    Parameters
    ----------
    samples : GaitSamples
        One stride, uniformly sampled (e.g. :func:`load_bundled`).
    harmonics : int
        Number of harmonics (default :data:`DEFAULT_HARMONICS`).
    closed : bool
        ``True`` if the last sample repeats the cycle start (next heel strike); it is
        dropped and the period is ``spacing x kept samples``. See :func:`cycle_period`.

    Returns
    -------
    FourierSeries
        Time is shifted so that the series' ``t = 0`` is the first sample.

    Raises
    ------
    ConfigError
        As :func:`cycle_period` and :func:`fit_fourier`.
    """
    cycle, period = cycle_period(samples, closed=closed)
    return fit_fourier(cycle.t - cycle.t[0], cycle.q, harmonics=harmonics, period=period)
