"""Scenario: every value one closed-loop run needs, as validated frozen dataclasses.

A :class:`Scenario` names the leg models (the controller's nominal model and the simulated
"true" plant), the controller and its parameter overrides, the reference trajectory, the
external disturbance, the initial tracking error and the time grid. It round-trips exactly
through TOML (:meth:`Scenario.to_toml` / :meth:`Scenario.from_toml`, :meth:`Scenario.save` /
:meth:`Scenario.load`).

:meth:`Scenario.paper` is the paper's Section 4 setup. The paper leaves several values out
(see ``NOTES.md``); the choices made here are:

- Leg: Winter's anthropometric table for the paper's subject, 72.6 kg and 1.814 m, with no
  exoskeleton links (their masses are not given; NOTES item 1). The plant is the same leg.
- Reference: the bundled stride of OpenSim's subject01 (NOTES item 14), fitted with
  :data:`exoctl.reference.DEFAULT_HARMONICS` harmonics, repeated periodically.
- Disturbance: eq. (53), ``[5 sin k, -5 sin k]`` N·m with ``k`` the step index (NOTES
  item 15).
- Initial error: ``e0 = x_d(0) - x(0) = (0, 0.0529, 0, 0)`` (rad, rad, rad/s, rad/s).
  The initial conditions are not given, but Table 1 reports the same knee maximum error,
  0.0529 rad, for all three controllers: read here as an initial knee error, which is then
  the maximum of ``|e|`` for any controller that reduces it (NOTES item 16).
- Time grid: ``dt = 0.001`` s, ``duration = 3.0`` s (Section 4), so ``N = 3000`` samples.
- Controller gains: ``exoctl._core.controller_defaults`` (the paper's values and the
  documented gap-fillers); :attr:`Scenario.params` holds only overrides.
"""

from __future__ import annotations

import dataclasses
import numbers
import os
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import tomli_w

from exoctl import _validate as v
from exoctl._core import DEFAULT_SUBSTEPS
from exoctl._validate import config_error
from exoctl.reference import (
    DEFAULT_HARMONICS,
    FourierSeries,
    GaitSamples,
    fit_cycle,
    load,
)

if TYPE_CHECKING:
    from exoctl._core import Leg

__all__ = [
    "CONTROLLERS",
    "DISTURBANCES",
    "PLANTS",
    "DisturbanceSpec",
    "ExoLinks",
    "LegParams",
    "LegScale",
    "LegSpec",
    "LimitsSpec",
    "Params",
    "ReferenceSpec",
    "Scenario",
]

#: Controller names understood by the core, in the order of the paper's Table 1.
CONTROLLERS = ("afoftsmc", "csmc", "ftsmc")
#: Plant models: RK4 integration of the continuous dynamics, the paper's discrete model, or
#: an OpenSim model in co-simulation (optional dependency; see :mod:`exoctl.opensim_plant`).
PLANTS = ("continuous", "discrete", "opensim-leg", "opensim-human")
#: Disturbance kinds; see :class:`DisturbanceSpec`.
DISTURBANCES = ("none", "paper", "sin_time")

#: The paper's subject (Section 4): body mass in kg and height in m.
PAPER_BODY_MASS = 72.6
PAPER_HEIGHT = 1.814
#: Table 1's knee maximum error, shared by all three controllers (NOTES item 16), rad.
PAPER_KNEE_INITIAL_ERROR = 0.0529

#: A stored controller parameter value; per-joint vectors are tuples.
ParamValue = float | int | str | tuple[float, ...]
#: What :class:`Scenario` accepts for a parameter value (lists become tuples).
ParamInput = float | int | str | Sequence[float]
_T = TypeVar("_T")


# --------------------------------------------------------------------------- helpers


