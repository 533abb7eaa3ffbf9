"""Figures like the paper's Figures 3-6, drawn with matplotlib's Agg canvas.

matplotlib is imported when a figure is made, not when :mod:`exoctl` is imported. The
figures are :class:`matplotlib.figure.Figure` objects on an Agg canvas, created without
``pyplot``, so they work headless and leave pyplot's global state alone.

Every function takes the runs as a mapping ``label -> Result`` (in legend order); all runs
must share one time grid and one reference.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from exoctl._io import atomic_save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from exoctl.reference import FitReport, FourierSeries, GaitSamples
    from exoctl.simulation import Result

__all__ = [
    "FIGURES",
    "reference_figure",
    "save_all",
    "save_png",
    "sliding_figure",
    "torque_figure",
    "tracking_error_figure",
    "tracking_figure",
]

_JOINTS = ("hip", "knee")
# One colour per controller, the same in every figure; other labels cycle through these.
_COLORS = {"csmc": "tab:blue", "ftsmc": "tab:green", "afoftsmc": "tab:red"}
_CYCLE = ("tab:blue", "tab:green", "tab:red", "tab:purple", "tab:orange", "tab:brown")


def _check(results: Mapping[str, Result]) -> None:
    if not results:
        raise ValueError("no results to plot")
    first = next(iter(results.values()))
    for label, r in results.items():
        if r.t.shape != first.t.shape or not np.array_equal(r.t, first.t):
            raise ValueError(f"result {label!r} has a different time grid from the first one")


def _new_figure(title: str) -> tuple[Figure, list[Axes]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(fig.subplots(2, 1, sharex=True))
    fig.suptitle(title)
    return fig, axes


def _color(label: str, index: int) -> str:
    return _COLORS.get(label.lower(), _CYCLE[index % len(_CYCLE)])


def _per_joint(
    results: Mapping[str, Result],
    title: str,
    ylabels: tuple[str, str],
    series: Callable[[Result], np.ndarray],
    *,
    reference: bool = False,
) -> Figure:
    _check(results)
    fig, axes = _new_figure(title)
    first = next(iter(results.values()))
    for j, ax in enumerate(axes):
        if reference:
            # Drawn on top (zorder) so that tracking runs do not hide it.
            ax.plot(first.t, first.q_ref[j], "k--", lw=1.2, label="reference", zorder=3)
        for i, (label, r) in enumerate(results.items()):
            ax.plot(
                r.t, series(r)[j], color=_color(label, i), lw=0.9, alpha=0.85, label=label.upper()
            )
        ax.set_ylabel(ylabels[j])
        ax.set_title(f"({'ab'[j]}) {_JOINTS[j]} joint", loc="left", fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time (s)")
    return fig


def tracking_figure(results: Mapping[str, Result]) -> Figure:
    """Figure 3: joint angles of each run and the reference.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _per_joint(
        results,
        "Trajectory tracking",
        ("hip flexion q1 (rad)", "knee angle q2 (rad, flexion < 0)"),
        lambda r: r.q,
        reference=True,
    )


def torque_figure(results: Mapping[str, Result]) -> Figure:
    """Figure 4: control torques ``u(k)``.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _per_joint(
        results, "Control input", ("hip torque u1 (N·m)", "knee torque u2 (N·m)"), lambda r: r.tau
    )


def tracking_error_figure(results: Mapping[str, Result]) -> Figure:
    """Figure 5: tracking errors ``e = q_ref - q``.

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _per_joint(
        results, "Tracking error", ("hip error e1 (rad)", "knee error e2 (rad)"), lambda r: r.e
    )


def sliding_figure(results: Mapping[str, Result]) -> Figure:
    """Figure 6: sliding variables ``s(k)`` (each controller's own surface).

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _per_joint(results, "Sliding variables", ("s1 (hip)", "s2 (knee)"), lambda r: r.s)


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
    # Two lines: the source (often a long path), then the numbers.
    fig, axes = _new_figure(report.summary().replace(": ", ":\n", 1))
    fig.suptitle(fig.get_suptitle(), fontsize="small")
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
        ax.set_title(f"({'ab'[j]}) {_JOINTS[j]} joint", loc="left", fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time from the first sample (s)")
    return fig


def save_all(results: Mapping[str, Result], out_dir: str | Path, *, dpi: int = 120) -> list[Path]:
    """Write the four figures as PNG files to `out_dir` (each atomically).

    Parameters
    ----------
    results : mapping of str to Result
        Runs in legend order.
    out_dir : str or Path
        Output directory; created if missing.
    dpi : int
        Resolution of the PNG files.

    Returns
    -------
    list of Path
        The files written, in :data:`FIGURES` order.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in FIGURES.items():
        written.append(save_png(make(results), out / name, dpi=dpi))
    return written
