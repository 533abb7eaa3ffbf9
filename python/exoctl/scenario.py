"""Scenario: every value one closed-loop run needs, as validated frozen dataclasses.

A :class:`Scenario` names the leg models (the controller's nominal model and the simulated
"true" plant), the controller and its parameter overrides, the reference trajectory, the
external disturbance, the initial tracking error and the time grid. It round-trips exactly
through TOML (:meth:`Scenario.to_toml` / :meth:`Scenario.from_toml`, :meth:`Scenario.save` /
:meth:`Scenario.load`).

:meth:`Scenario.paper` is the paper's Section 4 setup. The paper leaves several values out
(see ``docs/paper-errata.md``); the choices made here are:

- Leg: Winter's anthropometric table for the paper's subject, 72.6 kg and 1.814 m, with no
  exoskeleton links (their masses are not given; errata item 1). The plant is the same leg.
- Reference: the bundled stride of OpenSim's subject01 (errata item 14), fitted with
  :data:`exoctl.reference.DEFAULT_HARMONICS` harmonics, repeated periodically.
- Disturbance: eq. (53), ``[5 sin k, -5 sin k]`` N·m with ``k`` the step index (errata
  item 15).
- Initial error: ``e0 = x_d(0) - x(0) = (0, 0.0529, 0, 0)`` (rad, rad, rad/s, rad/s).
  The initial conditions are not given, but Table 1 reports the same knee maximum error,
  0.0529 rad, for all three controllers: read here as an initial knee error, which is then
  the maximum of ``|e|`` for any controller that reduces it (errata item 16).
- Time grid: ``dt = 0.001`` s, ``duration = 3.0`` s (Section 4), so ``N = 3000`` samples.
- Controller gains: ``exoctl._core.controller_defaults`` (the paper's values and the
  documented gap-fillers); :attr:`Scenario.params` holds only overrides.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import os
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import tomli_w
from numpy.typing import NDArray

from exoctl import _core, plants
from exoctl import _validate as v
from exoctl._codec import from_table, prefixed, to_table
from exoctl._core import DEFAULT_SUBSTEPS, LegParams
from exoctl._io import atomic_write, check_toml_nesting, read_toml_text
from exoctl._validate import config_error
from exoctl.reference import (
    DEFAULT_HARMONICS,
    MAX_HARMONICS,
    SIDES,
    FitReport,
    FourierSeries,
    GaitSamples,
    check_options,
    fit_cycle_report,
    load,
    load_torque_table,
)

__all__ = [
    "CONTROLLERS",
    "DISTURBANCES",
    "PLANTS",
    "PRESETS",
    "VELOCITY_ESTIMATORS",
    "ActuationSpec",
    "DisturbanceSpec",
    "ExoLinks",
    "JointSpec",
    "LegScale",
    "LegSpec",
    "LimitsSpec",
    "ModelSpec",
    "Params",
    "ReferenceSpec",
    "Scenario",
    "SensingSpec",
]

#: Controller names (the core's list), in the order of the paper's Table 1.
CONTROLLERS: tuple[str, ...] = tuple(_core.CONTROLLERS)
#: Plant names (see :mod:`exoctl.plants`): the core's, then the OpenSim co-simulations.
PLANTS: tuple[str, ...] = plants.names()
#: Disturbance kinds (the core's list); see :class:`DisturbanceSpec`.
DISTURBANCES: tuple[str, ...] = tuple(_core.DISTURBANCES)
#: Velocity estimators of :class:`SensingSpec` (the core's list).
VELOCITY_ESTIMATORS: tuple[str, ...] = tuple(_core.VELOCITY_ESTIMATORS)

#: The paper's subject (Section 4): body mass in kg and height in m.
PAPER_BODY_MASS = 72.6
PAPER_HEIGHT = 1.814
#: Table 1's knee maximum error, shared by all three controllers (errata item 16), rad.
PAPER_KNEE_INITIAL_ERROR = 0.0529

#: A stored controller parameter value; per-joint vectors are tuples.
ParamValue = float | int | str | tuple[float, ...]
#: What :class:`Scenario` accepts for a parameter value (lists become tuples).
ParamInput = float | int | str | Sequence[float]


def _core_checked(prefix: str, check: Any, *args: Any) -> None:
    """Run one of the core's ``check_*`` functions; its message gets `prefix`."""
    try:
        check(*args)
    except _core.ConfigError as exc:
        raise prefixed(prefix, exc) from None


class Params(Mapping[str, ParamValue]):
    """Read-only, hashable mapping of controller parameter overrides.

    Values are ``float``, ``int``, ``str`` or a ``tuple`` of floats (per-joint vectors).

    Parameters
    ----------
    items : mapping, optional
        Parameter names and values.
    """

    __slots__ = ("_data",)

    def __init__(self, items: Mapping[str, ParamValue] | None = None) -> None:
        self._data: dict[str, ParamValue] = dict(items or {})

    def __getitem__(self, key: str) -> ParamValue:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return self._data == dict(other.items())
        return NotImplemented

    def __repr__(self) -> str:
        return f"Params({self._data!r})"

    def __reduce__(self) -> tuple[type[Params], tuple[dict[str, ParamValue]]]:
        return (Params, (self._data,))

    def to_core(self) -> dict[str, float | int | str | list[float]]:
        """Return a plain dict for ``exoctl._core.Job`` (tuples become lists)."""
        return {k: list(x) if isinstance(x, tuple) else x for k, x in self._data.items()}


# --------------------------------------------------------------------------- legs


def _optional_path(name: str, path: Any) -> str | None:
    """A file path field: None, or a non-empty string (an ``os.PathLike`` is converted)."""
    if path is None:
        return None
    text = os.fspath(path) if isinstance(path, os.PathLike) else path
    if not isinstance(text, str) or not text:
        raise config_error(f"{name} must be a non-empty string or None, got {path!r}")
    if "\0" in text:
        raise config_error(
            f"{name}: a file name cannot contain a NUL character, got {v.shown(text)}"
        )
    return text