def _check_keys(table: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        place = f"[{where}] " if where else ""
        raise config_error(f"{place}unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")


def _table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise config_error(f"[{where}] must be a table, got {type(value).__name__}")
    return value


def _prefixed(prefix: str, build: Callable[[], _T]) -> _T:
    """Run `build()`; re-raise a ConfigError with `prefix` in front of its message."""
    from exoctl._core import ConfigError

    try:
        return build()
    except ConfigError as exc:
        raise config_error(f"{prefix} {exc}") from None


def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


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

    def to_core(self) -> dict[str, float | int | str | list[float]]:
        """Return a plain dict for ``exoctl._core.simulate`` (tuples become lists)."""
        return {k: list(x) if isinstance(x, tuple) else x for k, x in self._data.items()}


# --------------------------------------------------------------------------- legs


@dataclass(frozen=True)
class LegParams:
    """Explicit physical parameters of the two-link leg (SI units).

    Segment 1 is the thigh, segment 2 the shank with the foot lumped in; inertias are
    about each segment's own centre of mass, about the sagittal axis.

    Attributes
    ----------
    m1, m2 : float
        Segment masses, kg.
    l1, l2 : float
        Segment lengths, m.
    lc1, lc2 : float
        Distance of each segment's COM from its proximal joint, m (``0 < lc <= l``).
    i1, i2 : float
        Moments of inertia about the COMs, kg·m².
    g : float
        Gravitational acceleration, m/s² (default 9.81).
    """

    m1: float
    m2: float
    l1: float
    l2: float
    lc1: float
    lc2: float
    i1: float
    i2: float
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2", "lc1", "lc2", "i1", "i2"):
            object.__setattr__(
                self,
                name,
                v.real(f"LegParams.{name}", getattr(self, name), positive=True),
            )
        object.__setattr__(self, "g", v.real("LegParams.g", self.g, non_negative=True))

    def to_dict(self) -> dict[str, float]:
        """Return the parameters as a dict (the ``[leg.params]`` table)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "leg.params") -> LegParams:
        """Build from a dict, rejecting unknown and missing keys.

        Parameters
        ----------
        table : mapping
            Keys ``m1 m2 l1 l2 lc1 lc2 i1 i2`` and optionally ``g``.
        where : str
            Name of the table, for error messages.

        Returns
        -------
        LegParams

        Raises
        ------
        ConfigError
            On unknown or missing keys or invalid values.
        """
        table = _table(table, where)
        names = _field_names(cls)
        _check_keys(table, names, where)
        missing = [n for n in names[:-1] if n not in table]
        if missing:
            raise config_error(f"[{where}] missing key {missing[0]!r}")
        return _prefixed(f"[{where}]", lambda: cls(**table))


@dataclass(frozen=True)
class ExoLinks:
    """Exoskeleton links rigidly attached to the thigh and the shank.

    Each link adds its mass; the segment's COM and inertia follow the parallel-axis
    theorem (done by :meth:`exoctl.Leg.with_exo`). Zero mass means no link.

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
        for name in _field_names(type(self)):
            object.__setattr__(
                self,
                name,
                v.real(f"ExoLinks.{name}", getattr(self, name), non_negative=True),
            )

    def to_dict(self) -> dict[str, float]:
        """Return the link parameters as a dict (the ``[leg.exo]`` table)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "leg.exo") -> ExoLinks:
        """Build from a dict, rejecting unknown keys (missing keys default to 0).

        Parameters
        ----------
        table : mapping
            Any of the six link parameters.
        where : str
            Name of the table, for error messages.

        Returns
        -------
        ExoLinks

        Raises
        ------
        ConfigError
            On unknown keys or invalid values.
        """
        table = _table(table, where)
        _check_keys(table, _field_names(cls), where)
        return _prefixed(f"[{where}]", lambda: cls(**table))


@dataclass(frozen=True)
class LegScale:
    """Factors applied to a leg's segments (the ``[leg.scale]`` / ``[true_leg.scale]`` table).

    Masses and inertias are multiplied by `mass`; lengths (``l1 l2 lc1 lc2``) by `length`
    and inertias by ``length**2`` (a geometrically similar segment); inertias also by
    `inertia`. Applied to the segments before any exoskeleton links are added. Used to
    model a plant that differs from the controller's nominal leg, e.g. ±20 % mass.

    Attributes
    ----------
    mass, length, inertia : float
        Positive factors; 1.0 leaves the leg unchanged.
    """

    mass: float = 1.0
    length: float = 1.0
    inertia: float = 1.0

    def __post_init__(self) -> None:
        for name in _field_names(type(self)):
            value = v.real(f"LegScale.{name}", getattr(self, name), positive=True)
            object.__setattr__(self, name, value)

    @property
    def is_identity(self) -> bool:
        """True when every factor is 1 (the leg is unchanged)."""
        return self.mass == 1.0 and self.length == 1.0 and self.inertia == 1.0

    def apply(self, leg: dict[str, float]) -> dict[str, float]:
        """Return scaled segment parameters (keys of :meth:`exoctl.LegParams.to_dict`)."""
        out = dict(leg)
        for key in ("m1", "m2"):
            out[key] = leg[key] * self.mass
        for key in ("l1", "l2", "lc1", "lc2"):
            out[key] = leg[key] * self.length
        for key in ("i1", "i2"):
            out[key] = leg[key] * self.mass * self.length**2 * self.inertia
        return out


@dataclass(frozen=True)
class LegSpec:
    """How to build a :class:`exoctl.Leg`: Winter's table or explicit parameters, plus links.

    Give either `body_mass` and `height` (Winter's anthropometric table; both default to
    the paper's subject, 72.6 kg and 1.814 m) or `params`, not both.

    Attributes
    ----------
    body_mass : float or None
        Body mass in kg for Winter's table; ``None`` with `params` set.
    height : float or None
        Body height in m for Winter's table; ``None`` with `params` set.
    params : LegParams or None
        Explicit segment parameters instead of Winter's table.
    exo : ExoLinks or None
        Exoskeleton links added to the segments; ``None`` for the bare leg.
    scale : LegScale
        Factors on the segments' masses, lengths and inertias (default: none), applied
        before the links; see :class:`LegScale`.

    Raises
    ------
    ConfigError
        If both Winter inputs and `params` are given, or the leg does not build.
    """

    body_mass: float | None = None
    height: float | None = None
    params: LegParams | None = None
    exo: ExoLinks | None = None
    scale: LegScale = field(default_factory=LegScale)

    _KEYS: ClassVar[tuple[str, ...]] = ("body_mass", "height", "params", "exo", "scale")

    def __post_init__(self) -> None:
        if self.params is not None:
            if not isinstance(self.params, LegParams):
                raise config_error(
                    f"LegSpec.params must be a LegParams, got {type(self.params).__name__}"
                )
            if self.body_mass is not None or self.height is not None:
                raise config_error(
                    "LegSpec: give either body_mass/height (Winter's table) or params "
                    "(explicit segments), not both"
                )
        else:
            mass = PAPER_BODY_MASS if self.body_mass is None else self.body_mass
            height = PAPER_HEIGHT if self.height is None else self.height
            object.__setattr__(self, "body_mass", v.real("LegSpec.body_mass", mass, positive=True))
            object.__setattr__(self, "height", v.real("LegSpec.height", height, positive=True))
        if self.exo is not None and not isinstance(self.exo, ExoLinks):
            raise config_error(f"LegSpec.exo must be an ExoLinks, got {type(self.exo).__name__}")
        if not isinstance(self.scale, LegScale):
            raise config_error(f"LegSpec.scale must be a LegScale, got {type(self.scale).__name__}")
        self.build()  # the core's checks (e.g. lc <= l, link COM within the segment)

    def build(self) -> Leg:
        """Build the core's leg model.

        Returns
        -------
        exoctl.Leg

        Raises
        ------
        ConfigError
            If the core rejects a parameter (message prefixed with ``LegSpec``).
        """
        from exoctl import _core

        def make() -> Leg:
            if self.params is not None:
                leg = _core.Leg(**self.params.to_dict())
            else:
                assert self.body_mass is not None and self.height is not None
                leg = _core.Leg.winter(self.body_mass, self.height)
            if not self.scale.is_identity:
                leg = _core.Leg(**self.scale.apply(leg.to_dict()))
            if self.exo is not None:
                leg = leg.with_exo(**self.exo.to_dict())
            return leg

        return _prefixed("LegSpec:", make)

    def to_dict(self) -> dict[str, Any]:
        """Return the TOML table for this leg (keys that are ``None`` are left out)."""
        out: dict[str, Any] = {}
        if self.params is None:
            out["body_mass"] = self.body_mass
            out["height"] = self.height
        else:
            out["params"] = self.params.to_dict()
        if self.exo is not None:
            out["exo"] = self.exo.to_dict()
        if not self.scale.is_identity:
            out["scale"] = dataclasses.asdict(self.scale)
        return out

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "leg") -> LegSpec:
        """Build from a TOML table (see :meth:`to_dict`), rejecting unknown keys.

        Parameters
        ----------
        table : mapping
            Keys ``body_mass``, ``height``, ``params`` (table), ``exo`` (table), ``scale``
            (table: ``mass``, ``length``, ``inertia``).
        where : str
            Name of the table, for error messages.

        Returns
        -------
        LegSpec

        Raises
        ------
        ConfigError
            On unknown keys or invalid values.
        """
        table = _table(table, where)
        _check_keys(table, cls._KEYS, where)
        params = table.get("params")
        exo = table.get("exo")
        built_params = None if params is None else LegParams.from_dict(params, f"{where}.params")
        built_exo = None if exo is None else ExoLinks.from_dict(exo, f"{where}.exo")
        scale = _table(table.get("scale", {}), f"{where}.scale")
        _check_keys(scale, _field_names(LegScale), f"{where}.scale")
        built_scale = _prefixed(f"[{where}.scale]", lambda: LegScale(**scale))
        return _prefixed(
            f"[{where}]",
            lambda: cls(
                body_mass=table.get("body_mass"),
                height=table.get("height"),
                params=built_params,
                exo=built_exo,
                scale=built_scale,
            ),
        )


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
        Fourier harmonics of the periodic fit (>= 1).
    window : (float, float) or None
        Time window, in s, that holds exactly one stride (needed for a long trial such
        as OpenSim's ``subject01_walk_IK.mot``); ``None`` uses every sample.
    closed : bool
        ``True`` if the last sample is the start of the next cycle (as in the bundled
        stride); it is dropped before the fit. See :func:`exoctl.reference.fit_cycle`.
    """

    path: str | None = None
    harmonics: int = DEFAULT_HARMONICS
    window: tuple[float, float] | None = None
    closed: bool = True

    def __post_init__(self) -> None:
        if self.path is not None:
            if isinstance(self.path, os.PathLike):
                object.__setattr__(self, "path", os.fspath(self.path))
            elif not isinstance(self.path, str) or not self.path:
                raise config_error(
                    f"ReferenceSpec.path must be a non-empty string or None, got {self.path!r}"
                )
        object.__setattr__(
            self,
            "harmonics",
            v.integer("ReferenceSpec.harmonics", self.harmonics, minimum=1),
        )
        if self.window is not None:
            w = v.real_vector("ReferenceSpec.window", self.window, 2)
            if not w[0] < w[1]:
                raise config_error(f"ReferenceSpec.window must have start < stop, got {w}")
            object.__setattr__(self, "window", w)
        if not isinstance(self.closed, bool):
            raise config_error(f"ReferenceSpec.closed must be true or false, got {self.closed!r}")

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
        return load(self.path, window=self.window)

    def series(self) -> FourierSeries:
        """Load and fit the reference: a periodic series with analytic derivatives.

        Returns
        -------
        FourierSeries
            ``t = 0`` is the first sample (the heel strike for the bundled stride).
        """
        return fit_cycle(self.samples(), self.harmonics, closed=self.closed)

    def to_dict(self) -> dict[str, Any]:
        """Return the ``[reference]`` TOML table (``None`` values are left out)."""
        out: dict[str, Any] = {}
        if self.path is not None:
            out["path"] = self.path
        out["harmonics"] = self.harmonics
        if self.window is not None:
            out["window"] = list(self.window)
        out["closed"] = self.closed
        return out

    @classmethod
    def from_dict(
        cls,
        table: Mapping[str, Any],
        where: str = "reference",
        base_dir: Path | None = None,
    ) -> ReferenceSpec:
        """Build from a TOML table, rejecting unknown keys.

        Parameters
        ----------
        table : mapping
            Keys ``path``, ``harmonics``, ``window``, ``closed``.
        where : str
            Name of the table, for error messages.
        base_dir : Path, optional
            Directory against which a relative `path` is resolved.

        Returns
        -------
        ReferenceSpec
        """
        table = dict(_table(table, where))
        _check_keys(table, _field_names(cls), where)
        path = table.get("path")
        if base_dir is not None and isinstance(path, str) and path and not Path(path).is_absolute():
            table["path"] = str((base_dir / path).resolve())
        return _prefixed(f"[{where}]", lambda: cls(**table))


# --------------------------------------------------------------------------- disturbance


@dataclass(frozen=True)
class DisturbanceSpec:
    """External joint-torque disturbance added to the plant input.

    Attributes
    ----------
    kind : {"none", "paper", "sin_time"}
        ``"paper"``: eq. (53), ``[A sin k, -A sin k]`` N·m with ``k`` the step index
        (NOTES item 15). ``"sin_time"``: ``[A sin(2 pi f t), -A sin(2 pi f t)]``.
        ``"none"``: no disturbance.
    amplitude : float
        ``A`` in N·m (>= 0); the paper uses 5.
    frequency : float
        ``f`` in Hz (>= 0), used by ``"sin_time"`` only.
    """

    kind: str = "paper"
    amplitude: float = 5.0
    frequency: float = 1.0

    def __post_init__(self) -> None:
        v.choice("DisturbanceSpec.kind", self.kind, DISTURBANCES)
        object.__setattr__(
            self,
            "amplitude",
            v.real("DisturbanceSpec.amplitude", self.amplitude, non_negative=True),
        )
        object.__setattr__(
            self,
            "frequency",
            v.real("DisturbanceSpec.frequency", self.frequency, non_negative=True),
        )

    @classmethod
    def none(cls) -> DisturbanceSpec:
        """No disturbance."""
        return cls(kind="none", amplitude=0.0)

    def to_dict(self) -> dict[str, Any]:
        """Return the ``[disturbance]`` TOML table."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "disturbance") -> DisturbanceSpec:
        """Build from a TOML table, rejecting unknown keys (missing keys take defaults)."""
        table = _table(table, where)
        _check_keys(table, _field_names(cls), where)
        return _prefixed(f"[{where}]", lambda: cls(**table))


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
        Largest ``|tau|`` per joint (hip, knee), N·m, > 0.
    max_rate : tuple of 2 floats or None
        Largest ``|tau(k) - tau(k-1)| / dt`` per joint, N·m/s, > 0.
    joint_min, joint_max : tuple of 2 floats or None
        Joint range (hip, knee) in rad, knee flexion negative; both or neither.
    """

    max_torque: tuple[float, float] | None = None
    max_rate: tuple[float, float] | None = None
    joint_min: tuple[float, float] | None = None
    joint_max: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("max_torque", "max_rate", "joint_min", "joint_max"):
            value = getattr(self, name)
            if value is None:
                continue
            positive = name.startswith("max_")
            checked = v.real_vector(f"LimitsSpec.{name}", value, 2, positive=positive)
            object.__setattr__(self, name, checked)
        if (self.joint_min is None) != (self.joint_max is None):
            raise config_error("LimitsSpec.joint_min and joint_max must be given together")
        if self.joint_min is not None and self.joint_max is not None:
            for lo, hi in zip(self.joint_min, self.joint_max, strict=True):
                if not lo < hi:
                    raise config_error(
                        f"LimitsSpec.joint_min {self.joint_min} must be below joint_max "
                        f"{self.joint_max} at both joints"
                    )

    @classmethod
    def exoskeleton(cls) -> LimitsSpec:
        """The documented exoskeleton profile (``docs/reliability.md``), from the core."""
        from exoctl import _core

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
        return all(getattr(self, k) is None for k in _field_names(type(self)))

    def to_core(self) -> dict[str, list[float] | None]:
        """Keyword arguments for ``exoctl._core.simulate``."""
        return {
            k: None if getattr(self, k) is None else list(getattr(self, k))
            for k in _field_names(type(self))
        }

    def to_dict(self) -> dict[str, Any]:
        """Return the ``[limits]`` TOML table (unset limits left out)."""
        return {k: list(val) for k, val in self.to_core().items() if val is not None}

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "limits") -> LimitsSpec:
        """Build from a TOML table, rejecting unknown keys (missing keys: no limit)."""
        table = _table(table, where)
        _check_keys(table, _field_names(cls), where)
        return _prefixed(f"[{where}]", lambda: cls(**table))


# --------------------------------------------------------------------------- scenario


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs. Defaults are the paper's setup.

    Attributes
    ----------
    controller : {"afoftsmc", "csmc", "ftsmc"}
        The sliding-mode controller.
    params : Params
        Overrides of ``exoctl._core.controller_defaults(controller)``; keys must be that
        controller's parameters. Per-joint vectors are stored as tuples of 2 floats; a
        single number sets both joints.
    leg : LegSpec
        The controller's nominal model.
    true_leg : LegSpec or None
        The simulated plant; ``None`` means the nominal leg (no model mismatch).
    plant : {"continuous", "discrete", "opensim-leg", "opensim-human"}
        ``"continuous"``: RK4 integration of the Lagrangian dynamics with zero-order-hold
        torque; ``"discrete"``: the paper's discrete Lagrangian model, eq. (7);
        ``"opensim-leg"``: the plant leg as an OpenSim model; ``"opensim-human"``: OpenSim's
        subject01 musculoskeletal model, whose plant is the model itself (`true_leg` must be
        ``None``). The OpenSim plants need ``pip install "exoctl[opensim]"``; see
        :mod:`exoctl.opensim_plant`.
    substeps : int
        RK4 substeps per control step (continuous plant only), >= 1.
    reference : ReferenceSpec
        Reference trajectory.
    disturbance : DisturbanceSpec
        External torque disturbance.
    initial_error : tuple of 4 floats
        ``e0 = x_d(0) - x(0)`` for ``x = (q1, q2, qd1, qd2)``, in rad and rad/s.
        Default ``(0, 0.0529, 0, 0)``: Table 1's knee maximum error read as an initial
        knee error (NOTES item 16).
    dt : float
        Control period ``T`` in s (> 0).
    duration : float
        Run length in s; must be a whole number of steps, ``N = duration / dt``.
    limits : LimitsSpec
        Actuator and joint limits; none by default (the paper has none).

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

    _SCALARS: ClassVar[tuple[str, ...]] = (
        "controller",
        "plant",
        "substeps",
        "dt",
        "duration",
        "initial_error",
    )

    def __post_init__(self) -> None:
        v.choice("Scenario.controller", self.controller, CONTROLLERS)
        v.choice("Scenario.plant", self.plant, PLANTS)
        object.__setattr__(
            self, "substeps", v.integer("Scenario.substeps", self.substeps, minimum=1)
        )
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
        if self.true_leg is not None and not isinstance(self.true_leg, LegSpec):
            raise config_error(
                f"Scenario.true_leg must be a LegSpec or None, got {type(self.true_leg).__name__}"
            )
        if self.true_leg is not None and self.plant == "opensim-human":
            raise config_error(
                "Scenario.true_leg must be None with plant 'opensim-human' (the plant is the "
                "OpenSim model itself)"
            )
        e0 = v.real_vector("Scenario.initial_error", self.initial_error, 4)
        object.__setattr__(self, "initial_error", e0)
        dt = v.real("Scenario.dt", self.dt, positive=True)
        duration = v.real("Scenario.duration", self.duration, positive=True)
        steps = round(duration / dt)
        if steps < 1 or abs(steps * dt - duration) > 1e-9 * duration:
            raise config_error(
                f"Scenario.duration ({duration!r} s) must be a whole, positive number of "
                f"steps of dt = {dt!r} s"
            )
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "params", self._check_params(self.params))

    def _check_params(self, params: Any) -> Params:
        from exoctl import _core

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
        try:
            _core.check_controller(self.controller, dict(Params(out).to_core()), self.dt)
        except _core.ConfigError as exc:
            raise config_error(f"controller {self.controller!r}: {exc}") from None
        return Params(out)

    # ----------------------------------------------------------------- constructors

    @classmethod
    def paper(cls, plant: str = "continuous") -> Scenario:
        """Return the paper's Section 4 setup, every value named (see the module docstring).

        Parameters
        ----------
        plant : str
            One of :data:`PLANTS`. With ``"opensim-human"`` the controller's nominal leg is
            the one extracted from the OpenSim model
            (:func:`exoctl.opensim_plant.subject01_leg`, needs ``opensim``); with any other
            plant it is Winter's leg.

        Returns
        -------
        Scenario
            The AFOFTSMC run; use ``.replace(controller="csmc")`` etc. for the others.
        """
        v.choice("Scenario.plant", plant, PLANTS)
        leg = LegSpec(body_mass=PAPER_BODY_MASS, height=PAPER_HEIGHT, params=None, exo=None)
        if plant == "opensim-human":
            from exoctl.opensim_plant import subject01_leg

            leg = LegSpec(params=subject01_leg())
        return cls(
            controller="afoftsmc",
            params=Params(),
            leg=leg,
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
        names = _field_names(type(self))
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
        """Return the parameter overrides as ``exoctl._core.simulate`` takes them.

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

    # ----------------------------------------------------------------- TOML

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario as nested plain data (the TOML document).

        Returns
        -------
        dict
            Only str, int, float, bool, list and dict values; ``None`` fields are left
            out.
        """
        out: dict[str, Any] = {
            "controller": self.controller,
            "plant": self.plant,
            "substeps": self.substeps,
            "dt": self.dt,
            "duration": self.duration,
            "initial_error": list(self.initial_error),
            "params": self.core_params(),
            "leg": self.leg.to_dict(),
        }
        if self.true_leg is not None:
            out["true_leg"] = self.true_leg.to_dict()
        out["reference"] = self.reference.to_dict()
        out["disturbance"] = self.disturbance.to_dict()
        if not self.limits.is_none:
            out["limits"] = self.limits.to_dict()
        return out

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
            Directory against which a relative ``reference.path`` is resolved.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            On unknown keys (at any level) or invalid values; the message starts with
            `source` and names the table.
        """
        return _prefixed(f"{source}:", lambda: cls._from_dict(data, base_dir))

    @classmethod
    def _from_dict(cls, data: Mapping[str, Any], base_dir: Path | None) -> Scenario:
        allowed = (
            *cls._SCALARS,
            "params",
            "leg",
            "true_leg",
            "reference",
            "disturbance",
            "limits",
        )
        _check_keys(data, allowed, "")
        kwargs: dict[str, Any] = {k: data[k] for k in cls._SCALARS if k in data}
        if "params" in data:
            kwargs["params"] = _table(data["params"], "params")
        if "leg" in data:
            kwargs["leg"] = LegSpec.from_dict(data["leg"], "leg")
        if "true_leg" in data:
            kwargs["true_leg"] = LegSpec.from_dict(data["true_leg"], "true_leg")
        if "reference" in data:
            kwargs["reference"] = ReferenceSpec.from_dict(data["reference"], "reference", base_dir)
        if "disturbance" in data:
            kwargs["disturbance"] = DisturbanceSpec.from_dict(data["disturbance"], "disturbance")
        if "limits" in data:
            kwargs["limits"] = LimitsSpec.from_dict(data["limits"], "limits")
        return cls(**kwargs)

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
            Directory against which a relative ``reference.path`` is resolved.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            For malformed TOML (the message gives `source`, line and column), unknown
            keys or invalid values.
        """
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
        from exoctl._io import atomic_write

        atomic_write(Path(path), self.to_toml())

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read a scenario file; a relative ``reference.path`` is taken from its directory.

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
            As :meth:`from_toml`.
        OSError
            If the file cannot be read.
        """
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        return cls.from_toml(text, source=str(path), base_dir=path.parent)
