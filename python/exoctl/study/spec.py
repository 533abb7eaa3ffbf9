"""The study file: a base scenario, factors, and the design of runs they expand to.

A study file (TOML) holds ``base`` (a preset name of :data:`exoctl.scenario.PRESETS`,
``"paper"`` or ``"realistic"``; a scenario file, with its suffix, relative to the study
file; or an inline ``[base]`` table), a ``[study]`` table (``name``, ``seed``,
``samples``, ``chunk_size``, ``keep_traces``, ``keep_traces_by``) and ``[[factors]]``.
Each factor sets one field path (``field = "params.q_c"``) or several that vary together
(``fields = [...]``) by one kind:

- structured, crossed with each other in file order (the first factor varies slowest):
  ``grid`` (a list, or ``{linspace = [lo, hi, n]}`` / ``{logspace = [lo, hi, n]}``, the
  latter with values, not exponents, as end points), ``choice`` (a list), ``zip`` (rows of
  one value per field of ``fields``), ``replicates = R`` (R independent draws of the
  random factors, each from its own seed);
- drawn, ``samples`` points crossed with every structured cell (common random numbers:
  each cell sees the same draws): ``uniform = [lo, hi]``, ``normal = [mean, sd]``,
  ``lognormal = [mu, sigma]`` (of the logarithm), each optionally with
  ``truncate = [lo, hi]``; ``lhs = [lo, hi]`` (one Latin hypercube over every lhs factor)
  and ``sobol = [lo, hi]`` (Saltelli's design over every sobol factor for first- and
  total-order Sobol indices: ``samples`` base points, a power of 2, give
  ``samples * (D + 2)`` points for D sobol factors).

A field whose base value is an integer (``params.memory``) gets drawn values rounded to
the nearest integer. Draws come from ``numpy.random.SeedSequence(seed, spawn_key=...)``
keyed by the replicate and the factor's field names (or the design kind), so they do not
depend on the backend, the chunking or the other factors.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import json
import math
import re
import tomllib
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from exoctl._codec import to_table
from exoctl._io import read_toml_text
from exoctl._validate import config_error, shown
from exoctl.scenario import (
    CONTROLLERS,
    PRESETS,
    ActuationSpec,
    ExoLinks,
    JointSpec,
    Scenario,
    SensingSpec,
)

__all__ = [
    "DRAWN_KINDS",
    "MAX_CHUNK_SIZE",
    "MAX_INT",
    "MAX_RUNS",
    "STRUCTURED_KINDS",
    "Factor",
    "Study",
    "canonical_json",
    "scenario_hash",
]

#: Largest study accepted, in runs; a larger design is refused before anything runs.
MAX_RUNS = 10_000_000
#: Largest ``chunk_size``: a chunk file is read whole, and with this many runs it stays
#: under :data:`exoctl.study.runner.MAX_CHUNK_BYTES`.
MAX_CHUNK_SIZE = 16_384
#: Largest magnitude of an integer a study holds (seeds, integer fields such as
#: ``params.memory`` or ``sensing.seed``): the table stores them as int64.
MAX_INT = 2**63 - 1
#: Kinds crossed with each other (full factorial).
STRUCTURED_KINDS = ("grid", "choice", "zip", "replicates")
#: Kinds drawn ``samples`` times per replicate.
DRAWN_KINDS = ("uniform", "normal", "lognormal", "lhs", "sobol")
_KINDS = STRUCTURED_KINDS + DRAWN_KINDS
_FACTOR_KEYS = ("field", "fields", "truncate", "labels", *_KINDS)
#: The longest study name (it names the default output directory).
MAX_NAME = 100
_NAME = re.compile(rf"[A-Za-z0-9_][A-Za-z0-9_.-]{{0,{MAX_NAME - 1}}}")


def check_name(name: Any, where: str) -> None:
    """Refuse a study or tuning name that cannot name its output directory safely.

    The name is the default output directory's (beside the file), so no ``.``, ``..``,
    leading ``-`` or a name longer than :data:`MAX_NAME`.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"{where} must be 1-{MAX_NAME} letters, digits, '_', '.', '-', starting with a"
            f" letter, digit or '_': {shown(name)}"
        )


_STUDY_KEYS = ("name", "seed", "samples", "chunk_size", "keep_traces", "keep_traces_by")
_PATH_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")

Value = float | int | str | bool | list[Any] | dict[str, Any]


# --------------------------------------------------------------------------- hashing


@cache
def _defaults(controller: str) -> dict[str, Any]:
    from exoctl import _core

    return dict(_core.controller_defaults(controller))


