"""One codec between exoctl's frozen specification dataclasses and TOML tables.

Every spec class (:class:`~exoctl.Scenario` and its parts) is a frozen dataclass whose
``__post_init__`` normalises its values; this module turns any of them into nested plain
data (:func:`to_table`) and back (:func:`from_table`), driven by the dataclass fields and
their type hints, so that no class writes its own ``to_dict``/``from_dict``:

- a field whose type is a dataclass is a sub-table; ``X | None`` may be left out;
- tuples are TOML arrays; mappings (controller parameters) are tables;
- ``exoctl.LegParams`` (the core's leg) is a table of its nine parameters;
- a field with ``metadata={"path": True}`` is a file path: read relative to the
  document's directory;
- unknown keys are errors naming the table, the key, the allowed keys and the closest.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from exoctl import _core
from exoctl._io import resolve_input
from exoctl._validate import config_error

__all__ = ["from_table", "to_table"]

_T = TypeVar("_T")


def to_table(obj: Any) -> dict[str, Any]:
    """The TOML table of a spec dataclass: ``None`` fields and empty sub-tables (a part
    whose every field is ``None``) left out, tuples as lists.

    Parameters
    ----------
    obj : dataclass instance

    Returns
    -------
    dict
        Only str, int, float, bool, list and dict values.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        raw = getattr(obj, f.name)
        value = _plain(raw)
        if value is None or (value == {} and dataclasses.is_dataclass(raw)):
            continue
        out[f.name] = value
    return out


def _plain(value: Any) -> Any:
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_table(value)
    if isinstance(value, _core.LegParams):
        return value.to_dict()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    raise TypeError(f"cannot write a {type(value).__name__} to TOML")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


@functools.cache
def _plan(cls: type) -> tuple[tuple[str, ...], dict[str, tuple[type | None, bool]]]:
    """The init fields of `cls` and, per field, its table class (a sub-table's spec
    class or ``LegParams``, else None) and whether it is a path; made once per class, as
    :func:`from_table` runs for every run of a study."""
    plan: dict[str, tuple[type | None, bool]] = {}
    hints = _hints(cls)
    for f in dataclasses.fields(typing.cast(Any, cls)):
        if not f.init:
            continue
        inner, _ = _unwrap_optional(hints[f.name])
        table = isinstance(inner, type) and (
            dataclasses.is_dataclass(inner) or inner is _core.LegParams
        )
        plan[f.name] = (inner if table else None, bool(f.metadata.get("path")))
    return tuple(plan), plan


def _unwrap_optional(tp: Any) -> tuple[Any, bool]:
    """(the type inside ``X | None``, whether None is allowed)."""
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return (rest[0] if len(rest) == 1 else tp), True
    return tp, False


def _check_keys(table: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            place = f"[{where}] " if where else ""
            raise config_error(
                f"{place}unknown key {str(key)[:80]!r} (allowed: {', '.join(allowed)}){hint}"
            )


def _table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise config_error(f"[{where}] must be a table, got {type(value).__name__}")
    return value


def prefixed(prefix: str, exc: Exception) -> ValueError:
    """A ConfigError with `prefix` in front of `exc`'s message."""
    return config_error(f"{prefix} {exc}")


def from_table(cls: type[_T], table: Any, where: str = "", *, base_dir: Path | None = None) -> _T:
    """Build the spec dataclass `cls` from its TOML table; missing keys take defaults.

    Parameters
    ----------
    cls : type
        A spec dataclass (or ``exoctl.LegParams``).
    table : mapping
        The table.
    where : str
        Dotted name of the table, for messages (``"true_leg.exo"``).
    base_dir : Path, optional
        Directory against which relative path fields are resolved.

    Returns
    -------
    cls

    Raises
    ------
    ConfigError
        For a non-table, unknown or missing keys, or values the class refuses; the
        message names the table.
    """
    table = _table(table, where or "document")
    if cls is _core.LegParams:
        names = ("m1", "m2", "l1", "l2", "lc1", "lc2", "i1", "i2", "g")
        _check_keys(table, names, where)
        missing = [n for n in names[:-1] if n not in table]
        if missing:
            raise config_error(f"[{where}] missing key {missing[0]!r}")
        try:
            return typing.cast(_T, _core.LegParams(**table))
        except _core.ConfigError as exc:
            raise prefixed(f"[{where}]", exc) from None
    allowed, plan = _plan(typing.cast(type, cls))
    _check_keys(table, allowed, where)
    kwargs: dict[str, Any] = {}
    for name, value in table.items():
        inner, is_path = plan[name]
        if inner is not None:
            sub = f"{where}.{name}" if where else name
            kwargs[name] = from_table(inner, value, sub, base_dir=base_dir)
        elif is_path and isinstance(value, str) and value and base_dir:
            path = Path(value)
            kwargs[name] = str(path if path.is_absolute() else resolve_input(base_dir / path))
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except _core.ConfigError as exc:
        if not where:
            raise
        raise prefixed(f"[{where}]", exc) from None
