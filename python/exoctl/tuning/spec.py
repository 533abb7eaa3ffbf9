"""The tune file: a base scenario, controllers, search spaces, objective and conditions.

A tune file (TOML) holds ``base`` (resolved as a study's ``base``: a preset name such as
``"realistic"``, a scenario file relative to the tune file, or an inline ``[base]``
table), a ``[tune]`` table, an ``[objective]`` table, one ``[space.CONTROLLER]`` table
per tuned controller and two condition sets, ``[train]`` and ``[heldout]``, each a
study's seed, samples and ``[[train.factors]]`` / ``[[heldout.factors]]`` in the study
file's factor syntax (:mod:`exoctl.study.spec`). The format is documented in ``docs/tuning.md``.

Each candidate of a controller is evaluated on every condition of a set: the set's
factors plus one ``zip`` factor over the candidates' gains make one
:class:`exoctl.Study`, run by :func:`exoctl.run_study` (the core's batch, resumable
chunks). Nothing here simulates.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exoctl._io import read_toml_text
from exoctl._validate import config_error, shown
from exoctl.scenario import CONTROLLERS, Scenario
from exoctl.study.spec import (
    DRAWN_KINDS,
    MAX_CHUNK_SIZE,
    MAX_INT,
    MAX_RUNS,
    Study,
    apply_path,
    check_name,
)

__all__ = ["OBJECTIVE_TERMS", "SAMPLERS", "ConditionSet", "Gain", "Objective", "TuneSpec"]

#: Samplers: optuna's TPE (the default) and CMA-ES (needs the ``cmaes`` package).
SAMPLERS = ("tpe", "cmaes")
#: Torque-rate terms of the objective: engine metric columns summed over both joints.
OBJECTIVE_TERMS = {"chattering": "chattering", "peak_dtau": "peak_dtau"}
_TOP_KEYS = ("base", "tune", "objective", "space", "train", "heldout")
_TUNE_KEYS = ("name", "seed", "trials", "batch", "sampler", "controllers", "startup", "chunk_size")
_OBJECTIVE_KEYS = ("torque_rate", "weight", "failure_cost")
_GAIN_KEYS = ("low", "high", "log")
_SET_KEYS = ("seed", "samples", "factors")
_GAIN_NAME = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Gain:
    """One tuned gain of one controller.

    Attributes
    ----------
    name : str
        The ``[space.CONTROLLER]`` key: a parameter (``q_c``: every joint the same value)
        or one joint of a per-joint parameter (``"c[1]"``: the knee).
    low, high : float or int
        Bounds, inclusive.
    log : bool
        Sample on a log scale.
    integer : bool
        An integer parameter (``memory``, ``m``).
    """

    name: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    @property
    def field(self) -> str:
        """The study field path, ``params.NAME``."""
        return f"params.{self.name}"


@dataclass(frozen=True)
class Objective:
    """The objective, minimised: the mean over conditions of each condition's cost.

    A finished condition costs ``hip_rmse + knee_rmse + weight * (hip_X + knee_X)``
    (X the torque-rate term), at most `failure_cost`; a failed one (``diverged``,
    ``joint_limit``, ``config_error``) costs `failure_cost`, the worst value a condition
    can have.

    Attributes
    ----------
    torque_rate : {"chattering", "peak_dtau"}
        ``chattering``: mean ``|tau(k) - tau(k-1)|`` (N·m per step); ``peak_dtau``:
        ``max |tau(k) - tau(k-1)| / T`` (N·m/s).
    weight : float
        rad per unit of the torque-rate term (>= 0).
    failure_cost : float
        rad (> 0).
    """

    torque_rate: str = "chattering"
    weight: float = 1e-3
    failure_cost: float = 10.0

    def describe(self) -> str:
        """One line: the formula with the numbers."""
        return (
            f"mean over conditions of min({self.failure_cost:g}, hip_rmse + knee_rmse + "
            f"{self.weight:g} * (hip_{self.torque_rate} + knee_{self.torque_rate})); "
            f"a failed condition costs {self.failure_cost:g}"
        )


@dataclass(frozen=True)
class ConditionSet:
    """``[train]`` or ``[heldout]``: the conditions each candidate runs on.

    Attributes
    ----------
    label : str
        ``"train"`` or ``"heldout"``.
    seed : int
        The study seed of the set's draws.
    samples : int or None
        Draws of the set's drawn factors.
    factors : tuple of dict
        Study ``[[factors]]`` entries.
    count : int
        Conditions (runs per candidate).
    """

    label: str
    seed: int
    samples: int | None
    factors: tuple[Mapping[str, Any], ...]
    count: int = 0


def _int(value: Any, what: str, minimum: int | None, maximum: int = MAX_INT) -> int:
    # At most MAX_INT by default: every integer here ends in a study's int64 table (a
    # seed, an integer gain) or counts runs.
    if isinstance(value, bool) or not isinstance(value, int):
        least = "" if minimum is None else f" >= {minimum}"
        raise ValueError(f"{what} must be an integer{least}, got {shown(value)}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {shown(value)}")
    if value > maximum or value < -MAX_INT - 1:
        raise ValueError(f"{what} must be an integer <= {maximum:,}, got {shown(value)}")
    return value


def _real(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, got {shown(value)}")
    return float(value)


def _unknown(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    bad = [k for k in table if k not in allowed]
    if bad:
        close = difflib.get_close_matches(bad[0], allowed, n=1)
        hint = f" (did you mean {shown(close[0])}?)" if close else ""
        raise ValueError(
            f"{where} unknown key {shown(bad[0])}{hint}; allowed: {', '.join(allowed)}"
        )


def _table(data: Mapping[str, Any], key: str, required: bool = False) -> Mapping[str, Any]:
    value = data.get(key)
    if value is None:
        if required:
            raise ValueError(f"[{key}] is missing")
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"[{key}] must be a table")
    return value


class TuneSpec:
    """A tune file, checked: what to tune, against what, on which conditions.

    Build with :meth:`load` or :meth:`from_dict`; run with :func:`exoctl.tune`.

    Attributes
    ----------
    name : str
    seed : int
        Seeds each controller's sampler (with the controller's name).
    trials : int
        Candidates per controller (the starting gains are evaluated besides them).
    batch : int
        Candidates asked of the sampler at once and run as one study.
    sampler : {"tpe", "cmaes"}
    startup : int
        Random candidates before the sampler models (TPE's ``n_startup_trials``).
    chunk_size : int
        Runs per chunk of the studies.
    controllers : tuple of str
    spaces : dict of str to tuple of Gain
    objective : Objective
    train, heldout : ConditionSet
    base : Scenario
    digest : str
        SHA-256 of the tune's content (the parsed file, trials and seed as used): equal
        for a rerun of the same tune, which may then replace its own outputs.
    source : str
        The file's name, for messages.
    base_dir : Path or None
        Directory of the file (relative paths in it are resolved against it).
    path : Path or None
    """

    def __init__(
        self,
        data: Mapping[str, Any],
        *,
        source: str = "<tune>",
        base_dir: Path | None = None,
        trials: int | None = None,
        seed: int | None = None,
        path: Path | None = None,
    ) -> None:
        self.source = source
        self.base_dir = base_dir
        self.path = path
        try:
            self._build(data, trials, seed)
        except ValueError as exc:
            from exoctl._core import ConfigError

            if isinstance(exc, ConfigError) and str(exc).startswith(source):
                raise
            raise config_error(f"{source}: {exc}") from None
        # The parsed document, not the text: comments and layout do not make another tune.
        doc = {"data": data, "trials": self.trials, "seed": self.seed}
        canonical = json.dumps(doc, sort_keys=True, default=repr, separators=(",", ":"))
        self.digest = hashlib.sha256(canonical.encode()).hexdigest()

    # ----------------------------------------------------------------- parsing

    def _build(self, data: Mapping[str, Any], trials: int | None, seed: int | None) -> None:
        _unknown(data, _TOP_KEYS, "top level:")
        # The base is resolved exactly as a study's (same names, same messages).
        self.base = Study.from_dict(
            {"base": data.get("base", "paper")}, source=self.source, base_dir=self.base_dir
        ).base
        tune = _table(data, "tune")
        _unknown(tune, _TUNE_KEYS, "[tune]")
        self.name = tune.get("name", Path(self.source).stem if self.path else "tune")
        check_name(self.name, "[tune] name")
        given_seed = tune.get("seed", 0) if seed is None else seed
        # MAX_INT - 1: the held-out set's seed defaults to this one + 1.
        self.seed = _int(given_seed, "seed" if seed is not None else "[tune] seed", 0, MAX_INT - 1)
        given = tune.get("trials", 32) if trials is None else trials
        self.trials = _int(given, "trials" if trials is not None else "[tune] trials", 1)
        self.batch = _int(tune.get("batch", 8), "[tune] batch", 1)
        self.startup = _int(tune.get("startup", 10), "[tune] startup", 0)
        self.chunk_size = _int(tune.get("chunk_size", 256), "[tune] chunk_size", 1, MAX_CHUNK_SIZE)
        self.sampler = tune.get("sampler", "tpe")
        if self.sampler not in SAMPLERS:
            raise ValueError(
                f"[tune] sampler must be one of {', '.join(SAMPLERS)}, got {shown(self.sampler)}"
            )
        self.objective = self._objective(_table(data, "objective"))
        spaces = _table(data, "space", required=True)
        controllers = tune.get("controllers", list(spaces))
        if (
            not isinstance(controllers, list)
            or not controllers
            or not all(isinstance(c, str) for c in controllers)
        ):
            raise ValueError(
                f"[tune] controllers must be a non-empty list of names, got {shown(controllers)}"
            )
        controllers = [c.lower() for c in controllers]
        for c in controllers:
            if c not in CONTROLLERS:
                raise ValueError(
                    f"[tune] controllers: {shown(c)} is not a controller (controllers: "
                    f"{', '.join(CONTROLLERS)})"
                )
        if len(set(controllers)) != len(controllers):
            raise ValueError(f"[tune] controllers repeat a name: {shown(controllers)}")
        self.controllers = tuple(controllers)
        for c in spaces:
            if c not in self.controllers:
                raise ValueError(f"[space.{c}] names a controller not in [tune] controllers")
        self.spaces = {c: self._space(c, spaces.get(c)) for c in self.controllers}
        tuned = {g.field for gains in self.spaces.values() for g in gains}
        self.train = self._conditions(data, "train", self.seed, tuned)
        self.heldout = self._conditions(data, "heldout", self.seed + 1, tuned)
        runs = self.trials * self.train.count
        if runs > MAX_RUNS:
            raise ValueError(
                f"[tune] trials = {self.trials:,} on {self.train.count} training conditions "
                f"are {runs:,} runs per controller, more than a study's bound of {MAX_RUNS:,}"
            )

    def _objective(self, table: Mapping[str, Any]) -> Objective:
        _unknown(table, _OBJECTIVE_KEYS, "[objective]")
        term = table.get("torque_rate", "chattering")
        if term not in OBJECTIVE_TERMS:
            raise ValueError(
                f"[objective] torque_rate must be one of {', '.join(OBJECTIVE_TERMS)}, "
                f"got {shown(term)}"
            )
        weight = _real(table.get("weight", 1e-3), "[objective] weight")
        if weight < 0:
            raise ValueError(f"[objective] weight must be >= 0, got {weight}")
        cost = _real(table.get("failure_cost", 10.0), "[objective] failure_cost")
        if cost <= 0:
            raise ValueError(f"[objective] failure_cost must be > 0, got {cost}")
        return Objective(term, weight, cost)

    def _space(self, controller: str, table: Any) -> tuple[Gain, ...]:
        from exoctl import _core

        where = f"[space.{controller}]"
        if not isinstance(table, Mapping) or not table:
            raise ValueError(f"{where} is missing or empty: name the gains to tune")
        defaults = _core.controller_defaults(controller)
        gains = []
        for key, entry in table.items():
            at = f"{where} {key}:"
            m = _GAIN_NAME.match(key)
            if m is None or m.group(1) not in defaults:
                close = difflib.get_close_matches(key, list(defaults), n=3)
                hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
                raise ValueError(
                    f"{at} not a parameter of {shown(controller)}{hint} (its parameters: "
                    f"{', '.join(defaults)}; `exoctl params {controller}`)"
                )
            default = defaults[m.group(1)]
            if isinstance(default, str):
                raise ValueError(f"{at} a choice ({shown(default)}), not a number to tune")
            if m.group(2) is not None:
                if not isinstance(default, list):
                    raise ValueError(f"{at} {shown(m.group(1))} is not per joint; drop the index")
                if int(m.group(2)) >= len(default):
                    raise ValueError(f"{at} joint index out of range 0..{len(default) - 1}")
            if not isinstance(entry, Mapping):
                raise ValueError(f"{at} must be a table {{low = ..., high = ..., log = ...}}")
            _unknown(entry, _GAIN_KEYS, at)
            if "low" not in entry or "high" not in entry:
                raise ValueError(f"{at} give low and high")
            integer = isinstance(default, int) and not isinstance(default, bool)
            if integer:
                low: float = _int(entry["low"], f"{at} low", None)
                high: float = _int(entry["high"], f"{at} high", None)
            else:
                low, high = _real(entry["low"], f"{at} low"), _real(entry["high"], f"{at} high")
            log = entry.get("log", False)
            if not isinstance(log, bool):
                raise ValueError(f"{at} log must be true or false, got {shown(log)}")
            if not low < high:
                raise ValueError(f"{at} needs low < high, got {shown(low)}, {shown(high)}")
            if log and low <= 0:
                raise ValueError(f"{at} log = true needs low > 0, got {shown(low)}")
            gain = Gain(key, low, high, log, integer)
            for end in (low, high):  # the core judges ranges; both ends must be accepted
                try:
                    self.scenario(controller, {key: end})
                except ValueError as exc:
                    raise ValueError(f"{at} the bound {shown(end)} is refused: {exc}") from None
            gains.append(gain)
        # A whole parameter and one of its joints would both set that joint: the last
        # one applied would win, and the report would show a gain the runs did not use.
        names = {g.name for g in gains}
        for g in gains:
            whole = _GAIN_NAME.match(g.name).group(1)  # type: ignore[union-attr]
            if whole != g.name and whole in names:
                raise ValueError(
                    f"{where} {g.name}: {shown(whole)} is tuned as a whole too; tune {whole} or "
                    "its joints, not both"
                )
        return tuple(gains)

    def _conditions(
        self, data: Mapping[str, Any], label: str, seed: int, tuned: set[str]
    ) -> ConditionSet:
        table = _table(data, label, required=True)
        _unknown(table, _SET_KEYS, f"[{label}]")
        seed = _int(table.get("seed", seed), f"[{label}] seed", 0)
        factors = table.get("factors", [])
        if not isinstance(factors, list) or not all(isinstance(f, Mapping) for f in factors):
            raise ValueError(f"[{label}] factors must be an array of tables ([[{label}.factors]])")
        drawn = any(k in f for f in factors for k in DRAWN_KINDS)
        samples = table.get("samples")
        if samples is not None:
            samples = _int(samples, f"[{label}] samples", 1)
            if not drawn:
                raise ValueError(f"[{label}] samples is set, but no factor is drawn")
        elif drawn:
            raise ValueError(f"[{label}] a factor is drawn: set [{label}] samples")
        for i, f in enumerate(factors, start=1):
            fields = f.get("fields", [f.get("field")])
            for field in fields if isinstance(fields, list) else []:
                if field == "controller" or field in tuned:
                    raise ValueError(
                        f"[{label}]: factor {i} (field {shown(field)}): set by the tuning, "
                        "not by a condition"
                    )
        conditions = ConditionSet(label, seed, samples, tuple(factors))
        counts = {self.study(c, conditions, None, "check").n_runs for c in self.controllers}
        return ConditionSet(label, seed, samples, tuple(factors), counts.pop())

    # ----------------------------------------------------------------- building

    def base_doc(self, controller: str) -> dict[str, Any]:
        """The base scenario's document with `controller`; the base's overrides are kept
        for its own controller and dropped for the others (they name other parameters)."""
        doc = self.base.to_dict()
        if doc.get("controller") != controller:
            doc["controller"] = controller
            doc.pop("params", None)
        return doc

    def scenario(self, controller: str, gains: Mapping[str, float | int]) -> Scenario:
        """The base scenario run by `controller` with `gains` (``{name: value}``) set."""
        doc = self.base_doc(controller)
        for name, value in gains.items():
            apply_path(doc, f"params.{name}", value)
        return Scenario.from_dict(doc, source="scenario")

    def study(
        self,
        controller: str,
        conditions: ConditionSet,
        candidates: Sequence[Mapping[str, float | int]] | None,
        tag: str,
    ) -> Study:
        """The study running `candidates` (or the base's gains, ``None``) on `conditions`.

        The gains are the last factor (a ``zip`` over ``params.*``), so the set's factors
        keep their numbers in messages; every candidate sees the same draws.
        """
        factors = [dict(f) for f in conditions.factors]
        if candidates is not None:
            gains = self.spaces[controller]
            factors.append(
                {
                    "fields": [g.field for g in gains],
                    "zip": [[c[g.name] for g in gains] for c in candidates],
                }
            )
        study: dict[str, Any] = {
            "name": f"{controller}-{conditions.label}-{tag}",
            "seed": conditions.seed,
            "chunk_size": self.chunk_size,
        }
        if conditions.samples is not None:
            study["samples"] = conditions.samples
        return Study.from_dict(
            {"base": self.base_doc(controller), "study": study, "factors": factors},
            source=f"[{conditions.label}]",
            base_dir=self.base_dir,
        )

    # ----------------------------------------------------------------- constructors

    @classmethod
    def load(
        cls, path: str | Path, *, trials: int | None = None, seed: int | None = None
    ) -> TuneSpec:
        """Read a tune file.

        Parameters
        ----------
        path : str or Path
            The TOML file; a base scenario or reference file it names is relative to its
            directory.
        trials : int, optional
            Overrides ``[tune] trials`` (e.g. ``3`` for a quick check).
        seed : int, optional
            Overrides ``[tune] seed``: another sampler draw of the same file (and other
            conditions for a set that does not give its own seed).

        Returns
        -------
        TuneSpec

        Raises
        ------
        ConfigError
            For any invalid entry; the message names the file, the table and the field.
        OSError
            If the file cannot be read.
        """
        path = Path(path)
        text = read_toml_text(path)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise config_error(f"{path}: invalid TOML: {exc}") from None
        return cls(
            data, source=str(path), base_dir=path.parent, trials=trials, seed=seed, path=path
        )

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "<tune>",
        base_dir: Path | None = None,
        trials: int | None = None,
        seed: int | None = None,
    ) -> TuneSpec:
        """Build from parsed TOML data (see :meth:`load`)."""
        return cls(data, source=source, base_dir=base_dir, trials=trials, seed=seed)

    def default_out(self) -> Path:
        """Beside the tune file, named after the tune (``./NAME`` without a file)."""
        parent = self.path.parent if self.path is not None else Path()
        return parent / str(self.name)

    def __repr__(self) -> str:
        return (
            f"TuneSpec({self.name!r}, controllers={list(self.controllers)}, trials={self.trials})"
        )