def canonical_json(doc: Mapping[str, Any]) -> str:
    """JSON text of plain data with every table's keys sorted: one text per content.

    ``json.loads(canonical_json(d)) == d`` for JSON-representable `d` (tuples read back as
    lists). JSON rather than TOML because it runs once per run of a study and the json
    module's encoder is C: 14 µs per paper scenario against 72 µs for the hand-written
    canonical TOML it replaced (``time.perf_counter`` over 512 documents).

    Parameters
    ----------
    doc : mapping
        Nested tables of str, int, float, bool and lists of them.

    Returns
    -------
    str
    """
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def scenario_hash(doc: Mapping[str, Any]) -> str:
    """SHA-256 of a scenario document's canonical JSON, controller parameters resolved.

    The canonical form (:func:`canonical_json`) has every table's keys sorted and
    ``params`` holding every parameter of the controller (its defaults with the overrides
    applied), so the hash changes when a default changes and not when one is restated.

    Parameters
    ----------
    doc : mapping
        A :meth:`exoctl.Scenario.to_dict` document.

    Returns
    -------
    str
        64 hex digits.
    """
    resolved = dict(doc)
    for leg in ("leg", "true_leg"):
        if isinstance(resolved.get(leg), Mapping) and "scale" in resolved[leg]:
            # As LegSpec.to_dict writes it: every factor, or no table for the identity.
            table = dict(resolved[leg])
            scale = {"mass": 1.0, "length": 1.0, "inertia": 1.0, **table.pop("scale")}
            if any(x != 1.0 for x in scale.values()):
                table["scale"] = scale
            resolved[leg] = table
    controller = str(doc.get("controller", "afoftsmc"))
    if controller in CONTROLLERS:
        resolved["params"] = {**_defaults(controller), **dict(doc.get("params", {}))}
    return hashlib.sha256(canonical_json(resolved).encode()).hexdigest()


# --------------------------------------------------------------------------- field paths


@functools.lru_cache(maxsize=1024)
def _parse_path(path: str) -> tuple[tuple[str, int | None], ...]:
    # Cached: a study parses its few factor paths twice per run (plan and chunk).
    parts = []
    for part in path.split("."):
        m = _PATH_PART.match(part)
        if m is None:
            raise ValueError(f"malformed field path {shown(path)}")
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return tuple(parts)


def _template(base: Mapping[str, Any]) -> dict[str, Any]:
    """Every settable field: the base document plus the optional tables with defaults."""
    t: dict[str, Any] = _copy(dict(base))
    t.setdefault("true_leg", _copy(t["leg"]))
    for leg in ("leg", "true_leg"):
        t[leg].setdefault("scale", {"mass": 1.0, "length": 1.0, "inertia": 1.0})
        t[leg].setdefault("exo", dataclasses.asdict(ExoLinks()))
    params: dict[str, Any] = {}
    for c in CONTROLLERS:
        params.update(_defaults(c))
    params.update(t.get("params", {}))
    t["params"] = params
    t["reference"].setdefault("path", "")
    t["reference"].setdefault("window", [0.0, 1.0])
    limits = t.setdefault("limits", {})
    for key in ("max_torque", "max_rate", "joint_min", "joint_max"):
        limits.setdefault(key, [0.0, 0.0])
    # The realism sections, absent from an ideal base such as the paper's: a study of
    # delays or friction may start from it. The optional fields get placeholders of
    # their type, as the limits do.
    for name, section in _REALISM.items():
        t.setdefault(name, {})
        for key, value in section.items():
            t[name].setdefault(key, _copy(value))
    return t


#: Every field of the realism sections, with a value of its type (the ideal one, or a
#: placeholder for ``sensing.counts`` and ``actuation.bandwidth``, which it omits).
_REALISM: dict[str, dict[str, Any]] = {
    "sensing": {"counts": [2**14, 2**14], **to_table(SensingSpec())},
    "actuation": {**to_table(ActuationSpec()), "bandwidth": 0.0},
    "joints": to_table(JointSpec()),
}


def _all_paths(data: Any, prefix: str = "") -> list[str]:
    out = []
    if isinstance(data, Mapping):
        for k, val in data.items():
            p = f"{prefix}.{k}" if prefix else k
            out.append(p)
            out.extend(_all_paths(val, p))
    elif isinstance(data, list):
        out.extend(f"{prefix}[{i}]" for i in range(len(data)))
    return out


def _lookup(template: Mapping[str, Any], path: str, *, table: bool = False) -> Any:
    """The template's value at `path`; ValueError with close matches if there is none.

    A path naming a table (``limits``) is refused unless `table` (choice and zip levels
    may set a whole table).
    """
    node: Any = template
    try:
        for key, index in _parse_path(path):
            if not isinstance(node, Mapping) or key not in node:
                raise KeyError(key)
            node = node[key]
            if index is not None:
                if not isinstance(node, list) or index >= len(node):
                    raise KeyError(index)
                node = node[index]
    except KeyError:
        known = [p for p in _all_paths(template) if not isinstance(_lookup_raw(template, p), dict)]
        close = difflib.get_close_matches(path, known, n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"unknown field path {shown(path)}{hint}") from None
    if isinstance(node, Mapping) and not table:
        raise ValueError(
            f"field path {shown(path)} is a table; name one of its fields "
            "(or set the whole table from choice or zip levels)"
        )
    return node


def _lookup_raw(template: Mapping[str, Any], path: str) -> Any:
    node: Any = template
    for key, index in _parse_path(path):
        node = node[key]
        if index is not None:
            node = node[index]
    return node