def _reals(obj: Any, names: Sequence[str], label: str) -> None:
    """Normalise the fields `names` of frozen `obj` to floats (ranges are the core's)."""
    for name in names:
        object.__setattr__(obj, name, v.real(f"{label}.{name}", getattr(obj, name)))


@dataclass(frozen=True)
class ExoLinks:
    """Exoskeleton links rigidly attached to the thigh and the shank.

    Each link adds its mass; the segment's COM and inertia follow the parallel-axis
    theorem (done by :meth:`exoctl.LegParams.with_exo`). Zero mass means no link.

    Attributes
    ----------
    thigh_mass, shank_mass : float
        Link masses, kg (>= 0).
    thigh_com, shank_com : float
        Distance of each link's COM from the segment's proximal joint, m
        (``0 <= com <= segment length``, checked when the leg is built).
    thigh_inertia, shank_inertia : float
        Link inertia about its own COM, kg·m² (>= 0).
    """

    thigh_mass: float = 0.0
    thigh_com: float = 0.0
    thigh_inertia: float = 0.0
    shank_mass: float = 0.0
    shank_com: float = 0.0
    shank_inertia: float = 0.0

    def __post_init__(self) -> None:
        _reals(self, [f.name for f in dataclasses.fields(self)], "ExoLinks")


@dataclass(frozen=True)
class LegScale:
    """Factors applied to a built leg: a subject heavier, taller or built otherwise.

    Masses are multiplied by `mass`, lengths (segments and COM distances) by `length`,
    inertias by ``mass * length**2 * inertia`` (:meth:`exoctl.LegParams.scaled`). In a
    study, ``true_leg.scale.mass = 1.2`` is a plant 20 % heavier than the controller's
    model.

    Attributes
    ----------
    mass, length, inertia : float
        Factors (> 0); 1 leaves the leg unchanged.
    """

    mass: float = 1.0
    length: float = 1.0
    inertia: float = 1.0

    def __post_init__(self) -> None:
        _reals(self, ("mass", "length", "inertia"), "LegScale")


@dataclass(frozen=True)
class LegSpec:
    """How to build an :class:`exoctl.LegParams`: Winter's table or explicit parameters,
    then a scale, then exoskeleton links.

    Give either `body_mass` and `height` (Winter's anthropometric table; both default to
    the paper's subject, 72.6 kg and 1.814 m) or `params`, not both.

    Attributes
    ----------
    body_mass : float or None
        Body mass in kg for Winter's table; ``None`` with `params` set.
    height : float or None
        Body height in m for Winter's table; ``None`` with `params` set.
    params : exoctl.LegParams or None
        Explicit segment parameters instead of Winter's table.
    exo : ExoLinks or None
        Exoskeleton links added to the segments; ``None`` for the bare leg.
    scale : LegScale or None
        Factors on the segments' masses, lengths and inertias, applied before the
        exoskeleton links (the subject differs, the exoskeleton does not); ``None``:
        none.

    Raises
    ------
    ConfigError
        If both Winter inputs and `params` are given, or the leg does not build.
    """

    body_mass: float | None = None
    height: float | None = None
    params: LegParams | None = None
    exo: ExoLinks | None = None
    scale: LegScale | None = None

    def __post_init__(self) -> None:
        for name, cls in (("params", LegParams), ("exo", ExoLinks), ("scale", LegScale)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, cls):
                raise config_error(
                    f"LegSpec.{name} must be a {cls.__name__}, got {type(value).__name__}"
                )
        if self.scale == LegScale():
            # The identity is no scale: one spelling, so equal legs compare (and hash) equal.
            object.__setattr__(self, "scale", None)
        if self.params is not None:
            if self.body_mass is not None or self.height is not None:
                raise config_error(
                    "LegSpec: give either body_mass/height (Winter's table) or params "
                    "(explicit segments), not both"
                )
        else:
            mass = PAPER_BODY_MASS if self.body_mass is None else self.body_mass
            height = PAPER_HEIGHT if self.height is None else self.height
            object.__setattr__(self, "body_mass", v.real("LegSpec.body_mass", mass))
            object.__setattr__(self, "height", v.real("LegSpec.height", height))
        self.build()  # the core's checks (e.g. lc <= l, link COM within the segment)

    def build(self) -> LegParams:
        """Build the core's leg model.

        Returns
        -------
        exoctl.LegParams

        Raises
        ------
        ConfigError
            If the core rejects a parameter (message prefixed with ``LegSpec``).
        """
        try:
            if self.params is not None:
                leg = self.params
            else:
                assert self.body_mass is not None and self.height is not None
                leg = LegParams.winter(self.body_mass, self.height)
            # The subject is scaled, not the exoskeleton: links are added afterwards.
            if self.scale is not None:
                leg = leg.scaled(**to_table(self.scale))
            if self.exo is not None:
                leg = leg.with_exo(**to_table(self.exo))
        except _core.ConfigError as exc:
            raise prefixed("LegSpec:", exc) from None
        return leg


# --------------------------------------------------------------------------- reference


