"""Figures like the paper's Figures 3-6, drawn with matplotlib.

matplotlib is imported when a figure is made, not when :mod:`exoctl` is imported.

Every function takes the runs as a mapping ``label -> Result`` (in legend order) and
returns the :class:`matplotlib.figure.Figure` it drew on. With ``axes=`` (one Axes per
entry of ``joints``, default hip then knee) it draws into the caller's axes and returns
their figure; without, it makes a new Figure on an Agg canvas, created without
``pyplot``, so it works headless and leaves pyplot's global state alone. Runs may have
different time grids and different references: each run is drawn against its own time,
and each distinct reference is drawn once.

The figures follow matplotlib's settings at call time, so a style sheet
(``matplotlib.style.context``) restyles them: colours are the colour cycle's ``"C0"``,
``"C2"``, ``"C3"``..., line widths and marker sizes are multiples of ``lines.linewidth``
and ``lines.markersize``, and nothing here sets fonts, grids or sizes. exoctl's own look
(:data:`STYLE`: figure size, grid) is applied only by :func:`save_all`, i.e. to the files
``exoctl paper`` writes.

Overlapping runs stay visible: each controller has its own colour, dash pattern, marker
(every tenth of the run, staggered) and drawing order (AFOFTSMC thin and lowest, CSMC
wide over it, FTSMC dashed on top).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from exoctl._io import atomic_save
from exoctl.result import JOINTS, SIGNALS

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from exoctl.reference import FitReport, FourierSeries, GaitSamples
    from exoctl.result import Result

__all__ = [
    "FIGURES",
    "STYLE",
    "reference_figure",
    "save_all",
    "save_png",
    "sliding_figure",
    "torque_figure",
    "tracking_error_figure",
    "tracking_figure",
]

Array = NDArray[np.float64]

#: exoctl's look for the files of :func:`save_all` (``exoctl paper``): matplotlib
#: rcParams, applied with ``matplotlib.rc_context`` around each figure written.
STYLE: Mapping[str, Any] = {
    "figure.figsize": (8.0, 6.0),
    "figure.constrained_layout.use": True,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.titlesize": "medium",
    "legend.fontsize": "small",
}

_FLEXION = {"hip": "flexion > 0", "knee": "flexion < 0"}
#: Markers per run: one every `_MARKS`-th of the run.
_MARKS = 10


@dataclass(frozen=True)
class _Look:
    color: str
    linestyle: str | tuple[float, tuple[float, ...]]
    marker: str
    #: Multiple of rcParams["lines.linewidth"].
    width: float
    zorder: float


# CSMC and FTSMC track almost identically: CSMC is drawn wide, FTSMC dashed over it;
# AFOFTSMC, whose torque and sliding variable swing every step (a band), thin and below
# both so that it does not cover them; markers differ too.
_LOOKS = {
    "csmc": _Look("C0", "-", "o", 1.8, 2.2),
    "ftsmc": _Look("C2", (0.0, (5.0, 2.5)), "s", 1.0, 2.3),
    "afoftsmc": _Look("C3", "-", "^", 0.7, 2.1),
}
# Other labels, in order: colours, dashes and markers none of the controllers use first.
_OTHER_COLORS = ("C1", "C4", "C5", "C6", "C7", "C8", "C9")
_OTHER_DASHES: tuple[str | tuple[float, tuple[float, ...]], ...] = (
    "-.",
    ":",
    (0.0, (8.0, 2.0, 2.0, 2.0)),
    "--",
)
_OTHER_MARKERS = ("D", "v", "P", "X", "*", "h", "<", ">")


def _looks(labels: Sequence[str]) -> list[_Look]:
    """The look of each run, colours resolved now: a "CN" colour is otherwise looked up in
    the colour cycle in effect when the figure is drawn, not the one it was made under."""
    from matplotlib.colors import to_hex

    out = []
    others = 0
    for label in labels:
        look = _LOOKS.get(label.lower())
        if look is None:
            i = others
            others += 1
            look = _Look(
                _OTHER_COLORS[i % len(_OTHER_COLORS)],
                _OTHER_DASHES[i % len(_OTHER_DASHES)],
                _OTHER_MARKERS[i % len(_OTHER_MARKERS)],
                1.0,
                2.4 + 0.01 * i,
            )
        out.append(replace(look, color=to_hex(look.color, keep_alpha=True)))
    return out


def _root_figure(ax: Axes) -> Figure:
    from matplotlib.figure import Figure

    fig: Any = ax.figure
    # An Axes of a SubFigure: its root Figure is what the caller saves.
    while not isinstance(fig, Figure):
        fig = fig.figure
    return fig


def _setup(
    results: Mapping[str, Result],
    title: str,
    axes: Axes | Sequence[Axes] | None,
    joints: Sequence[str],
) -> tuple[Figure, list[Axes], list[int], bool]:
    """The figure, one Axes per joint, the joints' row indices, and whether it is new."""
    if not results:
        raise ValueError("no results to plot")
    joints = [joints] if isinstance(joints, str) else list(joints)
    bad = [j for j in joints if j not in JOINTS]
    if bad or not joints:
        raise ValueError(f"joints must be some of {JOINTS}, got {joints!r}")
    rows = [JOINTS.index(j) for j in joints]
    if axes is None:
        import matplotlib as mpl
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        rc = mpl.rcParams
        # Constrained layout unless the user's settings choose a layout engine.
        chosen = rc["figure.constrained_layout.use"] or rc["figure.autolayout"]
        fig = Figure(layout=None if chosen else "constrained")
        FigureCanvasAgg(fig)
        made = fig.subplots(len(joints), 1, sharex=True, squeeze=False)
        fig.suptitle(title)
        return fig, list(made[:, 0]), rows, True
    from matplotlib.axes import Axes as _Axes

    given = [axes] if isinstance(axes, _Axes) else list(axes)
    if len(given) != len(joints):
        raise ValueError(
            f"axes: need one Axes per joint ({len(joints)}: {', '.join(joints)}), got {len(given)}"
        )
    return _root_figure(given[0]), given, rows, False


