"""The paper's published results (Table 1), exactly as printed.

Values are in rad, for a 3 s run with T = 0.001 s (Section 4). They are kept verbatim,
including one impossible entry: FTSMC's hip MAE (0.0370 rad) exceeds its hip RMSE
(0.0056 rad), while ``MAE <= RMSE`` holds for every error signal (errata item 17). That
entry is listed in :data:`INCONSISTENT`; comparisons should not rely on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from exoctl.metrics import Row

__all__ = [
    "INCONSISTENT",
    "TABLE1",
    "PublishedRow",
    "check_consistency",
    "format_comparison",
    "table1",
]


@dataclass(frozen=True)
class PublishedRow:
    """One row of Table 1 ("Performance indicators of the three controllers").

    Attributes
    ----------
    controller : str
        exoctl's controller name (``"afoftsmc"``, ``"csmc"``, ``"ftsmc"``).
    label : str
        The row label as printed.
    hip_rmse, hip_mae, hip_max, knee_rmse, knee_mae, knee_max : float
        RMSE, MAE and MTE of the hip and knee tracking error, rad.
    """

    controller: str
    label: str
    hip_rmse: float
    hip_mae: float
    hip_max: float
    knee_rmse: float
    knee_mae: float
    knee_max: float


#: Table 1 in printed order.
TABLE1: tuple[PublishedRow, ...] = (
    PublishedRow("afoftsmc", "AFOFTSMC (Proposed)", 0.0056, 0.0026, 0.0300, 0.0075, 0.0057, 0.0529),
    PublishedRow("csmc", "CSMC [26]", 0.0066, 0.0056, 0.0174, 0.0189, 0.0166, 0.0529),
    PublishedRow("ftsmc", "FTSMC [27]", 0.0056, 0.0370, 0.0253, 0.0128, 0.0105, 0.0529),
)

#: Published entries that cannot be right, as ``(controller, field) -> reason``.
INCONSISTENT: dict[tuple[str, str], str] = {
    ("ftsmc", "hip_mae"): (
        "published hip MAE 0.0370 rad exceeds hip RMSE 0.0056 rad; MAE <= RMSE always "
        "(errata item 17)"
    ),
}


def table1() -> dict[str, PublishedRow]:
    """Table 1 keyed by exoctl's controller name, in printed order.

    Returns
    -------
    dict of str to PublishedRow
    """
    return {row.controller: row for row in TABLE1}


def check_consistency(row: PublishedRow) -> list[str]:
    """List the violations of ``MAE <= RMSE <= MTE`` in a row.

    Parameters
    ----------
    row : PublishedRow

    Returns
    -------
    list of str
        One message per violation, e.g. ``"hip: MAE 0.037 > RMSE 0.0056"``; empty if
        the row is consistent.
    """
    problems = []
    for joint in ("hip", "knee"):
        r, a, m = (getattr(row, f"{joint}_{k}") for k in ("rmse", "mae", "max"))
        if a > r:
            problems.append(f"{joint}: MAE {a} > RMSE {r}")
        if r > m:
            problems.append(f"{joint}: RMSE {r} > MTE {m}")
    return problems


def format_comparison(rows: Sequence[Row], *, note: str = "") -> str:
    """Our Table 1 beside the published one: per controller an ``exoctl`` and a ``paper`` line.

    Parameters
    ----------
    rows : sequence of Row
        exoctl's indicators (:func:`exoctl.metrics.table`), labelled by controller name.
        Rows without a published counterpart get no ``paper`` line.
    note : str
        Shown in the title line, e.g. ``"plant=continuous, N=3000"``.

    Returns
    -------
    str
        Aligned text, no trailing newline. Published entries listed in
        :data:`INCONSISTENT` are marked ``*`` and explained below the table.
    """
    published = table1()
    names = ("rmse", "mae", "max")
    heads = [f"{j} {h}" for j in ("hip", "knee") for h in ("RMSE", "MAE", "MTE")]
    keys = [f"{j}_{k}" for j in ("hip", "knee") for k in names]
    label_w = max(len("controller"), *(len(r.controller) for r in rows)) if rows else 10
    w = 10
    title = "Table 1: tracking error (rad), exoctl vs published"
    lines = [f"{title} ({note})" if note else title]
    lines.append(
        f"{'controller':<{label_w}}  {'source':<6}  " + " ".join(f"{h:>{w}}" for h in heads)
    )
    footnotes: list[str] = []
    for row in rows:
        ours = " ".join(_num(getattr(row, k), w) for k in keys)
        lines.append(f"{row.controller.upper():<{label_w}}  {'exoctl':<6}  {ours}")
        pub = published.get(row.controller)
        if pub is None:
            continue
        cells = []
        for k in keys:
            value = getattr(pub, k)
            reason = INCONSISTENT.get((row.controller, k))
            if reason is not None:
                cells.append(f"{value:.4f}*".rjust(w))
                footnotes.append(f"* {row.controller.upper()}: {reason}")
            else:
                cells.append(f"{value:.4f}".rjust(w))
        lines.append(f"{'':<{label_w}}  {'paper':<6}  " + " ".join(cells))
    lines.extend(footnotes)
    return "\n".join(lines)


def _num(x: float, width: int) -> str:
    # Four decimals like the paper, unless that would hide the leading digits.
    if math.isfinite(x) and x != 0.0 and abs(x) < 1e-3:
        return f"{x:>{width}.2e}"
    return f"{x:>{width}.4f}"