@dataclass(frozen=True)
class ReferenceSpec:
    """Where the reference trajectory comes from and how it is fitted.

    Attributes
    ----------
    path : str or None
        A ``.csv`` / ``.mot`` / ``.sto`` file (see :func:`exoctl.reference.load`);
        ``None`` for the bundled stride. :meth:`Scenario.load` resolves a relative path
        against the scenario file's directory.
    harmonics : int
        Fourier harmonics of the periodic fit, 1 to
        :data:`exoctl.reference.MAX_HARMONICS` (100, far above a gait's ~10-15).
    window : (float, float) or None
        Time window, in s, that holds exactly one stride (needed for a long trial such
        as OpenSim's ``subject01_walk_IK.mot``); ``None`` uses every sample.
    closed : bool
        ``True`` if the last sample is the start of the next cycle (as in the bundled
        stride); it is dropped before the fit. See :func:`exoctl.reference.fit_cycle`.
    units : {"rad", "deg"} or None
        Units of the file's angles; ``None``: what the file says (CSV: radians; OpenSim:
        its ``inDegrees`` line).
    columns : (str, str, str) or None
        Names of the time, hip and knee columns (see :func:`exoctl.reference.load`);
        ``None``: the format's standard names.
    side : {"r", "l"} or None
        The leg of an OpenSim ``.mot``/``.sto`` file (``hip_flexion_l``,
        ``knee_angle_l``); ``None`` is the right leg.
    checks : bool
        Refuse a reference that is surely wrong (angles beyond pi rad, a period outside
        0.3..5 s, an end far from the start; :func:`exoctl.reference.check_plausible`).
    """

    path: str | None = field(default=None, metadata={"path": True})
    harmonics: int = DEFAULT_HARMONICS
    window: tuple[float, float] | None = None
    closed: bool = True
    units: str | None = None
    columns: tuple[str, str, str] | None = None
    side: str | None = None
    checks: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", _optional_path("ReferenceSpec.path", self.path))
        object.__setattr__(
            self,
            "harmonics",
            v.integer("ReferenceSpec.harmonics", self.harmonics, minimum=1, maximum=MAX_HARMONICS),
        )
        if self.window is not None:
            w = v.real_vector("ReferenceSpec.window", self.window, 2)
            if not w[0] < w[1]:
                raise config_error(f"ReferenceSpec.window must have start < stop, got {w}")
            object.__setattr__(self, "window", w)
        for flag in ("closed", "checks"):
            value = getattr(self, flag)
            if not isinstance(value, bool):
                raise config_error(
                    f"ReferenceSpec.{flag} must be true or false, got {v.shown(value)}"
                )
        _, columns, _ = check_options(self.units, self.columns, self.side, "ReferenceSpec")
        object.__setattr__(self, "columns", columns)

    def samples(self) -> GaitSamples:
        """Load the reference samples (the bundled stride when `path` is ``None``).

        Returns
        -------
        GaitSamples

        Raises
        ------
        ConfigError
            For invalid file contents.
        OSError
            If the file cannot be read.
        """
        return load(
            self.path, window=self.window, units=self.units, columns=self.columns, side=self.side
        )

    def fit(self) -> tuple[FourierSeries, FitReport]:
        """Load and fit the reference; also say how well the series fits the samples.

        Returns
        -------
        series : FourierSeries
            ``t = 0`` is the first sample (the heel strike for the bundled stride).
        report : FitReport
            Harmonics, period, residuals (see :func:`exoctl.reference.fit_cycle_report`).

        Raises
        ------
        ConfigError
            For invalid file contents or (with `checks`) a surely wrong reference.
        OSError
            If the file cannot be read.
        """
        return fit_cycle_report(
            self.samples(), self.harmonics, closed=self.closed, checks=self.checks
        )

    def series(self) -> FourierSeries:
        """Load and fit the reference: a periodic series with analytic derivatives.

        Returns
        -------
        FourierSeries
            ``t = 0`` is the first sample (the heel strike for the bundled stride).
        """
        return self.fit()[0]


# --------------------------------------------------------------------------- plant model


@dataclass(frozen=True)
class ModelSpec:
    """The model file a model plant (``"opensim-human"``) simulates, and which leg.

    The plant is this model, with the scenario's plant leg's ``scale`` and ``exo``
    applied to the model's own segments (see :attr:`Scenario.true_leg`).

    Attributes
    ----------
    path : str or None
        An OpenSim ``.osim`` file; ``None`` for the bundled subject01
        (gait10dof18musc). :meth:`Scenario.load` resolves a relative path against the
        scenario file's directory.
    side : {"r", "l"}
        The leg to drive; picks the default coordinate names.
    hip, knee : str or None
        The hip and knee coordinate names; ``None``: ``hip_flexion_<side>`` and
        ``knee_angle_<side>`` (the gait2392 / gait10dof18musc / Rajagopal names).
    muscles : bool
        Keep the model's muscles (passive: zero excitation); ``false`` removes them.
    """

    path: str | None = field(default=None, metadata={"path": True})
    side: str = "r"
    hip: str | None = None
    knee: str | None = None
    muscles: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", _optional_path("ModelSpec.path", self.path))
        v.choice("ModelSpec.side", self.side, SIDES)
        for name in ("hip", "knee"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, str) or not value):
                raise config_error(
                    f"ModelSpec.{name} must be a coordinate name or None, got {v.shown(value)}"
                )
        if not isinstance(self.muscles, bool):
            raise config_error(
                f"ModelSpec.muscles must be true or false, got {v.shown(self.muscles)}"
            )

    @property
    def coordinates(self) -> tuple[str, str]:
        """The hip and knee coordinate names the plant drives."""
        return (
            self.hip if self.hip is not None else f"hip_flexion_{self.side}",
            self.knee if self.knee is not None else f"knee_angle_{self.side}",
        )


# --------------------------------------------------------------------------- disturbance