def apply_path(doc: dict[str, Any], path: str, value: Any) -> None:
    """Set `path` in a scenario document in place, creating optional tables as needed.

    ``true_leg`` missing: it starts as a copy of ``leg`` (apply ``leg.*`` paths first).
    A ``params`` vector indexed but not overridden starts from the controller's default.

    Raises
    ------
    ValueError
        If an indexed list does not exist in the document.
    """
    parts = _parse_path(path)
    node: Any = doc
    for depth, (key, index) in enumerate(parts):
        last = depth == len(parts) - 1
        if key not in node:
            if key == "true_leg":
                node[key] = _copy(doc["leg"])
            elif not last or index is not None:
                if depth == 1 and parts[0][0] == "params" and index is not None:
                    node[key] = list(_defaults(str(doc["controller"]))[key])
                else:
                    node[key] = {}
        if index is None:
            if last:
                node[key] = value
            else:
                node = node[key]
            continue
        seq = node[key]
        if not isinstance(seq, list) or index >= len(seq):
            raise ValueError(f"{shown(path)}: the base scenario has no list element {index} here")
        if last:
            seq[index] = value
        else:
            node = seq[index]


def _coerce(value: Any, like: Any, path: str) -> Value:
    """`value` in the type of the template's `like` (float, int, str, bool) or as is."""
    if isinstance(like, Mapping):
        if not isinstance(value, Mapping):
            raise ValueError(
                f"{shown(path)} is a table: each level must be a table, got {shown(value)}"
            )
        return dict(value)
    if isinstance(like, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{shown(path)} takes true or false, got {shown(value)}")
        return value
    if isinstance(like, str):
        if not isinstance(value, str):
            raise ValueError(f"{shown(path)} takes a string, got {shown(value)}")
        return value
    if isinstance(like, int | float | list) and isinstance(value, str):
        # A number in another spelling (params.beta = "3/5"): the scenario's rule judges
        # it, when each level is built (Study._check_levels), not a copy of it here.
        return value
    if isinstance(value, bool):
        raise ValueError(f"{shown(path)} takes a number, got {shown(value)}")
    if isinstance(like, int) and isinstance(value, int | float):
        if isinstance(value, float) and (not math.isfinite(value) or value != round(value)):
            raise ValueError(f"{shown(path)} takes an integer, got {shown(value)}")
        return _int64(int(value), shown(path))
    if isinstance(like, float | list) and isinstance(value, int | float):
        if not _finite(value):
            raise ValueError(f"{shown(path)} takes a finite number, got {shown(value)}")
        return float(value)
    return value  # type: ignore[no-any-return]


# --------------------------------------------------------------------------- factors


@dataclass(frozen=True)
class Factor:
    """One ``[[factors]]`` entry, checked.

    Attributes
    ----------
    index : int
        1-based position in the file, for messages.
    fields : tuple of str
        Field paths set by this factor (empty for ``replicates``).
    kind : str
        One of :data:`STRUCTURED_KINDS` or :data:`DRAWN_KINDS`.
    levels : tuple
        Structured kinds: the levels, each a tuple of one value per field
        (``replicates``: the replicate numbers). Drawn kinds: empty.
    args : tuple of float
        Drawn kinds: the distribution's parameters or the bounds.
    truncate : tuple of 2 floats or None
        Bounds of a truncated ``normal`` / ``lognormal``.
    integer : tuple of bool
        Per field: whether drawn values are rounded to integers.
    labels : tuple of str
        choice and zip: one name per level, written in the table in place of the
        level's values (``labels = ["none", "exoskeleton"]``); empty: the values.
    """

    index: int
    fields: tuple[str, ...]
    kind: str
    levels: tuple[tuple[Value, ...], ...] = ()
    args: tuple[float, ...] = ()
    truncate: tuple[float, float] | None = None
    integer: tuple[bool, ...] = ()
    labels: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``factor N (field 'x')`` for messages."""
        names = ", ".join(repr(f) for f in self.fields) or "replicates"
        return f"factor {self.index} (field {names})"

    @property
    def structured(self) -> bool:
        """True for the crossed kinds."""
        return self.kind in STRUCTURED_KINDS


def _finite(x: Any) -> bool:
    """A finite float or an int that has a float (not a bool)."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    try:
        return math.isfinite(x)  # an int beyond float's range raises
    except OverflowError:
        return False


def _int64(value: int, what: str) -> int:
    """`value` if it fits the table's int64 column, else ValueError naming `what`."""
    if not -MAX_INT - 1 <= value <= MAX_INT:
        raise ValueError(
            f"{what} takes integers within int64 (magnitude at most {MAX_INT:,}, the "
            f"table's integer type), got {shown(value)}"
        )
    return value


def _numbers(value: Any, n: int | None, what: str) -> tuple[float, ...]:
    if not isinstance(value, list) or (n is not None and len(value) != n):
        raise ValueError(f"{what} must be a list of {n} numbers, got {shown(value)}")
    out = []
    for x in value:
        if not _finite(x):
            raise ValueError(f"{what} must hold finite numbers, got {shown(x)}")
        out.append(float(x))
    return tuple(out)


def _level_count(entry: Any) -> int | None:
    """The levels of a structured factor entry, counted without building them.

    None for a drawn or malformed entry (:func:`_factor` reports what is wrong). A count
    above :data:`MAX_RUNS` is refused here: ``linspace = [0, 1, 1e11]`` or
    ``replicates = 1e12`` would otherwise allocate (or loop over) every level first.
    """
    if not isinstance(entry, Mapping):
        return None
    kind = next((k for k in STRUCTURED_KINDS if k in entry), None)
    spec = entry.get(kind) if kind is not None else None
    n: Any = None
    what = kind
    if kind == "replicates":
        n = spec
    elif kind == "grid" and isinstance(spec, Mapping) and len(spec) == 1:
        ((space, args),) = spec.items()
        if space in ("linspace", "logspace") and isinstance(args, list) and len(args) == 3:
            n, what = args[2], f"grid.{space}'s count"
    elif isinstance(spec, list):
        return len(spec)
    if isinstance(n, bool) or not isinstance(n, int | float):
        return None
    if n > MAX_RUNS:
        raise ValueError(
            f"{what} = {shown(n)} levels, more than a study's bound of {MAX_RUNS:,} runs"
        )
    return int(n) if _finite(n) and n == int(n) else None


def _grid_levels(spec: Any) -> list[Any]:
    if isinstance(spec, list):
        return list(spec)
    if isinstance(spec, Mapping) and len(spec) == 1:
        ((kind, args),) = spec.items()
        if kind in ("linspace", "logspace"):
            lo, hi, n = _numbers(args, 3, f"grid.{kind}")
            if n < 1 or n != int(n):
                raise ValueError(f"grid.{kind}: the count must be a positive integer, got {n}")
            if kind == "linspace":
                return [float(x) for x in np.linspace(lo, hi, int(n))]
            if lo <= 0 or hi <= 0:
                raise ValueError(
                    f"grid.logspace takes positive end values (not exponents), got {lo}, {hi}"
                )
            return [float(x) for x in np.geomspace(lo, hi, int(n))]
    raise ValueError(
        f"grid must be a list or {{linspace|logspace = [lo, hi, n]}}, got {shown(spec)}"
    )


def _factor(entry: Any, index: int, template: Mapping[str, Any], base_dir: Path | None) -> Factor:
    if not isinstance(entry, Mapping):
        raise ValueError("must be a table")
    unknown = [k for k in entry if k not in _FACTOR_KEYS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], _FACTOR_KEYS, n=1)
        hint = f" (did you mean {shown(close[0])}?)" if close else ""
        raise ValueError(
            f"unknown key {shown(unknown[0])}{hint}; allowed: {', '.join(_FACTOR_KEYS)}"
        )
    kinds = [k for k in _KINDS if k in entry]
    if len(kinds) != 1:
        raise ValueError(f"give exactly one of {', '.join(_KINDS)}; got {kinds or 'none'}")
    (kind,) = kinds
    spec = entry[kind]
    if kind == "replicates":
        if "field" in entry or "fields" in entry:
            raise ValueError("replicates takes no field")
        if isinstance(spec, bool) or not isinstance(spec, int) or spec < 1:
            raise ValueError(f"replicates must be a positive integer, got {shown(spec)}")
        return Factor(index, (), kind, tuple((r,) for r in range(spec)))
    if ("field" in entry) == ("fields" in entry):
        raise ValueError("give either field = PATH or fields = [PATH, ...]")
    fields = [entry["field"]] if "field" in entry else entry["fields"]
    if not isinstance(fields, list) or not fields or not all(isinstance(f, str) for f in fields):
        raise ValueError(f"fields must be a non-empty list of paths, got {shown(fields)}")
    if len(set(fields)) != len(fields):
        raise ValueError(f"fields repeat a path: {shown(fields)}")
    likes = [_lookup(template, f, table=kind in ("choice", "zip")) for f in fields]
    if "truncate" in entry and kind not in ("normal", "lognormal"):
        raise ValueError("truncate applies to normal and lognormal only")
    if "labels" in entry and kind not in ("choice", "zip"):
        raise ValueError("labels apply to choice and zip only")
    if kind in STRUCTURED_KINDS:
        if kind == "zip":
            if "field" in entry:
                raise ValueError("zip needs fields = [PATH, ...] (one value per field per row)")
            rows = spec
            if not isinstance(rows, list) or not rows:
                raise ValueError(f"zip must be a non-empty list of rows, got {shown(rows)}")
            for row in rows:
                if not isinstance(row, list) or len(row) != len(fields):
                    raise ValueError(f"each zip row needs {len(fields)} values, got {shown(row)}")
        else:
            values = _grid_levels(spec) if kind == "grid" else spec
            if not isinstance(values, list) or not values:
                raise ValueError(f"{kind} must be a non-empty list, got {shown(values)}")
            rows = [[x] * len(fields) for x in values]
        levels = tuple(
            tuple(
                _resolve_value(_coerce(x, like, f), f, base_dir)
                for x, like, f in zip(row, likes, fields, strict=True)
            )
            for row in rows
        )
        labels = _labels(entry.get("labels"), len(levels))
        return Factor(index, tuple(fields), kind, levels, labels=labels)
    for like, f in zip(likes, fields, strict=True):
        if isinstance(like, str | bool):
            raise ValueError(f"{kind} draws numbers, but {shown(f)} is not numeric")
    args = _numbers(spec, 2, kind)
    if kind in ("uniform", "lhs", "sobol") and not args[0] < args[1]:
        raise ValueError(f"{kind} = [lo, hi] needs lo < hi, got {list(args)}")
    if kind in ("normal", "lognormal") and not args[1] > 0:
        raise ValueError(f"{kind} = [mean, sd] needs sd > 0, got {list(args)}")
    truncate = None
    if "truncate" in entry:
        lo, hi = _numbers(entry["truncate"], 2, "truncate")
        if not lo < hi or (kind == "lognormal" and lo < 0):
            raise ValueError(
                f"truncate = [lo, hi] needs lo < hi (lo >= 0 for lognormal), got {[lo, hi]}"
            )
        truncate = (lo, hi)
    integer = tuple(isinstance(like, int) and not isinstance(like, bool) for like in likes)
    if any(integer):
        ints = [f for f, i in zip(fields, integer, strict=True) if i]
        _check_integer_draws(kind, args, truncate, ints)
    return Factor(index, tuple(fields), kind, (), args, truncate, integer)


