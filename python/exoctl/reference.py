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

Files are read with :func:`exoctl._io.read_text` (regular files only, at most
:data:`exoctl._io.MAX_REFERENCE_BYTES`, UTF-8 with or without a byte-order mark). Every
loader takes ``units`` (``"rad"`` or ``"deg"``; default: what the file says), ``columns``
(the names of the time, hip and knee columns) and, for ``.mot``/``.sto``, ``side``
(``"r"`` or ``"l"``: OpenSim's ``hip_flexion_l``/``knee_angle_l``).

A reference that is surely wrong is refused before it is fitted (:func:`check_plausible`):
an angle beyond +-pi rad (degrees read as radians), a period outside 0.3..5 s
(milliseconds read as seconds), or an end far from the start (more than one stride, or
a partial one). ``checks=False`` (``[reference] checks = false``) accepts it anyway.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exoctl._io import read_text
from exoctl._validate import config_error, integer, readonly, shown

__all__ = [
    "ANGLE_LIMIT",
    "BUNDLED_CSV",
    "DEFAULT_HARMONICS",
    "MAX_HARMONICS",
    "MIN_TIME_STEP",
    "PERIOD_RANGE",
    "SEAM_LIMIT_DEG",
    "SIDES",
    "UNITS",
    "FitReport",
    "FourierSeries",
    "GaitSamples",
    "check_options",
    "check_plausible",
    "cycle_period",
    "fit_cycle",
    "fit_cycle_report",
    "fit_fourier",
    "load",
    "load_bundled",
    "load_csv",
    "load_mot",
    "load_torque_table",
]

#: Harmonics of the default reference fit, chosen with ``scripts/fit_reference.py``: the
#: smallest count whose leave-one-out RMS error is within 10 % of its minimum over 1..20
#: harmonics at both joints. Max residual at the samples 0.30 deg (hip), 0.21 deg (knee);
#: RMS 0.09 / 0.08 deg. More harmonics lower the in-sample residual but not the
#: leave-one-out error (< 3 % better, then worse), i.e. they fit noise.
DEFAULT_HARMONICS = 12
#: Most harmonics of a fit. Joint angles in walking carry their content below about 10 Hz,
#: i.e. the first ~10-15 harmonics of a 1 s stride (the default fit uses 12, and more fit
#: noise, see above); 100 is far above any gait use and keeps the least-squares design
#: matrix at N x 201 (32 MB for a 20,000-sample file; 9,999 harmonics made it 1.5 GiB).
MAX_HARMONICS = 100

#: File name of the bundled stride inside the package's ``data`` directory.
BUNDLED_CSV = "healthy_gait_hip_knee.csv"

_CSV_COLUMNS = ("time_s", "hip_flexion_rad", "knee_flexion_rad")
#: Angle units a loader accepts.
UNITS = ("rad", "deg")
#: Leg sides of an OpenSim file: ``hip_flexion_<side>``, ``knee_angle_<side>``.
SIDES = ("r", "l")
#: Smallest time step between samples, s. Gait data are sampled at 2 kHz at most; a
#: smaller step is a unit error, and a step near 1e-308 s would overflow the fit.
MIN_TIME_STEP = 1e-6
#: Largest plausible joint angle, rad: beyond it the angles are surely degrees.
ANGLE_LIMIT = math.pi
#: Plausible stride periods, s (a fast run to a very slow rehabilitation walk).
PERIOD_RANGE = (0.3, 5.0)
#: Largest plausible jump from the end of a stride back to its start, degrees (the
#: bundled stride: 1.0 deg hip, 0.8 deg knee; a trial of more than one stride or part of
#: one: tens of degrees).
SEAM_LIMIT_DEG = 10.0
# Relative tolerance on the sample spacing when deriving a period from the data; the
# bundled CSV stores time with 6 decimals, so its spacing varies by about 6e-5 relative.
_UNIFORM_RTOL = 1e-3


Array = NDArray[np.float64]

# Elements of one block of trigonometric values (phases x times) in the Fourier series'
# evaluation and fit: 2^19 doubles are 4 MiB, so memory stays O(samples) (or O(H^2)).
_BLOCK_ELEMENTS = 2**19


def _chunk(width: int) -> int:
    """Rows of a block of `width` columns that fits :data:`_BLOCK_ELEMENTS`."""
    return max(_BLOCK_ELEMENTS // max(width, 1), 256)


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
    lines : tuple of int, optional
        The file line of each sample, for messages (``None``: messages give the
        sample index).
    """

    t: Array
    q: Array
    source: str
    lines: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.lines is not None and len(self.lines) != np.shape(self.t)[0]:
            raise config_error(f"{self.source}: {len(self.lines)} line numbers for the samples")
        t, q = _check_samples(self.t, self.q, self.source, self.lines)
        object.__setattr__(self, "t", readonly(t))
        object.__setattr__(self, "q", readonly(q))

    def where(self, i: int) -> str:
        """``"FILE: line L"`` (or ``"SOURCE: sample i"``) for sample `i`, for messages."""
        return _where(self.source, self.lines, i)

    def subset(self, keep: NDArray[np.bool_] | slice, source: str | None = None) -> GaitSamples:
        """The samples selected by `keep` (a boolean mask or a slice), with their lines."""
        index = np.arange(len(self))[keep]
        lines = None if self.lines is None else tuple(self.lines[i] for i in index)
        return GaitSamples(self.t[index], self.q[:, index], source or self.source, lines)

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
        return self.subset(keep, f"{self.source}[{start}:{stop}]")


def _where(source: str, lines: tuple[int, ...] | None, i: int) -> str:
    return f"{source}: line {lines[i]}" if lines is not None else f"{source}: sample {i}"


def _check_samples(
    t: ArrayLike, q: ArrayLike, source: str, lines: tuple[int, ...] | None = None
) -> tuple[Array, Array]:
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
        i = int(np.flatnonzero(~np.isfinite(t_arr))[0])
        raise config_error(f"{_where(source, lines, i)}: time is not finite")
    step = np.diff(t_arr)
    bad = np.flatnonzero(~(step >= MIN_TIME_STEP))
    if bad.size:
        i = int(bad[0])
        now, before = float(t_arr[i + 1]), float(t_arr[i])
        if now <= before:
            problem = "time must be strictly increasing"
        else:
            problem = f"a time step of {now - before:.3g} s is below {MIN_TIME_STEP:g} s"
        raise config_error(
            f"{_where(source, lines, i + 1)}: {problem}; t = {now!r} s follows t = {before!r} s"
        )
    if not np.all(np.isfinite(q_arr)):
        j, i = (int(v) for v in np.argwhere(~np.isfinite(q_arr))[0])
        joint = ("hip", "knee")[j]
        raise config_error(f"{_where(source, lines, i)}: {joint} angle is not finite")
    return t_arr, q_arr


# --------------------------------------------------------------------------- loaders


def check_options(
    units: object, columns: object, side: object, source: str
) -> tuple[str | None, tuple[str, str, str] | None, str | None]:
    """Check the loader options shared by every format and by ``[reference]``.

    Parameters
    ----------
    units, columns, side
        As in :func:`load`.
    source : str
        Prefix of the messages (a file name, or ``ReferenceSpec``).

    Returns
    -------
    (units, columns, side)
        `columns` as a tuple of 3 names.

    Raises
    ------
    ConfigError
        For an unknown unit or side, columns that are not 3 different names, or both
        columns and side.
    """
    if units is not None and units not in UNITS:
        raise config_error(f"{source}: units must be 'rad' or 'deg', got {shown(units)}")
    if side is not None and side not in SIDES:
        raise config_error(f"{source}: side must be 'r' or 'l', got {shown(side)}")
    names: tuple[str, str, str] | None = None
    if columns is not None:
        if (
            isinstance(columns, (str, bytes))
            or not isinstance(columns, Sequence)
            or len(columns) != 3
            or not all(isinstance(c, str) and c for c in columns)
            or len(set(columns)) != 3
        ):
            raise config_error(
                f"{source}: columns must be 3 different column names (time, hip, knee), got "
                f"{shown(columns)}"
            )
        names = (columns[0], columns[1], columns[2])
        if side is not None:
            raise config_error(f"{source}: give either columns or side, not both")
    return units, names, side


def _find_columns(
    labels: Sequence[str], wanted: Sequence[str], source: str, line: int
) -> list[int]:
    found = []
    labels = list(labels)
    for name in wanted:
        if name not in labels:
            raise config_error(
                f"{source}: line {line}: missing column {shown(name)} (columns: "
                f"{shown(' '.join(labels))})"
            )
        # Two columns of the name: which one holds the angle is a guess (the first was
        # used silently).
        if labels.count(name) > 1:
            raise config_error(
                f"{source}: line {line}: column {shown(name)} appears {labels.count(name)} "
                "times; which one to use is ambiguous"
            )
        found.append(labels.index(name))
    return found


def _number(cell: str, label: str, where: str) -> float:
    # float() also takes Python's digit separators ("1_0" is 10) and non-ASCII digits,
    # which no data file means; a number in a file is plain ASCII without underscores.
    if "_" in cell or not cell.isascii():
        raise config_error(f"{where}: {label} is not a plain number: {shown(cell.strip())}")
    try:
        return float(cell)
    except ValueError:
        raise config_error(f"{where}: {label} is not a number: {shown(cell.strip())}") from None


def load_csv(
    path: str | Path,
    *,
    units: str | None = None,
    columns: Sequence[str] | None = None,
) -> GaitSamples:
    """Load a CSV file with columns ``time_s, hip_flexion_rad, knee_flexion_rad``.

    This is the format of the bundled stride: angles in radians, knee **flexion**
    positive. The knee is converted to exoctl's convention, ``q2 = -knee_flexion``.

    Parameters
    ----------
    path : str or Path
        The CSV file (UTF-8, with or without a byte-order mark).
    units : {"rad", "deg"}, optional
        Units of the angle columns; default radians (what the standard header says).
    columns : (str, str, str), optional
        Names of the time (s), hip flexion and knee **flexion** columns, in that order;
        the file may then have other columns too. Default: exactly the standard header.

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        If the header differs, a value does not parse, the file is not a regular UTF-8
        file, or the samples are invalid (see :class:`GaitSamples`).
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    return _parse_csv(read_text(path), str(path), units=units, columns=columns)


def load_torque_table(path: str | Path) -> NDArray[np.float64]:
    """Load a torque table: a header line, then one ``hip,knee`` row (N·m) per step.

    The file rules are those of a reference file (:func:`exoctl._io.read_text`), and a
    message names the file and the line.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    ndarray, shape (2, N)

    Raises
    ------
    ConfigError
        If the file is not a regular UTF-8 file, has no rows, a row has not 2 values, or
        a value is not a finite number.
    OSError
        If the file cannot be read.
    """
    source = str(path)
    reader = csv.reader(io.StringIO(read_text(Path(path))))
    rows: list[tuple[float, float]] = []
    try:
        next(reader, None)  # the header: any names
        for row in reader:
            if not row or all(not c.strip() for c in row):
                continue
            where = f"{source}: line {reader.line_num}"
            if len(row) != 2:
                raise config_error(f"{where}: expected 2 values (hip, knee), got {len(row)}")
            hip, knee = _number(row[0], "hip", where), _number(row[1], "knee", where)
            if not (math.isfinite(hip) and math.isfinite(knee)):
                raise config_error(f"{where}: torque is not finite")
            rows.append((hip, knee))
    except csv.Error as exc:
        raise config_error(f"{source}: line {reader.line_num}: {exc}") from None
    if not rows:
        raise config_error(f"{source}: no rows after the header line: a table needs one per step")
    return np.ascontiguousarray(np.array(rows, dtype=np.float64).T)


def load_bundled() -> GaitSamples:
    """Load the bundled stride of OpenSim's subject01 (75 rows, 60 Hz, radians).

    Returns
    -------
    GaitSamples
        All 75 rows, including the last one (the next heel strike).
    """
    return _parse_csv(_bundled_text(), BUNDLED_CSV)


def _bundled_text() -> str:
    return (
        resources.files("exoctl").joinpath("data").joinpath(BUNDLED_CSV).read_text(encoding="utf-8")
    )


def _parse_csv(
    text: str,
    source: str,
    *,
    units: str | None = None,
    columns: Sequence[str] | None = None,
) -> GaitSamples:
    units, names, _ = check_options(units, columns, None, source)
    reader = csv.reader(io.StringIO(text))
    try:
        header = [c.strip() for c in next(reader, [])]
    except csv.Error as exc:
        raise config_error(f"{source}: line 1: {exc}") from None
    if names is None:
        if tuple(header) != _CSV_COLUMNS:
            raise config_error(
                f"{source}: line 1: expected the header {','.join(_CSV_COLUMNS)}, got "
                f"{shown(','.join(header)) if header else 'an empty file'}"
            )
        names = _CSV_COLUMNS
    index = _find_columns(header, names, source, 1)
    rows: list[tuple[float, float, float]] = []
    lines: list[int] = []
    while True:
        try:
            row = next(reader, None)
        except csv.Error as exc:
            raise config_error(f"{source}: line {reader.line_num}: {exc}") from None
        if row is None:
            break
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise config_error(
                f"{source}: line {line}: expected {len(header)} values, got {len(row)}"
            )
        where = f"{source}: line {line}"
        t, hip, knee = (_number(row[i], names[k], where) for k, i in enumerate(index))
        rows.append((t, hip, knee))
        lines.append(line)
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    q = np.vstack([data[:, 1], -data[:, 2]])
    if units == "deg":
        q = np.deg2rad(q)
    return GaitSamples(data[:, 0], q, source, tuple(lines))


def load_mot(
    path: str | Path,
    *,
    window: tuple[float, float] | None = None,
    units: str | None = None,
    columns: Sequence[str] | None = None,
    side: str | None = None,
) -> GaitSamples:
    """Load an OpenSim motion/storage file (``.mot``, ``.sto``) with one leg's angles.

    The header's ``inDegrees=yes|no`` line decides the units unless `units` is given;
    the columns used are ``time``, ``hip_flexion_<side>`` and ``knee_angle_<side>``.
    OpenSim's knee angle is negative in flexion, which is exoctl's ``q2`` already, so
    only units are converted.

    Parameters
    ----------
    path : str or Path
        The motion file.
    window : (float, float), optional
        Keep only samples with ``start <= t <= stop`` (see :meth:`GaitSamples.window`),
        e.g. one stride out of a longer trial.
    units : {"rad", "deg"}, optional
        Units of the angles, overriding the header's ``inDegrees`` (required if the
        header has none).
    columns : (str, str, str), optional
        Names of the time, hip flexion and knee angle (negative in flexion) columns,
        instead of the ones `side` chooses.
    side : {"r", "l"}, optional
        Which leg; default ``"r"``.

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        If the header has no ``endheader`` line, the units are unknown, a column is
        missing, a row does not parse, or the samples are invalid.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    samples = _parse_mot(read_text(path), str(path), units=units, columns=columns, side=side)
    return samples if window is None else samples.window(*window)


def _parse_mot(
    text: str,
    source: str,
    *,
    units: str | None = None,
    columns: Sequence[str] | None = None,
    side: str | None = None,
) -> GaitSamples:
    units, names, side = check_options(units, columns, side, source)
    lines = text.splitlines()
    in_degrees: bool | None = None
    end = None
    for n, raw in enumerate(lines):
        line = raw.strip()
        if line.lower() == "endheader":
            end = n
            break
        key, sep, value = line.partition("=")
        if sep and key.strip().lower() == "indegrees" and units is None:
            flag = value.strip().lower()
            if flag not in ("yes", "no"):
                raise config_error(
                    f"{source}: line {n + 1}: inDegrees must be 'yes' or 'no', got "
                    f"{shown(value.strip())}"
                )
            in_degrees = flag == "yes"
    if end is None:
        raise config_error(f"{source}: no 'endheader' line; not an OpenSim .mot/.sto file")
    if units is not None:
        in_degrees = units == "deg"
    if in_degrees is None:
        raise config_error(
            f"{source}: the header has no inDegrees=yes/no line, so the units are unknown "
            "(give units = 'rad' or 'deg')"
        )
    if end + 1 >= len(lines):
        raise config_error(f"{source}: no column labels after 'endheader'")
    labels = lines[end + 1].split()
    if names is None:
        leg = side or "r"
        names = ("time", f"hip_flexion_{leg}", f"knee_angle_{leg}")
    index = _find_columns(labels, names, source, end + 2)
    rows: list[list[float]] = []
    numbers: list[int] = []
    for n in range(end + 2, len(lines)):
        fields = lines[n].split()
        if not fields:
            continue
        if len(fields) != len(labels):
            raise config_error(
                f"{source}: line {n + 1}: expected {len(labels)} values, got {len(fields)}"
            )
        where = f"{source}: line {n + 1}"
        rows.append([_number(fields[i], names[k], where) for k, i in enumerate(index)])
        numbers.append(n + 1)
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    q = data[:, 1:].T
    if in_degrees:
        q = np.deg2rad(q)
    return GaitSamples(data[:, 0], q, source, tuple(numbers))


def load(
    path: str | Path | None = None,
    *,
    window: tuple[float, float] | None = None,
    units: str | None = None,
    columns: Sequence[str] | None = None,
    side: str | None = None,
) -> GaitSamples:
    """Load gait samples from a file, choosing the loader by file extension.

    Parameters
    ----------
    path : str or Path, optional
        ``.csv`` (see :func:`load_csv`), ``.mot`` or ``.sto`` (see :func:`load_mot`).
        ``None`` loads the bundled stride.
    window : (float, float), optional
        Keep only samples in this time window (see :meth:`GaitSamples.window`).
    units, columns : optional
        As in :func:`load_csv` / :func:`load_mot`.
    side : {"r", "l"}, optional
        The leg of a ``.mot``/``.sto`` file (:func:`load_mot`); refused for a CSV.

    Returns
    -------
    GaitSamples

    Raises
    ------
    ConfigError
        For an unknown extension, options that do not fit the format, or invalid file
        contents.
    OSError
        If the file cannot be read.
    """
    suffix = ".csv" if path is None else Path(path).suffix.lower()
    if suffix == ".csv" and side is not None:
        raise config_error(
            f"{path or BUNDLED_CSV}: side applies to OpenSim .mot/.sto files; for a CSV "
            "name the columns instead"
        )
    if path is None:
        samples = _parse_csv(_bundled_text(), BUNDLED_CSV, units=units, columns=columns)
    elif suffix == ".csv":
        samples = load_csv(path, units=units, columns=columns)
    elif suffix in (".mot", ".sto"):
        samples = load_mot(path, units=units, columns=columns, side=side)
    elif Path(path).is_dir():
        # "." or "data/" has no suffix: say what it is, not "unknown file type ''".
        raise config_error(f"{path}: a directory, not a reference file (.csv, .mot or .sto)")
    else:
        raise config_error(
            f"{path}: unknown reference file type {shown(suffix)}; expected .csv, .mot or .sto"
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
        # d^r/dt^r [a cos(wt) + b sin(wt)] = w^r [a c_r(wt) + b s_r(wt)], where (c_r, s_r)
        # cycles through (cos, sin), (-sin, cos), (-cos, -sin), (sin, -cos) with period 4.
        scale = (1.0 if order % 4 < 2 else -1.0) * w**order  # (H,)
        a, b = self.cos * scale, self.sin * scale
        if order % 2 == 1:
            a, b = b, -a  # a (-sin) + b cos = b cos + (-a) sin
        out = np.empty((2, tt.shape[0]), dtype=np.float64)
        out[:] = self.mean[:, None] if order == 0 else 0.0
        # The phases are (H, chunk) per block of times, not (H, n) at once: a run of
        # MAX_STEPS steps with 100 harmonics would need 7.5 GiB for them.
        step = _chunk(self.harmonics)
        for start in range(0, tt.shape[0], step):
            part = tt[start : start + step]
            phase = np.outer(w, part)  # (H, chunk)
            out[:, start : start + part.shape[0]] += a @ np.cos(phase) + b @ np.sin(phase)
        return out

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
        Number of harmonics, ``0 <= H <=`` :data:`MAX_HARMONICS`; the fit has ``2H + 1``
        coefficients per joint.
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
    harmonics = integer("harmonics", harmonics, minimum=0, maximum=MAX_HARMONICS)
    if isinstance(period, bool) or not (math.isfinite(period) and period > 0.0):
        raise config_error(f"reference period must be finite and > 0, got {period!r}")
    n = t_arr.shape[0]
    unknowns = 2 * harmonics + 1
    if n < unknowns:
        raise config_error(f"{harmonics} harmonics need at least {unknowns} samples, got {n}")
    w = np.arange(1, harmonics + 1) * (2.0 * math.pi / period)
    if n * unknowns <= _BLOCK_ELEMENTS:
        # Small (any stride file of gait data): the SVD least squares of the whole design
        # matrix, the most accurate, and the coefficients of earlier versions bit for bit.
        phase = np.outer(t_arr, w)
        design = np.hstack([np.ones((n, 1)), np.cos(phase), np.sin(phase)])
        system, rhs, rcond = design, q_arr.T, None
    else:
        # Large: the normal equations A^T A c = A^T q summed block by block, in
        # O(H^2 + block) memory where the n x (2H + 1) design matrix A took 3 GiB (2M
        # samples, 100 harmonics), one matrix product per block (a blockwise QR was 30x
        # slower). A stride's uniform samples make A's columns orthogonal, so squaring
        # its condition number costs nothing there.
        system = np.zeros((unknowns, unknowns))
        rhs = np.zeros((unknowns, 2))
        step = _chunk(unknowns)
        for start in range(0, n, step):
            phase = np.outer(t_arr[start : start + step], w)
            block = np.hstack([np.ones((phase.shape[0], 1)), np.cos(phase), np.sin(phase)])
            system += block.T @ block
            rhs += block.T @ q_arr[:, start : start + step].T
        # A^T A's eigenvalues are A's singular values squared, known to about eps x the
        # largest: a direction below max(n, 2H + 1) eps of it is not determined.
        rcond = np.finfo(np.float64).eps * max(n, unknowns)
    try:
        coef, _, rank, _ = np.linalg.lstsq(system, rhs, rcond=rcond)
    except np.linalg.LinAlgError as exc:
        raise config_error(
            f"the samples cannot be fitted with {harmonics} harmonics and period {period!r} s "
            f"({exc})"
        ) from None
    if rank < unknowns:
        raise config_error(
            f"the samples do not determine {harmonics} harmonics with period {period!r} s "
            f"(rank {rank} < {unknowns}): too few distinct phases"
        )
    c: Array = np.asarray(coef, dtype=np.float64)
    return FourierSeries(
        period=float(period),
        mean=c[0],
        cos=c[1 : harmonics + 1].T,
        sin=c[harmonics + 1 :].T,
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
    kept = samples.subset(slice(0, -1)) if closed else samples
    return kept, spacing * len(kept)


def _seam_deg(samples: GaitSamples, closed: bool) -> Array:
    """Per joint, how far the stride's end is from its start, degrees.

    Closed: the last sample (the next cycle's first) against the first. Open: the
    sample after the last one, extrapolated linearly, against the first.
    """
    q = samples.q
    after = q[:, -1] if closed else 2.0 * q[:, -1] - q[:, -2]
    gap: Array = np.degrees(np.abs(after - q[:, 0]))
    return gap


def check_plausible(samples: GaitSamples, *, closed: bool = True) -> None:
    """Refuse a stride that is surely wrong: degrees as radians, ms as s, not one stride.

    Parameters
    ----------
    samples : GaitSamples
        The stride as it will be fitted (see :func:`fit_cycle`).
    closed : bool
        As in :func:`cycle_period`.

    Raises
    ------
    ConfigError
        If an angle exceeds :data:`ANGLE_LIMIT` (pi rad), the period is outside
        :data:`PERIOD_RANGE`, or the end is more than :data:`SEAM_LIMIT_DEG` from the
        start. The message says what looks wrong and how to say otherwise.
    """
    override = "if the data are right, set checks = false in [reference] (--no-checks)"
    big = np.abs(samples.q) > ANGLE_LIMIT
    if np.any(big):
        j, i = (int(v) for v in np.argwhere(big.T)[0][::-1])
        joint = ("hip", "knee")[j]
        raise config_error(
            f"{samples.where(i)}: {joint} angle {float(samples.q[j, i]):.4g} rad is beyond "
            f"+-pi rad, which no joint reaches; are the angles in degrees? Say so with "
            f"units = 'deg' in [reference] (--units deg), or {override}"
        )
    _, period = cycle_period(samples, closed=closed)
    low, high = PERIOD_RANGE
    if not low <= period <= high:
        hint = (
            "is time in milliseconds? Convert it to seconds"
            if period > high
            else "is time in a unit other than seconds? Convert it to seconds"
        )
        raise config_error(
            f"{samples.source}: a stride period of {period:.5g} s is outside {low:g}..{high:g} s "
            f"({len(samples)} samples, {float(samples.t[1] - samples.t[0]):.4g} s apart); "
            f"{hint}, or {override}"
        )
    seam = _seam_deg(samples, closed)
    if np.any(seam > SEAM_LIMIT_DEG):
        j = int(np.argmax(seam))
        joint = ("hip", "knee")[j]
        what = "last sample" if closed else "sample after the last"
        raise config_error(
            f"{samples.source}: the {joint} angle at the end of the stride is "
            f"{float(seam[j]):.1f} deg from the start ({what} vs the first; at most "
            f"{SEAM_LIMIT_DEG:g} deg expected), so these samples are not one stride; select "
            "one with window = [start, stop] (--window), set closed = false if the last "
            f"sample is not the next stride's first (--open), or {override}"
        )


@dataclass(frozen=True)
class FitReport:
    """How well the periodic series fits the stride: what ``exoctl ref check`` prints.

    Attributes
    ----------
    source : str
        Where the samples came from.
    samples : int
        Samples fitted.
    harmonics : int
        Harmonics of the series.
    period : float
        Period, s.
    max_residual_deg, rms_residual_deg : (float, float)
        Largest and RMS ``|fit - data|`` at the samples, hip and knee, degrees.
    seam_deg : (float, float)
        How far the stride's end is from its start, hip and knee, degrees.
    range_deg : ((float, float), (float, float))
        Smallest and largest angle, hip and knee, degrees.
    """

    source: str
    samples: int
    harmonics: int
    period: float
    max_residual_deg: tuple[float, float]
    rms_residual_deg: tuple[float, float]
    seam_deg: tuple[float, float]
    range_deg: tuple[tuple[float, float], tuple[float, float]]

    def summary(self) -> str:
        """One line: source, harmonics, period, largest residual."""
        hip, knee = self.max_residual_deg
        return (
            f"reference {self.source}: {self.harmonics} harmonics, period {self.period:.4f} s, "
            f"max residual {hip:.2f} deg hip, {knee:.2f} deg knee ({self.samples} samples)"
        )

    def to_dict(self) -> dict[str, object]:
        """The report as plain data (for ``fit_report.json``), with units in the keys."""
        return {
            "source": self.source,
            "samples": self.samples,
            "harmonics": self.harmonics,
            "period_s": self.period,
            "max_residual_deg": list(self.max_residual_deg),
            "rms_residual_deg": list(self.rms_residual_deg),
            "seam_deg": list(self.seam_deg),
            "range_deg": [list(r) for r in self.range_deg],
        }


def _pair(values: Array) -> tuple[float, float]:
    return float(values[0]), float(values[1])


def fit_cycle_report(
    samples: GaitSamples,
    harmonics: int = DEFAULT_HARMONICS,
    *,
    closed: bool = True,
    checks: bool = True,
) -> tuple[FourierSeries, FitReport]:
    """:func:`fit_cycle`, and how well the series fits the samples.

    Parameters
    ----------
    samples, harmonics, closed, checks
        As in :func:`fit_cycle`.

    Returns
    -------
    series : FourierSeries
    report : FitReport

    Raises
    ------
    ConfigError
        As :func:`fit_cycle`.
    """
    if checks:
        check_plausible(samples, closed=closed)
    cycle, period = cycle_period(samples, closed=closed)
    t = cycle.t - cycle.t[0]
    series = fit_fourier(t, cycle.q, harmonics=harmonics, period=period)
    residual = np.degrees(np.abs(series.position(t) - cycle.q))
    degrees = np.degrees(samples.q)
    report = FitReport(
        source=samples.source,
        samples=len(cycle),
        harmonics=series.harmonics,
        period=period,
        max_residual_deg=_pair(residual.max(axis=1)),
        rms_residual_deg=_pair(np.sqrt(np.mean(residual**2, axis=1))),
        seam_deg=_pair(_seam_deg(samples, closed)),
        range_deg=(
            (float(degrees[0].min()), float(degrees[0].max())),
            (float(degrees[1].min()), float(degrees[1].max())),
        ),
    )
    return series, report


def fit_cycle(
    samples: GaitSamples,
    harmonics: int = DEFAULT_HARMONICS,
    *,
    closed: bool = True,
    checks: bool = True,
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
    checks : bool
        Refuse a stride that is surely wrong (:func:`check_plausible`); ``False`` fits
        it anyway.

    Returns
    -------
    FourierSeries
        Time is shifted so that the series' ``t = 0`` is the first sample.

    Raises
    ------
    ConfigError
        As :func:`check_plausible`, :func:`cycle_period` and :func:`fit_fourier`.
    """
    return fit_cycle_report(samples, harmonics, closed=closed, checks=checks)[0]