@dataclass(frozen=True)
class DisturbanceSpec:
    """External joint-torque disturbance added to the plant input.

    Attributes
    ----------
    kind : {"none", "paper", "sin_time", "table"}
        ``"paper"``: eq. (53), ``[A sin k, -A sin k]`` N·m with ``k`` the step index
        (errata item 15). ``"sin_time"``: ``[A sin(2 pi f t), -A sin(2 pi f t)]``.
        ``"table"``: given samples, one ``(hip, knee)`` pair per step, from `values` or
        the CSV file `path`. ``"none"``: no disturbance.
    amplitude : float
        ``A`` in N·m (>= 0); the paper uses 5.
    frequency : float
        ``f`` in Hz (>= 0), used by ``"sin_time"`` only.
    path : str or None
        ``"table"`` only: a CSV file with a header line and two columns, hip and knee
        torque in N·m, one row per step (row ``k`` is step ``k``). :meth:`Scenario.load`
        resolves a relative path against the scenario file's directory.
    values : tuple of (float, float) or None
        ``"table"`` only: the samples themselves, ``values[k] = (hip, knee)`` N·m (see
        :meth:`from_array` and :meth:`from_function`).

    A table needs a sample for every step of the run (more are ignored, up to
    ``exoctl._core.MAX_STEPS`` rows, the most steps of any run; a longer table is
    refused); the core checks that when the job is built.
    """

    kind: str = "paper"
    amplitude: float = 5.0
    frequency: float = 1.0
    path: str | None = field(default=None, metadata={"path": True})
    values: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        v.choice("DisturbanceSpec.kind", self.kind, DISTURBANCES)
        _reals(self, ("amplitude", "frequency"), "DisturbanceSpec")
        object.__setattr__(self, "path", _optional_path("DisturbanceSpec.path", self.path))
        if self.values is not None:
            rows = _table_rows(self.values, "DisturbanceSpec.values")
            object.__setattr__(self, "values", rows)
        if self.kind == "table":
            if (self.path is None) == (self.values is None):
                raise config_error(
                    "DisturbanceSpec: kind 'table' needs exactly one of path (a CSV file) "
                    "and values (the samples)"
                )
            return
        if self.path is not None or self.values is not None:
            raise config_error(
                f"DisturbanceSpec: path and values are for kind 'table', not {self.kind!r}"
            )
        _core_checked(
            "DisturbanceSpec:", _core.check_disturbance, self.kind, self.amplitude, self.frequency
        )

    @classmethod
    def none(cls) -> DisturbanceSpec:
        """No disturbance."""
        return cls(kind="none", amplitude=0.0)

    @classmethod
    def from_array(cls, samples: Any) -> DisturbanceSpec:
        """A ``"table"`` disturbance of the given samples.

        Parameters
        ----------
        samples : array_like, shape (2, N) or (N, 2)
            Hip and knee torque per step, N·m. A (2, 2) array is refused: which axis is
            time cannot be told from it.

        Returns
        -------
        DisturbanceSpec

        Raises
        ------
        ConfigError
            For a (2, 2) array, or samples that are not a table of finite torques.
        """
        a = _real_array(samples, "DisturbanceSpec.values")
        if a.shape == (2, 2):
            raise config_error(
                "DisturbanceSpec.from_array: a (2, 2) array is ambiguous (2 steps as (N, 2) "
                "rows of hip, knee, or (2, N) rows per joint); give (2, N) or (N, 2) with N "
                "!= 2, e.g. DisturbanceSpec(kind='table', values=[[hip, knee], ...])"
            )
        if a.ndim == 2 and a.shape[0] == 2 and a.shape[1] != 2:
            a = a.T
        return cls(kind="table", amplitude=0.0, values=_table_rows(a, "DisturbanceSpec.values"))

    @classmethod
    def from_function(
        cls, function: Callable[[float], Any], *, dt: float, duration: float
    ) -> DisturbanceSpec:
        """A ``"table"`` disturbance sampled from ``function(t)`` at ``t_k = k dt``.

        The function is called once per step here, before any run, and the samples are
        stored (so the scenario stays plain data: it saves, loads and runs in a batch
        like any other); it is not called during the run and cannot see the state.

        Parameters
        ----------
        function : callable
            ``function(t) -> (hip, knee)`` in N·m, for ``t`` in s.
        dt, duration : float
            The scenario's time grid (``N = duration / dt`` samples).

        Returns
        -------
        DisturbanceSpec
        """
        if not callable(function):
            raise config_error(
                f"DisturbanceSpec.from_function needs a callable f(t) -> (hip, knee), got "
                f"{v.shown(function)} ({type(function).__name__})"
            )
        n = _core.steps_for(dt, duration)
        return cls.from_array([function(k * dt) for k in range(n)])

    def samples(self) -> NDArray[np.float64] | None:
        """The table's samples, shape ``(2, N)``; ``None`` for the other kinds.

        Returns
        -------
        ndarray or None

        Raises
        ------
        ConfigError
            If the CSV file is malformed (see :func:`exoctl.reference.load_torque_table`).
        OSError
            If it cannot be read.
        """
        if self.kind != "table":
            return None
        if self.values is not None:
            return np.ascontiguousarray(np.asarray(self.values, dtype=np.float64).T)
        assert self.path is not None
        return load_torque_table(self.path)


def _real_array(values: Any, name: str) -> NDArray[np.float64]:
    """`values` as a float array; bools, complex numbers, strings and objects are refused
    (a cast to float would drop an imaginary part or turn None into NaN)."""
    try:
        a = np.asarray(values)
    except (TypeError, ValueError):
        raise config_error(f"{name} must be rows of 2 real numbers") from None
    # A run uses one (hip, knee) row per step and has at most MAX_STEPS steps: a longer
    # table is refused on its shape, before the copy and the tuple of rows (2,000,000
    # rows took 634 MB; rows beyond the run's steps are never used).
    if a.size > 2 * _core.MAX_STEPS:
        raise config_error(
            f"{name} has shape {a.shape}: more than {_core.MAX_STEPS} rows, the most steps "
            "a run has (exoctl._core.MAX_STEPS)"
        )
    if a.dtype.kind not in "iuf":
        kind = {"b": "boolean", "c": "complex", "U": "string", "S": "bytes"}.get(a.dtype.kind)
        raise config_error(f"{name} must be rows of 2 real numbers, got {kind or 'object'} values")
    return a.astype(np.float64)


def _table_rows(values: Any, name: str) -> tuple[tuple[float, float], ...]:
    """Rows ``(hip, knee)`` of floats from an (N, 2) array-like (finiteness: the core's)."""
    a = _real_array(values, name)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0:
        raise config_error(f"{name} must have shape (N, 2) with N >= 1, got {a.shape}")
    return tuple((float(h), float(k)) for h, k in a)


# --------------------------------------------------------------------------- realism