#: Standard deviations around the mean inside which an untruncated normal (of the value or
#: of its logarithm) draws, for the int64 check of integer fields: numpy's normal
#: exceeds 40 sd with probability far below 1e-300.
_NORMAL_REACH = 40.0


def _check_integer_draws(
    kind: str, args: tuple[float, ...], truncate: tuple[float, float] | None, fields: list[str]
) -> None:
    """Refuse draws of an integer field that could leave int64 (the table's type).

    Checked when the file is read: the values themselves are drawn only when the study
    runs, and a value beyond int64 would fail the table after every run was computed.
    """
    a, b = args
    if kind in ("uniform", "lhs", "sobol"):
        lo, hi = a, b
    elif truncate is not None:
        lo, hi = truncate
    else:
        lo, hi = a - _NORMAL_REACH * b, a + _NORMAL_REACH * b
    if kind == "lognormal" and truncate is None:  # bounds of the logarithm: of the value
        lo, hi = 0.0, math.exp(min(hi, 700.0))
    if not (-MAX_INT - 1 <= lo and hi <= MAX_INT):
        given = f"{kind} = {list(args)}"
        if truncate is not None:
            given += f", truncate = {list(truncate)}"
        elif kind in ("normal", "lognormal"):
            given += f" (draws reach [{lo:.6g}, {hi:.6g}] at 40 sd; truncate it)"
        raise ValueError(
            f"{shown(fields[0])} takes integers within int64 (magnitude at most {MAX_INT:,}, "
            f"the table's integer type), got {given}"
        )