def _finish(axes: list[Axes], rows: list[int], ylabel: str, *, legend_title: str = "") -> None:
    for ax, j in zip(axes, rows, strict=True):
        joint = JOINTS[j]
        ax.set_ylabel(SIGNALS[ylabel].axis_label(joint))
        ax.set_title(f"({'ab'[j]}) {joint} joint ({_FLEXION[joint]})", loc="left")
        ax.legend(title=legend_title or None)
    t = SIGNALS["t"]
    axes[-1].set_xlabel(f"{t.label} ({t.unit})")


def _line(ax: Axes, t: Array, y: Array, look: _Look, label: str, position: int, count: int) -> None:
    import matplotlib as mpl

    step = max(1, len(t) // _MARKS)
    ax.plot(
        t,
        y,
        color=look.color,
        linestyle=look.linestyle,
        linewidth=look.width * mpl.rcParams["lines.linewidth"],
        marker=look.marker,
        markersize=0.8 * mpl.rcParams["lines.markersize"],
        # Staggered so that the markers of overlapping runs do not cover each other.
        markevery=(position * step // count, step),
        zorder=look.zorder,
        label=label,
    )


def _per_joint(
    results: Mapping[str, Result],
    title: str,
    series: Callable[[Result], Array],
    axes: Axes | Sequence[Axes] | None,
    joints: Sequence[str],
    first: Callable[[Axes, int], None] | None = None,
) -> tuple[Figure, list[Axes], list[int]]:
    fig, axs, rows, _ = _setup(results, title, axes, joints)
    looks = _looks(list(results))
    for ax, j in zip(axs, rows, strict=True):
        if first is not None:
            first(ax, j)
        for i, ((label, r), look) in enumerate(zip(results.items(), looks, strict=True)):
            _line(ax, r.t, series(r)[j], look, label.upper(), i, len(results))
    return fig, axs, rows


def _draw_references(ax: Axes, results: Mapping[str, Result], j: int) -> None:
    """One line per distinct reference of joint `j` (time and values), labelled with the
    runs that share it when there is more than one."""
    import matplotlib as mpl

    distinct: list[tuple[Array, Array, list[str]]] = []
    for label, r in results.items():
        for t, y, users in distinct:
            if np.array_equal(t, r.t) and np.array_equal(y, r.q_ref[j]):
                users.append(label)
                break
        else:
            distinct.append((r.t, r.q_ref[j], [label]))
    looks = dict(zip(results, _looks(list(results)), strict=True))
    width = 1.2 * mpl.rcParams["lines.linewidth"]
    for t, y, users in distinct:
        if len(distinct) == 1:
            color, label = mpl.rcParams["text.color"], "reference"
        else:
            color = looks[users[0]].color
            label = f"reference ({', '.join(u.upper() for u in users)})"
        # On top (zorder 3), so that tracking runs do not hide it.
        ax.plot(t, y, color=color, linestyle=(0, (2, 2)), linewidth=width, label=label, zorder=3)


def tracking_figure(
    results: Mapping[str, Result],
    *,
    axes: Axes | Sequence[Axes] | None = None,
    joints: Sequence[str] = JOINTS,
) -> Figure:
    """Figure 3: joint angles of each run and each distinct reference.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    axes : Axes or sequence of Axes, optional
        Draw into these, one per entry of `joints`; default: a new figure.
    joints : sequence of {"hip", "knee"}
        Which joints, in order.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or the (root) figure of `axes`.

    Raises
    ------
    ValueError
        For no results, an unknown joint or a wrong number of axes.
    """
    fig, axs, rows = _per_joint(
        results,
        "Trajectory tracking",
        lambda r: r.q,
        axes,
        joints,
        first=lambda ax, j: _draw_references(ax, results, j),
    )
    _finish(axs, rows, "q")
    return fig


def _clip_spikes(ax: Axes, runs: list[tuple[str, Array, Array]], unit: str) -> bool:
    """Limit the y axis to the bulk of the data when a few samples dwarf it, and annotate
    each run's largest off-scale sample. Returns whether the axis was clipped.

    The bulk is the range without each end's ``ceil(0.1 %)`` most extreme samples (at
    least one), padded by 10 %; the axis is clipped only if the full range is more than
    twice that.
    """
    values = np.concatenate([y[np.isfinite(y)] for _, _, y in runs])
    if values.size < 3:
        return False
    ordered = np.sort(values)
    k = max(1, math.ceil(1e-3 * values.size))
    lo, hi = ordered[k], ordered[-1 - k]
    pad = 0.1 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    lim = (lo - pad, hi + pad)
    if ordered[-1] - ordered[0] <= 2.0 * (lim[1] - lim[0]):
        return False
    ax.set_ylim(*lim)
    for n, (label, t, y) in enumerate(runs):
        off = np.flatnonzero((y > lim[1]) | (y < lim[0]))
        if off.size == 0:
            continue
        peak = off[np.argmax(np.abs(y[off]))]
        top = bool(y[peak] > lim[1])
        ax.annotate(
            f"{label}: {y[peak]:.4g} {unit} at t = {t[peak]:.4g} s (off scale)",
            xy=(float(t[peak]), lim[1] if top else lim[0]),
            xytext=(12, (-14 if top else 14) * (n + 1)),
            textcoords="offset points",
            va="top" if top else "bottom",
            arrowprops={"arrowstyle": "->"},
        )
    return True


def torque_figure(
    results: Mapping[str, Result],
    *,
    axes: Axes | Sequence[Axes] | None = None,
    joints: Sequence[str] = JOINTS,
    clip: bool = True,
) -> Figure:
    """Figure 4: control torques ``u(k)``.

    AFOFTSMC's first torque (~530 N·m at the hip on the paper's scenario) is ten times
    the rest of the run (tens of N·m). With `clip`, an axis whose full range is more
    than twice the range of its bulk (all but each end's 0.1 % most extreme samples) is
    limited to the bulk, and each run's largest off-scale torque is annotated with its
    value and time.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    axes : Axes or sequence of Axes, optional
        Draw into these, one per entry of `joints`; default: a new figure.
    joints : sequence of {"hip", "knee"}
        Which joints, in order.
    clip : bool
        Clip the y axis to the bulk of the data when a few samples dwarf it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs, rows = _per_joint(results, "Control input", lambda r: r.tau, axes, joints)
    if clip:
        for ax, j in zip(axs, rows, strict=True):
            runs = [(label.upper(), r.t, r.tau[j]) for label, r in results.items()]
            _clip_spikes(ax, runs, SIGNALS["tau"].unit)
    _finish(axs, rows, "tau")
    return fig


def tracking_error_figure(
    results: Mapping[str, Result],
    *,
    axes: Axes | Sequence[Axes] | None = None,
    joints: Sequence[str] = JOINTS,
) -> Figure:
    """Figure 5: tracking errors ``e = q_ref - q``.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    axes : Axes or sequence of Axes, optional
        Draw into these, one per entry of `joints`; default: a new figure.
    joints : sequence of {"hip", "knee"}
        Which joints, in order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs, rows = _per_joint(results, "Tracking error", lambda r: r.e, axes, joints)
    _finish(axs, rows, "e")
    return fig


def _envelope(t: Array, y: Array, max_points: int) -> tuple[Array, Array, Array, Array, int]:
    """Bin centres, bin means, minima and maxima of at most `max_points` equal bins (the
    last may be shorter), and the bin width in samples."""
    width = max(1, math.ceil(len(t) / max_points))
    bins = math.ceil(len(t) / width)
    pad = bins * width - len(t)

    def binned(a: Array) -> Array:
        return np.concatenate([a, np.full(pad, np.nan)]).reshape(bins, width)

    tb, yb = binned(t), binned(y)
    # A run that stopped early may leave non-finite samples in a bin: that bin is a gap
    # in the envelope, not a warning.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return (
            np.nanmean(tb, axis=1),
            np.nanmean(yb, axis=1),
            np.nanmin(yb, axis=1),
            np.nanmax(yb, axis=1),
            width,
        )


def sliding_figure(
    results: Mapping[str, Result],
    *,
    axes: Axes | Sequence[Axes] | None = None,
    joints: Sequence[str] = JOINTS,
    max_points: int = 150,
) -> Figure:
    """Figure 6: sliding variables ``s(k)`` (each controller's own surface), rad/s.

    Every surface (eqs. 15, 50, 52) contains the velocity error with coefficient 1, so
    ``s`` has its unit, rad/s, for all three controllers. ``s`` swings every step under
    the paper's disturbance ``5 sin(k)``, which drawn sample by sample is a solid band.
    A run longer than `max_points` samples is drawn as an envelope instead: the
    minimum-to-maximum band (translucent) and the mean (line) of each of at most
    `max_points` equal bins; the legend title gives the bin width.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    axes : Axes or sequence of Axes, optional
        Draw into these, one per entry of `joints`; default: a new figure.
    joints : sequence of {"hip", "knee"}
        Which joints, in order.
    max_points : int
        Most points per drawn line (at least 2).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points}")
    fig, axs, rows, _ = _setup(results, "Sliding variables", axes, joints)
    looks = _looks(list(results))
    widths = set()
    for ax, j in zip(axs, rows, strict=True):
        for i, ((label, r), look) in enumerate(zip(results.items(), looks, strict=True)):
            if r.n_steps <= max_points:
                _line(ax, r.t, r.s[j], look, label.upper(), i, len(results))
                continue
            tc, mean, lo, hi, width = _envelope(r.t, r.s[j], max_points)
            widths.add(width)
            ax.fill_between(tc, lo, hi, color=look.color, alpha=0.25, lw=0, zorder=look.zorder - 1)
            _line(ax, tc, mean, look, label.upper(), i, len(results))
    note = ""
    if widths:
        w = ", ".join(str(x) for x in sorted(widths))
        note = f"mean of each {w} steps; band: min to max"
    _finish(axs, rows, "s", legend_title=note)
    return fig


#: File name -> figure function, as written by :func:`save_all`.
FIGURES: dict[str, Callable[[Mapping[str, Result]], Figure]] = {
    "fig3_tracking.png": tracking_figure,
    "fig4_torque.png": torque_figure,
    "fig5_error.png": tracking_error_figure,
    "fig6_sliding.png": sliding_figure,
}


def _png_writer(fig: Figure, dpi: int) -> Callable[[IO[bytes]], None]:
    def write(f: IO[bytes]) -> None:
        fig.savefig(f, format="png", dpi=dpi)

    return write


def save_png(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write one figure as a PNG file, atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Destination; its directory must exist.
    dpi : int
        Resolution.

    Returns
    -------
    Path
    """
    path = Path(path)
    atomic_save(path, _png_writer(fig, dpi))
    return path


def reference_figure(samples: GaitSamples, series: FourierSeries, report: FitReport) -> Figure:
    """The reference samples beside their periodic fit, over two periods, in degrees.

    Parameters
    ----------
    samples : GaitSamples
        The stride as loaded.
    series : FourierSeries
        Its fit (``t = 0`` at the first sample).
    report : FitReport
        Shown in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as _Figure

    fig = _Figure(layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(fig.subplots(2, 1, sharex=True))
    # Two lines: the source (often a long path), then the numbers.
    fig.suptitle(report.summary().replace(": ", ":\n", 1), fontsize="small")
    t = samples.t - samples.t[0]
    span = max(float(t[-1]), 2.0 * series.period)
    grid = np.linspace(0.0, span, 1000)
    fit = np.degrees(series.position(grid))
    data = np.degrees(samples.q)
    labels = ("hip flexion (deg)", "knee angle (deg, flexion < 0)")
    for j, ax in enumerate(axes):
        ax.plot(grid, fit[j], "k-", lw=1.0, label=f"fit, {series.harmonics} harmonics")
        ax.plot(t, data[j], "o", ms=3, color="tab:red", label=f"samples ({len(samples)})")
        ax.set_ylabel(labels[j])
        ax.set_title(f"({'ab'[j]}) {JOINTS[j]} joint", loc="left", fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time from the first sample (s)")
    return fig


def save_all(
    results: Mapping[str, Result],
    out_dir: str | Path,
    *,
    dpi: int = 120,
    style: Mapping[str, Any] | None = STYLE,
) -> list[Path]:
    """Write the four figures as PNG files to `out_dir` (each atomically).

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    out_dir : str or Path
        Output directory; created if missing.
    dpi : int
        Resolution of the PNG files.
    style : mapping, optional
        matplotlib rcParams in effect while each figure is drawn and written, over the
        current ones; default :data:`STYLE`; ``None``: the current settings only.

    Returns
    -------
    list of Path
        The files written, in :data:`FIGURES` order.
    """
    import matplotlib as mpl

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in FIGURES.items():
        rc: dict[Any, Any] = dict(style or {})
        with mpl.rc_context(rc):
            written.append(save_png(make(results), out / name, dpi=dpi))
    return written