@dataclass(frozen=True)
class SensingSpec:
    """What the controller sees: encoders, noise and a velocity estimate (``[sensing]``).

    The default is the paper's exact state; :class:`Scenario` stores it as ``None``.
    Ranges are the core's (``exoctl._core.check_realism``); see ``docs/realism.md``.

    Attributes
    ----------
    counts : tuple of 2 ints or None
        Encoder counts per revolution (hip, knee); ``None``: exact angles.
    noise : tuple of 2 floats
        Standard deviation of additive Gaussian angle noise, rad (>= 0).
    velocity : {"true", "backward_difference", "low_pass", "levant"}
        The velocity the controller sees: exact; the backward difference of the measured
        angle; that difference through a first-order low-pass of `cutoff` Hz; Levant's
        robust exact differentiator with bound `lipschitz` and gains `lambda0`,
        `lambda1`.
    cutoff : float
        Low-pass cutoff, Hz (> 0).
    lipschitz : float
        Levant's ``L``, a bound on the measured angle's second derivative, rad/s² (> 0).
    lambda0, lambda1 : float
        Levant's gains (> 0); defaults 1.1 and 1.5 (Levant 1998, 2003).
    seed : int
        Seed of the noise generator (>= 0): a seed gives the same noise in every run.
    """

    counts: tuple[int, int] | None = None
    noise: tuple[float, float] = (0.0, 0.0)
    velocity: str = "true"
    cutoff: float = 50.0
    lipschitz: float = 200.0
    lambda0: float = float(_core.LEVANT_LAMBDA0)
    lambda1: float = float(_core.LEVANT_LAMBDA1)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.counts is not None:
            c = tuple(self.counts) if isinstance(self.counts, Sequence) else ()
            if len(c) != 2 or isinstance(self.counts, str):
                raise config_error(
                    f"SensingSpec.counts must be 2 integers or None, got {self.counts!r}"
                )
            object.__setattr__(self, "counts", tuple(v.integer("SensingSpec.counts", n) for n in c))
        object.__setattr__(self, "noise", v.real_vector("SensingSpec.noise", self.noise, 2))
        v.choice("SensingSpec.velocity", self.velocity, VELOCITY_ESTIMATORS)
        _reals(self, ("cutoff", "lipschitz", "lambda0", "lambda1"), "SensingSpec")
        object.__setattr__(self, "seed", v.integer("SensingSpec.seed", self.seed, minimum=0))
        _core_checked("SensingSpec:", _core.check_realism, to_table(self), None, None)


@dataclass(frozen=True)
class ActuationSpec:
    """How the torque reaches the joints: delay and motor dynamics (``[actuation]``).

    Torque and rate limits stay in :class:`LimitsSpec` (they act on the command, before
    the delay). The default is the paper's ideal loop; :class:`Scenario` stores it as
    ``None``.

    Attributes
    ----------
    delay : int
        Computation delay in samples: the torque computed from ``x(k)`` acts at step
        ``k + delay`` (0 ..= ``exoctl._core.MAX_DELAY``).
    bandwidth : float or None
        First-order motor torque bandwidth, Hz (> 0); ``None``: ideal motors.
    """

    delay: int = 0
    bandwidth: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay", v.integer("ActuationSpec.delay", self.delay, minimum=0))
        if self.bandwidth is not None:
            object.__setattr__(self, "bandwidth", v.real("ActuationSpec.bandwidth", self.bandwidth))
        _core_checked("ActuationSpec:", _core.check_realism, None, to_table(self), None)


@dataclass(frozen=True)
class JointSpec:
    """Passive torques at the plant's joints (``[joints]``): drive friction and the human
    joint's passive stiffness and damping.

    Per joint the plant gets ``-(coulomb tanh(qd / velocity_scale) + (viscous + damping)
    qd + stiffness (q - rest))`` N·m, inside its integration. The built-in plants only:
    a Python or OpenSim plant models its own joints, and a run of one with non-zero
    values here is refused. The default is none; :class:`Scenario` stores it as ``None``.

    Attributes
    ----------
    coulomb : tuple of 2 floats
        Coulomb friction torque, N·m (>= 0).
    viscous : tuple of 2 floats
        Viscous friction, N·m·s/rad (>= 0).
    velocity_scale : float
        Velocity over which the Coulomb term changes sign (``tanh``), rad/s (> 0).
    stiffness : tuple of 2 floats
        Passive stiffness of the human joint, N·m/rad (>= 0).
    damping : tuple of 2 floats
        Passive damping of the human joint, N·m·s/rad (>= 0).
    rest : tuple of 2 floats
        Rest angle of the passive stiffness, rad.
    """

    coulomb: tuple[float, float] = (0.0, 0.0)
    viscous: tuple[float, float] = (0.0, 0.0)
    velocity_scale: float = 0.01
    stiffness: tuple[float, float] = (0.0, 0.0)
    damping: tuple[float, float] = (0.0, 0.0)
    rest: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("coulomb", "viscous", "stiffness", "damping", "rest"):
            pair = v.real_vector(f"JointSpec.{name}", getattr(self, name), 2)
            object.__setattr__(self, name, pair)
        _reals(self, ("velocity_scale",), "JointSpec")
        _core_checked("JointSpec:", _core.check_realism, None, None, to_table(self))


# --------------------------------------------------------------------------- limits