def _labels(labels: Any, n: int) -> tuple[str, ...]:
    if labels is None:
        return ()
    if (
        not isinstance(labels, list)
        or len(labels) != n
        or not all(isinstance(x, str) and x for x in labels)
        or len(set(labels)) != n
    ):
        raise ValueError(
            f"labels must be {n} distinct non-empty strings, one per level, got {shown(labels)}"
        )
    return tuple(labels)


def _resolve_value(value: Value, path: str, base_dir: Path | None) -> Value:
    # A reference file named in the study is relative to the study file, as in a scenario.
    if path == "reference.path" and isinstance(value, str) and base_dir is not None:
        if value and not Path(value).is_absolute():
            return str((base_dir / value).resolve())
    return value


# --------------------------------------------------------------------------- draws


def _stream(seed: int, replicate: int, name: str) -> np.random.Generator:
    key = (replicate, zlib.crc32(name.encode()))
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def _truncnorm(u: np.ndarray, mean: float, sd: float, lo: float, hi: float) -> np.ndarray:
    from scipy.stats import truncnorm

    out: np.ndarray = truncnorm.ppf(u, (lo - mean) / sd, (hi - mean) / sd, loc=mean, scale=sd)
    return out


def _qmc(kind: str, d: int, rng: np.random.Generator) -> Any:
    from scipy.stats import qmc

    cls = qmc.LatinHypercube if kind == "lhs" else qmc.Sobol
    try:
        return cls(d, rng=rng)
    except TypeError:  # scipy < 1.15 names the generator `seed`
        return cls(d, seed=rng)


def _saltelli(unit: np.ndarray, d: int) -> np.ndarray:
    """Saltelli's radial layout, as SALib's ``sobol.sample(calc_second_order=False)``.

    `unit` holds N points of a 2d-dimensional sequence; A is its first d columns, B the
    last d. For each base point: A, then A with column j from B for each j, then B.
    """
    a, b = unit[:, :d], unit[:, d:]
    n = unit.shape[0]
    out = np.empty((n, d + 2, d))
    out[:, 0] = a
    for j in range(d):
        out[:, 1 + j] = a
        out[:, 1 + j, j] = b[:, j]
    out[:, d + 1] = b
    return out.reshape(n * (d + 2), d)


# --------------------------------------------------------------------------- study


