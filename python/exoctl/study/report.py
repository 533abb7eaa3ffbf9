"""Summary table and figures of a finished study, chosen by the study's shape.

- one numeric swept factor (a 1-D sweep, possibly per controller): each metric's median
  against the factor, with the interquartile band over the runs of each point, one line
  per controller (``sweep_METRIC.png``);
- two numeric swept factors (a 2-D grid): a heatmap of the median per controller
  (``heatmap_METRIC.png``);
- drawn factors (Monte Carlo, LHS): box plots of each metric per group of the swept
  factors, e.g. per controller (``box_METRIC.png``);
- a Sobol design: first- and total-order indices with 95 % confidence intervals from
  SALib (``pip install "exoctl[sobol]"``), per group (``sobol_METRIC.png``,
  ``sobol.csv``).

Every report writes ``summary.csv`` (:meth:`StudyResult.summary` grouped by the swept
factors) and prints it.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from exoctl._io import atomic_save
from exoctl.study.runner import StudyResult

__all__ = ["DEFAULT_METRICS", "report", "sobol_indices"]

#: Metrics shown when none are asked for.
DEFAULT_METRICS = ("knee_rmse", "hip_rmse")


def _swept(info: dict[str, Any]) -> list[str]:
    """The columns of the crossed factors (grid, choice, zip), file order."""
    return [
        p for f in info["factors"] if f["kind"] in ("grid", "choice", "zip") for p in f["fields"]
    ]


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def _writer(data: bytes) -> Callable[[IO[bytes]], None]:
    def write(f: IO[bytes]) -> None:
        f.write(data)

    return write


def _positive(values: Any) -> bool:
    """Whether a log scale shows `values`: some finite, and all of those above zero."""
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    return bool(x.size) and bool((x > 0).all())


def _yscale(ax: Any, values: Any) -> None:
    # Log for metrics spanning decades; linear when a value is 0 (e.g. saturated), as
    # matplotlib refuses a log axis with nothing positive and hides the zeros otherwise.
    ax.set_yscale("log" if _positive(values) else "linear")


def _split(df: Any, swept: list[str]) -> tuple[list[str], list[str]]:
    """Numeric swept columns (axes) and the others (groups, e.g. controller)."""
    numeric = [c for c in swept if df[c].dtype.kind in "fi" and df[c].nunique() > 1]
    return numeric, [c for c in swept if c not in numeric]


def _group_label(key: Any, names: Sequence[str]) -> str:
    key = key if isinstance(key, tuple) else (key,)
    return ", ".join(f"{k}" for k in key) if names else "all"


def _groups(df: Any, names: list[str]) -> Any:
    return df.groupby(names, sort=True) if names else [((), df)]


def sobol_indices(result: StudyResult, metric: str) -> Any:
    """First- and total-order Sobol indices of `metric`, per group of swept factors.

    Parameters
    ----------
    result : StudyResult
        A study with sobol factors.
    metric : str

    Returns
    -------
    pandas.DataFrame
        Columns: the group columns, ``replicate``, ``factor``, ``S1``, ``S1_conf``,
        ``ST``, ``ST_conf`` (95 % confidence half-widths, SALib's bootstrap).
    """
    import pandas as pd
    from SALib.analyze import sobol

    info = result.info
    factors = [f for f in info["factors"] if f["kind"] == "sobol"]
    labels: list[str] = [f["fields"][0] for f in factors]
    problem = {"num_vars": len(factors), "names": labels, "bounds": [f["args"] for f in factors]}
    df = result.to_pandas().sort_values("run")
    names = [*_swept(info), "replicate"]
    rows = []
    for key, g in _groups(df, names):
        y = g[metric].to_numpy(dtype=float)
        si = sobol.analyze(problem, y, calc_second_order=False, conf_level=0.95, seed=info["seed"])
        key = key if isinstance(key, tuple) else (key,)
        for i, name in enumerate(labels):
            rows.append(
                {
                    **dict(zip(names, key, strict=True)),
                    "factor": name,
                    "S1": si["S1"][i],
                    "S1_conf": si["S1_conf"][i],
                    "ST": si["ST"][i],
                    "ST_conf": si["ST_conf"][i],
                }
            )
    return pd.DataFrame(rows)


def report(
    out: str | Path, metrics: Sequence[str] = DEFAULT_METRICS, *, echo: bool = True
) -> list[Path]:
    """Write the summary and figures of the study in `out`; return the files written.

    Parameters
    ----------
    out : str or Path
        A study's output directory (``results.parquet``, ``study.json``).
    metrics : sequence of str
        Metric columns to show.
    echo : bool
        Print the summary table (and Sobol indices) to stdout.

    Returns
    -------
    list of Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    result = StudyResult.load(out)
    info = result.info
    df = result.to_pandas()
    swept = _swept(info)
    numeric, others = _split(df, swept)
    summary = result.summary(by=swept, metrics=metrics)
    # Everything is made before anything is written, and report.txt is written last: a
    # failure leaves the earlier report (or none), never part of this one.
    files: dict[Path, bytes] = {out / "summary.csv": summary.to_csv(index=False).encode()}
    text = io.StringIO()
    print(f"study {info['name']!r}: {len(df)} runs, kind {info['kind']}", file=text)
    print(summary.to_string(index=False), file=text)
    ok = df[df["outcome"] == "ok"]
    if ok.empty:
        outcomes = df["outcome"].value_counts().sort_index()
        counts = ", ".join(f"{k}: {v}" for k, v in outcomes.items())
        print(f"\nno finished runs (outcome ok; {counts}): no figures", file=text)
        metrics = ()
    for m in metrics:
        if info["kind"] == "sobol":
            idx = sobol_indices(result, m)
            files[out / f"sobol_{m}.csv"] = idx.to_csv(index=False).encode()
            print(f"\nSobol indices of {m} (95 % CI half-widths):", file=text)
            print(idx.to_string(index=False), file=text)
            labels = idx["factor"].unique().tolist()
            fig, ax = plt.subplots(figsize=(7, 4))
            groups = list(_groups(idx, [c for c in idx.columns if c in swept]))
            width = 0.8 / (2 * len(groups))
            x = np.arange(len(labels))
            for gi, (key, g) in enumerate(groups):
                lab = _group_label(key, swept)
                g = g.groupby("factor", sort=False).mean(numeric_only=True).reindex(labels)
                base = x + (2 * gi) * width
                ax.bar(base, g["S1"], width, yerr=g["S1_conf"], label=f"S1 {lab}", capsize=3)
                ax.bar(
                    base + width, g["ST"], width, yerr=g["ST_conf"], label=f"ST {lab}", capsize=3
                )
            ax.set_xticks(x + 0.4 - width / 2, labels, rotation=15)
            ax.set_ylabel(f"Sobol index of {m}")
            ax.legend(fontsize=7)
            files[out / f"sobol_{m}.png"] = _png(fig)
        elif info["kind"] == "monte-carlo" or not numeric:
            fig, ax = plt.subplots(figsize=(7, 4))
            groups = list(_groups(ok, swept))
            ax.boxplot([g[m].to_numpy(dtype=float) for _, g in groups])
            ax.set_xticks(range(1, len(groups) + 1), [_group_label(k, swept) for k, _ in groups])
            ax.set_ylabel(f"{m} ({_unit(result, m)})")
            _yscale(ax, ok[m])
            files[out / f"box_{m}.png"] = _png(fig)
        elif len(numeric) == 1:
            (xcol,) = numeric
            fig, ax = plt.subplots(figsize=(7, 4))
            for key, g in _groups(ok, others):
                q = g.groupby(xcol)[m].quantile([0.25, 0.5, 0.75]).unstack()
                line = ax.plot(q.index, q[0.5], marker="o", label=_group_label(key, others))
                ax.fill_between(q.index, q[0.25], q[0.75], alpha=0.25, color=line[0].get_color())
            ax.set_xlabel(xcol)
            ax.set_ylabel(f"{m} ({_unit(result, m)}), median and IQR")
            _yscale(ax, ok[m])
            if df[xcol].min() > 0 and df[xcol].max() / df[xcol].min() > 50:
                ax.set_xscale("log")
            ax.legend()
            files[out / f"sweep_{m}.png"] = _png(fig)
        else:
            xcol, ycol = numeric[:2]
            groups = list(_groups(ok, others))
            fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4), squeeze=False)
            log = _positive(ok[m])  # one colour scale for every panel
            for ax, (key, g) in zip(axes[0], groups, strict=True):
                grid = g.groupby([ycol, xcol])[m].median().unstack()
                im = ax.imshow(
                    np.log10(grid.to_numpy()) if log else grid.to_numpy(),
                    origin="lower",
                    aspect="auto",
                )
                ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns], rotation=45)
                ax.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.index])
                ax.set_xlabel(xcol)
                ax.set_ylabel(ycol)
                ax.set_title(_group_label(key, others))
                fig.colorbar(im, ax=ax, label=f"{'log10 ' if log else ''}median {m}")
            files[out / f"heatmap_{m}.png"] = _png(fig)
    files[out / "report.txt"] = text.getvalue().encode()
    for path, data in files.items():
        atomic_save(path, _writer(data))
    if echo:
        print(text.getvalue(), end="")
    return list(files)


def _unit(result: StudyResult, metric: str) -> str:
    meta = result.table.schema.field(metric).metadata or {}
    return str(meta.get(b"unit", b"").decode())