@dataclass(frozen=True)
class LimitsSpec:
    """Safety limits of a run; every field ``None`` (the default) means no limit.

    Actuator limits saturate the controller's torque (the recorded torque is what the
    motors deliver); a joint range stops the run with :class:`exoctl.JointLimitError`
    when a joint leaves it. The paper has no limits, so :meth:`Scenario.paper` has none.

    Attributes
    ----------
    max_torque : tuple of 2 floats or None
        Largest ``|tau|`` per joint (hip, knee), N·m, > 0 (``inf``: none at that joint).
    max_rate : tuple of 2 floats or None
        Largest ``|tau(k) - tau(k-1)| / dt`` per joint, N·m/s, > 0 (``inf`` allowed).
    joint_min, joint_max : tuple of 2 floats or None
        Joint range (hip, knee) in rad, knee flexion negative; both or neither.
    """

    max_torque: tuple[float, float] | None = None
    max_rate: tuple[float, float] | None = None
    joint_min: tuple[float, float] | None = None
    joint_max: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in _LIMITS:
            value = getattr(self, name)
            if value is not None:
                pair = v.real_vector(f"LimitsSpec.{name}", value, 2, finite=False)
                object.__setattr__(self, name, pair)
        _core_checked("LimitsSpec:", _core.check_limits, *self.to_core().values())

    @classmethod
    def exoskeleton(cls) -> LimitsSpec:
        """The documented exoskeleton profile (``docs/reliability.md``), from the core."""
        d = _core.exoskeleton_limits()

        def pair(key: str) -> tuple[float, float]:
            return (d[key][0], d[key][1])

        return cls(
            max_torque=pair("max_torque"),
            max_rate=pair("max_rate"),
            joint_min=pair("joint_min"),
            joint_max=pair("joint_max"),
        )

    @property
    def is_none(self) -> bool:
        """True when no limit is set."""
        return all(getattr(self, k) is None for k in _LIMITS)

    def to_core(self) -> dict[str, list[float] | None]:
        """Keyword arguments for ``exoctl._core.Job``."""
        return {k: None if getattr(self, k) is None else list(getattr(self, k)) for k in _LIMITS}


#: :meth:`Scenario.realistic`'s sensors: 14-bit encoders (2**14 counts per revolution),
#: no extra noise, the velocity from Levant's differentiator with the literature's gains
#: and ``L`` = 200 rad/s² (above the reference's peak |q̈|; docs/realism.md).
REALISTIC_SENSING = SensingSpec(
    counts=(2**14, 2**14), noise=(0.0, 0.0), velocity="levant", lipschitz=200.0
)
#: :meth:`Scenario.realistic`'s actuation: one sample of delay, 20 Hz motors.
REALISTIC_ACTUATION = ActuationSpec(delay=1, bandwidth=20.0)
#: :meth:`Scenario.realistic`'s joint friction (an assumption, see docs/realism.md).
REALISTIC_JOINTS = JointSpec(coulomb=(2.0, 2.0), viscous=(1.0, 1.0), velocity_scale=0.01)

#: The fields of :class:`LimitsSpec`, as ``exoctl._core.Job`` names them.
_LIMITS = ("max_torque", "max_rate", "joint_min", "joint_max")


# --------------------------------------------------------------------------- scenario


_Part = TypeVar("_Part")


