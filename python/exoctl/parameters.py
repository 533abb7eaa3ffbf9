"""Controller parameters explained: ``exoctl params [NAME ...]``.

The table (name, default, unit, meaning, paper equation) is the compiled core's,
:func:`exoctl.controller_params`, the same one that parses parameter dicts; this module
only prints it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from exoctl import _core

__all__ = ["add_subparser", "command", "format_params"]

#: Controller names in the order ``exoctl params`` prints them without arguments.
_ORDER = ("csmc", "ftsmc", "afoftsmc")
_HEADS = ("parameter", "default", "unit", "paper eq.", "meaning")


def _value(v: object) -> str:
    if isinstance(v, float):
        return format(v, ".12g")
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def format_params(name: str) -> str:
    """Controller `name`'s parameters as an aligned text table.

    Parameters
    ----------
    name : str
        ``"csmc"``, ``"ftsmc"`` or ``"afoftsmc"``, in any case.

    Returns
    -------
    str
        A title line, a header and one line per parameter; no trailing newline.

    Raises
    ------
    ConfigError
        If `name` is not a controller.

    Examples
    --------
    >>> print(format_params("CSMC").splitlines()[0])
    csmc: 3 parameters (per-joint values are [hip, knee])
    """
    params = _core.controller_params(name)
    cells = [
        (p["name"], _value(p["default"]), p["unit"], p["equation"], p["meaning"]) for p in params
    ]
    widths = [max(len(row[i]) for row in [_HEADS, *cells]) for i in range(len(_HEADS) - 1)]
    lines = [f"{name.lower()}: {len(params)} parameters (per-joint values are [hip, knee])"]
    for row in [_HEADS, *cells]:
        lines.append(
            "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=False)) + "  " + row[-1]
        )
    return "\n".join(lines)


def add_subparser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``exoctl params`` to the command line's subcommands."""
    p = sub.add_parser(
        "params",
        help="explain a controller's parameters (default, unit, meaning, paper equation)",
        description="Print each parameter of the named controllers (all three if none): "
        "name, default, unit, meaning and the paper's equation number.",
    )
    p.add_argument("name", nargs="*", metavar="NAME", help="csmc, ftsmc or afoftsmc (any case)")


def command(args: argparse.Namespace) -> int:
    """Run ``exoctl params`` with parsed `args`; returns the exit status.

    An unknown name raises :class:`~exoctl.ConfigError` (exit status 2 from ``main``).
    """
    names: Sequence[str] = args.name or _ORDER
    print("\n\n".join(format_params(n) for n in names))
    return 0