class Study:
    """A study: a base scenario and factors that expand to a design of runs.

    Build with :meth:`load` (a study file) or :meth:`from_dict`; run with :meth:`run`.

    Attributes
    ----------
    name : str
    seed : int
    samples : int or None
        Draws of the drawn factors (``None`` when there are none).
    factors : tuple of Factor
    base : Scenario
    source : str
        The study file's name, for messages.
    chunk_size : int
        Runs per chunk (the unit of storage, resume and parallel work).
    keep_traces : int
        Runs whose full traces are saved beside the table.
    keep_traces_by : str
        ``"first"``, ``"best:METRIC"`` or ``"worst:METRIC"`` (smallest or largest value of
        a metric column among the ``ok`` runs).
    path : Path or None
        The study file, if loaded from one.
    """

    def __init__(
        self,
        data: Mapping[str, Any],
        *,
        source: str = "<study>",
        base_dir: Path | None = None,
        samples: int | None = None,
        path: Path | None = None,
    ) -> None:
        self.source = source
        self.path = path
        try:
            self._build(data, base_dir, samples)
        except ValueError as exc:
            from exoctl._core import ConfigError

            if isinstance(exc, ConfigError) and str(exc).startswith(source):
                raise
            raise config_error(f"{source}: {exc}") from None

    # ----------------------------------------------------------------- parsing

    def _build(self, data: Mapping[str, Any], base_dir: Path | None, samples: int | None) -> None:
        unknown = [k for k in data if k not in ("base", "study", "factors")]
        if unknown:
            raise ValueError(
                f"unknown top-level key {shown(unknown[0])} (allowed: base, study, factors)"
            )
        self.base = self._base(data.get("base", "paper"), base_dir)
        study = data.get("study", {})
        if not isinstance(study, Mapping):
            raise ValueError("[study] must be a table")
        bad = [k for k in study if k not in _STUDY_KEYS]
        if bad:
            raise ValueError(
                f"[study] unknown key {shown(bad[0])} (allowed: {', '.join(_STUDY_KEYS)})"
            )
        self.name = study.get("name", Path(self.source).stem if self.path else "study")
        check_name(self.name, "[study] name")
        self.seed = _int(study.get("seed", 0), "[study] seed", 0, MAX_INT)
        self.chunk_size = _int(
            study.get("chunk_size", 256), "[study] chunk_size", 1, MAX_CHUNK_SIZE
        )
        self.keep_traces = _int(study.get("keep_traces", 0), "[study] keep_traces", 0)
        self.keep_traces_by = study.get("keep_traces_by", "first")
        self._check_keep_by()
        self._doc = self.base.to_dict()
        template = _template(self._doc)
        entries = data.get("factors", [])
        if not isinstance(entries, list):
            raise ValueError("factors must be an array of tables ([[factors]])")
        factors = []
        seen: dict[str, int] = {}
        cells = 1
        for i, entry in enumerate(entries, start=1):
            try:
                # Counted before the levels are built: a huge crossing fails at once.
                cells *= _level_count(entry) or 1
                if cells > MAX_RUNS:
                    raise ValueError(
                        f"the crossed factors up to this one make {cells:,} runs, more than "
                        f"the bound of {MAX_RUNS:,}; reduce the grids"
                    )
                f = _factor(entry, i, template, base_dir)
            except ValueError as exc:
                raise ValueError(f"factor {i}{_fields_of(entry)}: {exc}") from None
            for field in f.fields:
                if field in seen:
                    raise ValueError(
                        f"{f.label}: {shown(field)} is already set by factor {seen[field]}"
                    )
                seen[field] = i
            factors.append(f)
        if sum(f.kind == "replicates" for f in factors) > 1:
            raise ValueError("give replicates at most once")
        designs = {f.kind for f in factors} & {"lhs", "sobol"}
        if len(designs) > 1:
            raise ValueError("a study holds lhs or sobol factors, not both")
        self.factors = tuple(factors)
        # The base document's top-level tables the factors set: a run's document copies
        # these and shares the others with the base (nothing downstream writes to them).
        self._touched = tuple(dict.fromkeys(_parse_path(p)[0][0] for p in seen))
        self._check_levels(factors)
        drawn = [f for f in factors if not f.structured]
        given = study.get("samples") if samples is None else samples
        if drawn:
            if given is None:
                raise ValueError(f"{drawn[0].label} is drawn: set [study] samples")
            self.samples: int | None = _int(given, "[study] samples", 1)
            if self.samples > MAX_RUNS:  # before any product or message of its digits
                raise ValueError(
                    f"[study] samples = {shown(self.samples)} is more than the bound of"
                    f" {MAX_RUNS:,} runs"
                )
        else:
            # The override (--samples, samples=) is refused as the file's key is: there
            # is nothing to draw, and silently ignoring it would hide a mistake.
            if given is not None:
                raise ValueError("[study] samples is set, but no factor is drawn")
            self.samples = None
        n_sobol = sum(f.kind == "sobol" for f in factors)
        if n_sobol and self.samples is not None and self.samples & (self.samples - 1):
            low = 1 << (self.samples.bit_length() - 1)
            raise ValueError(
                f"[study] samples must be a power of 2 with sobol factors (Sobol balance), "
                f"got {self.samples}; e.g. {low} or {2 * low}"
            )
        self.points = 1 if self.samples is None else self.samples * (n_sobol + 2 if n_sobol else 1)
        self.cells = math.prod(len(f.levels) for f in factors if f.structured)
        self.n_runs = self.cells * self.points
        if self.n_runs > MAX_RUNS:
            raise ValueError(
                f"the study has {self.n_runs:,} runs, more than the bound of {MAX_RUNS:,}; "
                "reduce samples or the grids"
            )
        self._draw_cache: dict[int, dict[int, np.ndarray]] = {}

    def _base(self, base: Any, base_dir: Path | None) -> Scenario:
        if isinstance(base, str) and not _names_a_file(base):
            if base in PRESETS:
                return PRESETS[base]()
            close = difflib.get_close_matches(base, PRESETS, n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
            raise ValueError(
                f"base: unknown preset {shown(base)}{hint} (presets: {', '.join(PRESETS)}; "
                "a scenario file is named with its .toml suffix)"
            )
        if isinstance(base, str):
            path = Path(base)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            try:
                return Scenario.load(path)
            except OSError as exc:
                raise ValueError(f"base: cannot read {path}: {exc.strerror or exc}") from None
        if isinstance(base, Mapping):
            return Scenario.from_dict(base, source="[base]", base_dir=base_dir)
        raise ValueError(
            f"base must be a preset ({', '.join(PRESETS)}), a scenario file or a [base] table, "
            f"got {shown(base)}"
        )

    def _check_keep_by(self) -> None:
        from exoctl.study.engine import METRICS

        by = self.keep_traces_by
        if by == "first":
            return
        if isinstance(by, str) and ":" in by:
            order, metric = by.split(":", 1)
            if order in ("best", "worst") and metric in METRICS:
                return
        raise ValueError(
            f"[study] keep_traces_by must be 'first', 'best:METRIC' or 'worst:METRIC' with "
            f"METRIC one of {', '.join(METRICS)}; got {shown(by)}"
        )

    def _check_levels(self, factors: Sequence[Factor]) -> None:
        """Build the base with each structured level: bad values fail here, by name.

        A level is refused if no controller of the study accepts it (a ``params`` level
        of one controller may be crossed with another; those runs are ``config_error``).
        """
        from exoctl._core import ConfigError

        chooser = next((f for f in factors if f.fields == ("controller",)), None)
        controllers = [lv[0] for lv in chooser.levels] if chooser else [self.base.controller]
        for f in factors:
            if f.kind == "replicates":
                continue
            if not f.structured:
                self._check_drawn_path(f, controllers)
                continue
            for level in f.levels:
                first: Exception | None = None
                for controller in controllers if f is not chooser else [None]:
                    doc = _copy(self._doc)
                    if controller is not None:
                        doc["controller"] = controller
                    try:
                        self._set(doc, f.fields, level)
                        sc = Scenario.from_dict(doc, source="scenario")
                        if any(p.startswith("reference.") for p in f.fields):
                            sc.reference.series()  # the file is read and fitted per run
                        break
                    except (ConfigError, ValueError) as exc:
                        first = first or exc
                    except OSError as exc:
                        first = first or ValueError(f"cannot read {exc.filename}: {exc.strerror}")
                else:
                    value = level[0] if len(level) == 1 else list(level)
                    raise ValueError(f"{f.label}: value {shown(value)}: {first}") from None

    def _check_drawn_path(self, f: Factor, controllers: Sequence[Any]) -> None:
        """Refuse a drawn factor's path that no run's document has (as a level's is).

        Only the path is checked, with a placeholder value: a drawn value out of a
        field's range is that run's ``config_error``, but a path into a list the base
        lacks (``sensing.noise[0]`` without ``[sensing]``) fails every run alike.
        """
        first: ValueError | None = None
        for controller in controllers:
            doc = _copy(self._doc)
            doc["controller"] = controller
            try:
                self._set(doc, f.fields, [0.0] * len(f.fields))
                return
            except ValueError as exc:
                first = first or exc
        raise ValueError(f"{f.label}: {first}")

    @staticmethod
    def _set(doc: dict[str, Any], fields: Sequence[str], values: Sequence[Any]) -> None:
        # leg.* before true_leg.*: a true_leg made from leg starts from the run's leg.
        pairs = sorted(zip(fields, values, strict=True), key=lambda p: p[0].startswith("true_leg"))
        for path, value in pairs:
            apply_path(doc, path, value)

    # ----------------------------------------------------------------- constructors

    @classmethod
    def load(cls, path: str | Path, *, samples: int | None = None) -> Study:
        """Read a study file.

        Parameters
        ----------
        path : str or Path
            The TOML file; a base scenario file or reference file it names is relative
            to its directory.
        samples : int, optional
            Overrides ``[study] samples`` (e.g. a smaller study for a quick check).

        Returns
        -------
        Study

        Raises
        ------
        ConfigError
            For any invalid entry; the message names the file, the factor and the field;
            also for a file that is not a regular file, is over 1 MiB or is not UTF-8.
        OSError
            If the file cannot be read.
        """
        path = Path(path)
        text = read_toml_text(path)  # as a scenario or tune file: regular, bounded, UTF-8
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise config_error(f"{path}: invalid TOML: {exc}") from None
        return cls(data, source=str(path), base_dir=path.parent, samples=samples, path=path)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "<study>",
        base_dir: Path | None = None,
        samples: int | None = None,
    ) -> Study:
        """Build from parsed TOML data (see :meth:`load`)."""
        return cls(data, source=source, base_dir=base_dir, samples=samples)

    # ----------------------------------------------------------------- design

    @property
    def columns(self) -> tuple[str, ...]:
        """The factor columns of the table: every field path, then ``replicate``."""
        names = [p for f in self.factors for p in f.fields]
        return (*names, "replicate")

    def column_value(self, name: str, value: Value) -> Value:
        """What the table holds for factor column `name` when the run's field is `value`.

        The level's label where its factor has ``labels``; a list or a table as its JSON
        text (``[40.0, 40.0]``); otherwise the value.
        """
        for f in self.factors:
            if f.labels and name in f.fields:
                at = f.fields.index(name)
                for label, level in zip(f.labels, f.levels, strict=True):
                    if level[at] == value:
                        return label
        if isinstance(value, list | dict):
            return json.dumps(value, sort_keys=True)
        return value

    @property
    def kind(self) -> str:
        """The study's shape: ``"sobol"``, ``"monte-carlo"``, ``"sweep"`` or ``"grid"``."""
        kinds = {f.kind for f in self.factors}
        if "sobol" in kinds:
            return "sobol"
        if kinds & set(DRAWN_KINDS):
            return "monte-carlo"
        return "sweep"

    def _replicates(self) -> int:
        return next((len(f.levels) for f in self.factors if f.kind == "replicates"), 1)

    def draws(self, replicate: int) -> dict[int, np.ndarray]:
        """The drawn factors' values for one replicate: factor index -> (points,) array."""
        if replicate in self._draw_cache:
            return self._draw_cache[replicate]
        out: dict[int, np.ndarray] = {}
        n = self.samples or 0
        for design in ("lhs", "sobol"):
            group = [f for f in self.factors if f.kind == design]
            if not group:
                continue
            rng = _stream(self.seed, replicate, design + ":" + ",".join(f.fields[0] for f in group))
            d = len(group)
            if design == "lhs":
                unit = _qmc("lhs", d, rng).random(n)
            else:
                unit = _saltelli(_qmc("sobol", 2 * d, rng).random(n), d)
            for j, f in enumerate(group):
                out[f.index] = f.args[0] + unit[:, j] * (f.args[1] - f.args[0])
        for f in self.factors:
            if f.kind not in ("uniform", "normal", "lognormal"):
                continue
            rng = _stream(self.seed, replicate, ",".join(f.fields))
            a, b = f.args
            if f.kind == "uniform":
                x = rng.uniform(a, b, self.points)
            elif f.truncate is None:
                x = (
                    rng.normal(a, b, self.points)
                    if f.kind == "normal"
                    else rng.lognormal(a, b, self.points)
                )
            else:
                lo, hi = f.truncate
                u = rng.random(self.points)
                if f.kind == "normal":
                    x = _truncnorm(u, a, b, lo, hi)
                else:
                    x = np.exp(
                        _truncnorm(u, a, b, math.log(lo) if lo > 0 else -np.inf, math.log(hi))
                    )
            out[f.index] = x
        self._draw_cache[replicate] = out
        return out

    def run_values(self, run: int) -> dict[str, Value]:
        """The factor columns of run number `run` (``0 <= run < n_runs``), in order.

        Runs are ordered by the structured factors (file order, first slowest), then by
        point (draw) index.
        """
        if not 0 <= run < self.n_runs:
            raise IndexError(run)
        cell, point = divmod(run, self.points)
        idx: dict[int, int] = {}
        for f in reversed([f for f in self.factors if f.structured]):  # last varies fastest
            cell, idx[f.index] = divmod(cell, len(f.levels))
        replicate = next((idx[f.index] for f in self.factors if f.kind == "replicates"), 0)
        draws = self.draws(replicate) if self.samples else {}
        values: dict[str, Value] = {}
        for f in self.factors:
            if f.kind == "replicates":
                continue
            if f.structured:
                level = f.levels[idx[f.index]]
                values.update(zip(f.fields, level, strict=True))
            else:
                x = float(draws[f.index][point])
                for path, integer in zip(f.fields, f.integer, strict=True):
                    values[path] = round(x) if integer else x
        values["replicate"] = replicate
        return values

    def sample_index(self, run: int) -> int:
        """The draw (point) index of `run` within its replicate."""
        return run % self.points

    def run_doc(self, values: Mapping[str, Value]) -> dict[str, Any]:
        """The scenario document of a run with factor columns `values`."""
        doc: dict[str, Any] = dict(self._doc)
        for key in self._touched:
            if key in doc:
                doc[key] = _copy(doc[key])
        fields = [k for k in values if k != "replicate"]
        self._set(doc, fields, [values[k] for k in fields])
        return doc

    def __repr__(self) -> str:
        return f"Study({self.name!r}, runs={self.n_runs}, factors={len(self.factors)})"

    def run(self, out: str | Path | None = None, **kwargs: Any) -> Any:
        """Run the study; see :func:`exoctl.study.run_study` for the arguments."""
        from exoctl.study.runner import run_study

        return run_study(self, out, **kwargs)

    def default_out(self) -> Path:
        """Beside the study file, named after the study (``./NAME`` without a file)."""
        parent = self.path.parent if self.path is not None else Path()
        return parent / str(self.name)


def _fields_of(entry: Any) -> str:
    if isinstance(entry, Mapping):
        f = entry.get("field", entry.get("fields"))
        if f is not None:
            return f" (field {shown(f)})"
    return ""


def _copy(doc: Any) -> Any:
    """A deep copy of plain TOML data (dicts, lists, scalars); faster than copy.deepcopy."""
    if isinstance(doc, dict):
        return {k: _copy(x) for k, x in doc.items()}
    if isinstance(doc, list):
        return [_copy(x) for x in doc]
    return doc


def _names_a_file(base: str) -> bool:
    """A base string with a suffix or a directory is a scenario file; a bare word a preset."""
    path = Path(base)
    return bool(path.suffix) or path.name != base


def _int(value: Any, what: str, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {shown(value)}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{what} must be an integer <= {maximum:,}, got {shown(value)}")
    return value