@functools.cache
def _ideal(cls: type[_Part]) -> _Part:
    """The default (ideal) instance of a realism section, built once: a scenario compares
    its sections with it on every construction."""
    return cls()


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs. Defaults are the paper's setup.

    Attributes
    ----------
    controller : {"afoftsmc", "csmc", "ftsmc"}
        The sliding-mode controller (any letter case; stored in lower case).
    params : Params
        Overrides of ``exoctl._core.controller_defaults(controller)``; keys must be that
        controller's parameters. Per-joint vectors are stored as tuples of 2 floats; a
        single number sets both joints.
    leg : LegSpec
        The controller's nominal model.
    true_leg : LegSpec or None
        The simulated plant; ``None`` means the nominal leg (no model mismatch). With a
        model plant (``"opensim-human"``) the plant's segments are the model's own, so
        "true" is the model with ``true_leg.scale`` and ``true_leg.exo`` applied to it;
        `true_leg` must then have `leg`'s segments (``params`` / ``body_mass`` /
        ``height``) and may differ from it only in ``scale`` and ``exo``.
    plant : str
        A name of the plant registry (:mod:`exoctl.plants`): ``"continuous"``: RK4
        integration of the Lagrangian dynamics with zero-order-hold torque;
        ``"discrete"``: the paper's discrete Lagrangian model, eq. (7); ``"opensim-leg"``:
        the plant leg as an OpenSim model; ``"opensim-human"``: an OpenSim
        musculoskeletal model (`model`; default subject01). The OpenSim plants need
        ``pip install "exoctl[opensim]"``; see :mod:`exoctl.plants.opensim`.
    model : ModelSpec or None
        The model file and leg of a model plant (``"opensim-human"``); ``None``: the
        bundled subject01, right leg. Only model plants take one.
    substeps : int
        RK4 substeps per control step (continuous plant only), 1 ..=
        ``exoctl._core.MAX_SUBSTEPS``.
    reference : ReferenceSpec
        Reference trajectory.
    disturbance : DisturbanceSpec
        External torque disturbance.
    initial_error : tuple of 4 floats
        ``e0 = x_d(0) - x(0)`` for ``x = (q1, q2, qd1, qd2)``, in rad and rad/s.
        Default ``(0, 0.0529, 0, 0)``: Table 1's knee maximum error read as an initial
        knee error (errata item 16).
    dt : float
        Control period ``T`` in s (> 0).
    duration : float
        Run length in s; must be a whole number of steps, ``N = duration / dt``, at most
        ``exoctl._core.MAX_STEPS``.
    limits : LimitsSpec
        Actuator and joint limits; none by default (the paper has none).
    sensing : SensingSpec or None
        Encoders, noise and velocity estimate; ``None`` (and the default spec, stored as
        ``None``): the exact state, the paper's loop.
    actuation : ActuationSpec or None
        Computation delay and motor dynamics; ``None``: the paper's ideal loop.
    joints : JointSpec or None
        Friction and passive torques at the built-in plant's joints; ``None``: none.

    Raises
    ------
    ConfigError
        On any invalid field; the message names it.
    """

    controller: str = "afoftsmc"
    params: Mapping[str, ParamInput] = field(default_factory=Params)
    leg: LegSpec = field(default_factory=LegSpec)
    true_leg: LegSpec | None = None
    plant: str = "continuous"
    model: ModelSpec | None = None
    substeps: int = DEFAULT_SUBSTEPS
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    disturbance: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    initial_error: tuple[float, float, float, float] = (
        0.0,
        PAPER_KNEE_INITIAL_ERROR,
        0.0,
        0.0,
    )
    dt: float = 0.001
    duration: float = 3.0
    limits: LimitsSpec = field(default_factory=LimitsSpec)
    sensing: SensingSpec | None = None
    actuation: ActuationSpec | None = None
    joints: JointSpec | None = None

    def __post_init__(self) -> None:
        if isinstance(self.controller, str):
            # Names are case-insensitive; the stored form is the core's.
            object.__setattr__(self, "controller", self.controller.lower())
        v.choice("Scenario.controller", self.controller, CONTROLLERS)
        try:
            entry = plants.get(self.plant)
        except _core.ConfigError as exc:
            raise prefixed("Scenario.plant:", exc) from None
        object.__setattr__(self, "substeps", v.integer("Scenario.substeps", self.substeps))
        if entry.in_core:
            _core_checked("Scenario:", _core.check_plant, self.plant, self.substeps)
        for name, cls in (
            ("leg", LegSpec),
            ("reference", ReferenceSpec),
            ("disturbance", DisturbanceSpec),
            ("limits", LimitsSpec),
        ):
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise config_error(
                    f"Scenario.{name} must be a {cls.__name__}, got {type(value).__name__}"
                )
        for name, part in (
            ("sensing", SensingSpec),
            ("actuation", ActuationSpec),
            ("joints", JointSpec),
        ):
            value = getattr(self, name)
            if value is not None and not isinstance(value, part):
                raise config_error(
                    f"Scenario.{name} must be a {part.__name__} or None, got {type(value).__name__}"
                )
            if value == _ideal(part):
                # The ideal part is no part: one spelling, so equal scenarios compare equal
                # and the paper's TOML has no empty sections.
                object.__setattr__(self, name, None)
        if self.true_leg is not None and not isinstance(self.true_leg, LegSpec):
            raise config_error(
                f"Scenario.true_leg must be a LegSpec or None, got {type(self.true_leg).__name__}"
            )
        if self.model is not None and not isinstance(self.model, ModelSpec):
            raise config_error(
                f"Scenario.model must be a ModelSpec or None, got {type(self.model).__name__}"
            )
        if self.model is not None and not entry.model:
            raise config_error(
                f"Scenario.model must be None with plant {self.plant!r} (only a model plant, "
                f"such as 'opensim-human', simulates a model file)"
            )
        if entry.model and self.true_leg is not None:
            base = ("params", "body_mass", "height")
            if any(getattr(self.true_leg, k) != getattr(self.leg, k) for k in base):
                raise config_error(
                    f"Scenario.true_leg: with plant {self.plant!r} the plant's segments are "
                    "the model's own, so true_leg must have leg's params/body_mass/height and "
                    "may differ from leg only in scale and exo"
                )
        e0 = v.real_vector("Scenario.initial_error", self.initial_error, 4)
        object.__setattr__(self, "initial_error", e0)
        dt = v.real("Scenario.dt", self.dt)
        duration = v.real("Scenario.duration", self.duration)
        _core_checked("Scenario:", _core.steps_for, dt, duration)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "params", self._check_params(self.params))

    def _check_params(self, params: Any) -> Params:
        if not isinstance(params, Mapping):
            raise config_error(
                f"Scenario.params must be a mapping of parameter names to values, "
                f"got {type(params).__name__}"
            )
        defaults = _core.controller_defaults(self.controller)
        out: dict[str, ParamValue] = {}
        for key, value in params.items():
            name = f"Scenario.params[{key!r}]"
            if key not in defaults:
                raise config_error(
                    f"Scenario.params: {key!r} is not a parameter of {self.controller!r} "
                    f"(its parameters: {', '.join(defaults)})"
                )
            default = defaults[key]
            if isinstance(default, list):
                # Per-joint vector; one number means the same value for both joints.
                if isinstance(value, numbers.Real) and not isinstance(value, bool):
                    out[key] = v.real(name, value)
                else:
                    out[key] = v.real_vector(name, value, len(default))
            elif isinstance(default, str):
                if not isinstance(value, str):
                    raise config_error(f"{name} must be a string, got {value!r}")
                out[key] = value
            elif isinstance(default, int) and not isinstance(default, bool):
                out[key] = v.integer(name, value)
            elif isinstance(value, str):
                # A number given in another spelling, e.g. beta = "3/5" (the paper's odd
                # ratio q/p); the core parses and judges it below.
                out[key] = value
            else:
                out[key] = v.real(name, value)
        # Ranges are the core's to judge (one rule for every front end); checking here
        # reports them when the scenario is built, not when it first runs.
        _core_checked(
            f"controller {self.controller!r}:",
            _core.check_controller,
            self.controller,
            dict(Params(out).to_core()),
            self.dt,
        )
        return Params(out)

    # ----------------------------------------------------------------- constructors

    @classmethod
    def paper(cls, plant: str = "continuous") -> Scenario:
        """Return the paper's Section 4 setup, every value named (see the module docstring).

        ``Scenario.paper(plant=p)`` is ``Scenario.paper().replace(plant=p)``: the
        controller's nominal leg is Winter's table for the paper's subject on every
        plant. On ``"opensim-human"`` that is the paper's own setting, a controller
        model that is not the musculoskeletal plant; to give the controller the model's
        extracted segments instead, ``sc.replace(leg=LegSpec(params=model_leg(sc)))``
        (:func:`exoctl.plants.opensim.model_leg`).

        Parameters
        ----------
        plant : str
            One of :data:`PLANTS`.

        Returns
        -------
        Scenario
            The AFOFTSMC run; use ``.replace(controller="csmc")`` etc. for the others.
        """
        return cls(
            controller="afoftsmc",
            params=Params(),
            leg=LegSpec(body_mass=PAPER_BODY_MASS, height=PAPER_HEIGHT),
            true_leg=None,
            plant=plant,
            substeps=DEFAULT_SUBSTEPS,
            reference=ReferenceSpec(
                path=None, harmonics=DEFAULT_HARMONICS, window=None, closed=True
            ),
            disturbance=DisturbanceSpec(kind="paper", amplitude=5.0, frequency=1.0),
            initial_error=(0.0, PAPER_KNEE_INITIAL_ERROR, 0.0, 0.0),
            dt=0.001,
            duration=3.0,
        )

    @classmethod
    def realistic(cls, plant: str = "continuous") -> Scenario:
        """Return the paper's setup on a plausible exoskeleton (``docs/realism.md`` gives
        every value's source).

        The paper's reference, leg, disturbance, gains and 1 kHz loop, plus: 14-bit
        encoders (:data:`REALISTIC_SENSING`, velocity from Levant's differentiator), one
        sample of computation delay and first-order motors (:data:`REALISTIC_ACTUATION`),
        the documented exoskeleton torque, rate and joint limits
        (:meth:`LimitsSpec.exoskeleton`) and joint friction (:data:`REALISTIC_JOINTS`,
        built-in plants only: with an OpenSim plant the friction is left out, the model
        has its own joints).

        Parameters
        ----------
        plant : str
            As in :meth:`paper`.

        Returns
        -------
        Scenario
        """
        base = cls.paper(plant=plant)
        return base.replace(
            sensing=REALISTIC_SENSING,
            actuation=REALISTIC_ACTUATION,
            limits=LimitsSpec.exoskeleton(),
            joints=REALISTIC_JOINTS if plants.get(plant).in_core else None,
        )

    def replace(self, **changes: Any) -> Scenario:
        """Return a validated copy with some fields changed.

        Parameters
        ----------
        **changes
            New values of :class:`Scenario` fields, e.g. ``controller="csmc"``.

        Returns
        -------
        Scenario

        Raises
        ------
        TypeError
            If a name is not a field of :class:`Scenario`.
        ConfigError
            If the result is invalid.
        """
        names = tuple(f.name for f in dataclasses.fields(self))
        unknown = [k for k in changes if k not in names]
        if unknown:
            raise TypeError(f"Scenario has no field {unknown[0]!r} (fields: {', '.join(names)})")
        return dataclasses.replace(self, **changes)

    # ----------------------------------------------------------------- derived values

    @property
    def n_steps(self) -> int:
        """Number of samples ``N = duration / dt`` (k = 0..N-1)."""
        return round(self.duration / self.dt)

    def core_params(self) -> dict[str, float | int | str | list[float]]:
        """Return the parameter overrides as ``exoctl._core.Job`` takes them.

        Returns
        -------
        dict
            A new dict; per-joint vectors are lists.
        """
        params = self.params
        assert isinstance(params, Params)  # __post_init__ stores a Params
        return params.to_core()

    @property
    def plant_leg(self) -> LegSpec:
        """The simulated plant's leg: `true_leg`, or `leg` when that is ``None``."""
        return self.leg if self.true_leg is None else self.true_leg

    @property
    def model_spec(self) -> ModelSpec:
        """The model plant's model: `model`, or the default :class:`ModelSpec` (subject01,
        right leg) when that is ``None``."""
        return ModelSpec() if self.model is None else self.model

    # ----------------------------------------------------------------- TOML

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario as nested plain data (the TOML document).

        Returns
        -------
        dict
            Only str, int, float, bool, list and dict values; ``None`` fields are left
            out.
        """
        return to_table(self)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "scenario",
        base_dir: Path | None = None,
    ) -> Scenario:
        """Build from nested plain data (see :meth:`to_dict`); missing keys take defaults.

        Parameters
        ----------
        data : mapping
            The document.
        source : str
            Name of the document (file name) for error messages.
        base_dir : Path, optional
            Directory against which relative paths (``reference.path``, ``model.path``) are
            resolved.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            On unknown keys (at any level) or invalid values; the message starts with
            `source` and names the table.
        """
        try:
            return from_table(cls, data, base_dir=base_dir)
        except _core.ConfigError as exc:
            raise prefixed(f"{source}:", exc) from None

    def to_toml(self) -> str:
        """Return the scenario as a TOML document; :meth:`from_toml` reads it back exactly.

        Returns
        -------
        str
        """
        return "# exoctl scenario\n" + tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(
        cls,
        text: str,
        *,
        source: str = "<toml>",
        base_dir: Path | None = None,
    ) -> Scenario:
        """Parse a TOML document written by :meth:`to_toml` (or by hand).

        Parameters
        ----------
        text : str
            The document.
        source : str
            Its name (file path) for error messages.
        base_dir : Path, optional
            Directory against which relative paths (``reference.path``, ``model.path``) are
            resolved.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            For malformed TOML (the message gives `source`, line and column), unknown
            keys or invalid values, or a `text` that is not a str.
        """
        if not isinstance(text, str):
            # bytes reached the parser's scan as a TypeError about `in <string>`.
            hint = (
                "; decode it (UTF-8) or use Scenario.load(path)" if isinstance(text, bytes) else ""
            )
            raise config_error(
                f"{source}: Scenario.from_toml needs the document as a str, got "
                f"{type(text).__name__}{hint}"
            )
        check_toml_nesting(text, source)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise config_error(f"{source}: invalid TOML: {exc}") from None
        return cls.from_dict(data, source=source, base_dir=base_dir)

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_toml` to `path` atomically (temporary file + rename).

        Parameters
        ----------
        path : str or Path
            Destination file.
        """
        atomic_write(Path(path), self.to_toml())

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read a scenario file; relative paths (``reference.path``, ``model.path``) are taken
        from its directory.

        Parameters
        ----------
        path : str or Path
            The TOML file.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            As :meth:`from_toml`; also if the file is not a regular UTF-8 file of at
            most 1 MiB, or nests arrays/inline tables deeper than 32 levels
            (:func:`exoctl._io.read_toml_text`).
        OSError
            If the file does not exist or cannot be opened.
        """

        path = Path(path)
        text = read_toml_text(path)  # ConfigError: not a regular UTF-8 file, too large
        return cls.from_toml(text, source=str(path), base_dir=path.parent)


#: The named presets, ``name -> constructor(plant=...)``: the one list that a study's or
#: tune file's ``base = "NAME"`` and ``exoctl paper --preset NAME`` accept.
PRESETS: dict[str, Callable[..., Scenario]] = {
    "paper": Scenario.paper,
    "realistic": Scenario.realistic,
}
