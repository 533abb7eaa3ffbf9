"""Command-line interface: ``exoctl paper`` and ``exoctl run SCENARIO.toml``.

``exoctl paper [--out DIR] [--plant continuous|discrete|opensim-leg|opensim-human]`` runs
the three controllers on :meth:`exoctl.Scenario.paper` (on that plant), prints exoctl's
Table 1 beside the published values and writes to DIR (default ``out/paper``):

- ``fig3_tracking.png``, ``fig4_torque.png``, ``fig5_error.png``, ``fig6_sliding.png``
- ``metrics.csv`` (one row per controller, columns of :data:`exoctl.metrics.COLUMNS`),
  ``metrics.json`` (the same with units, run settings and the published Table 1)
- ``timeseries_<controller>.csv`` (every per-step series of one run)
- ``scenario.toml`` (the scenario run, loadable with ``exoctl run``)

``exoctl run SCENARIO.toml [--out DIR]`` runs one scenario file and writes the same kinds
of files (default DIR ``out/<file stem>``). Every file is written atomically.

``exoctl bench [--json]`` measures per-step latency and runs per second on this computer
(:mod:`exoctl.bench`).

Exit status: 0 on success; 2 for invalid input (bad arguments, an unreadable or invalid
scenario or reference file, rejected parameters; message on stderr, no traceback); 3 if
a simulation diverged; 1 if an output file cannot be written; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path

import numpy as np

from exoctl import __version__, metrics, paper
from exoctl import bench as _bench
from exoctl._core import ConfigError, DivergenceError
from exoctl._io import atomic_write
from exoctl.scenario import CONTROLLERS, PLANTS, Scenario
from exoctl.simulation import SERIES, Result, simulate
from exoctl.study import cli as _study

__all__ = ["main", "write_outputs"]

EXIT_OK = 0
EXIT_WRITE_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130


class _FailureError(Exception):
    """A handled failure: message for stderr and exit status."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="exoctl",
        description="Gait-tracking sliding-mode control of a 2-DOF lower-limb exoskeleton.",
        epilog=(
            "exit status: 0 ok, 1 cannot write output, 2 invalid input, "
            "3 simulation diverged, 130 interrupted"
        ),
    )
    parser.add_argument("--version", action="version", version=f"exoctl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "paper",
        help="reproduce the paper's Section 4 (three controllers, Table 1, Figs. 3-6)",
        description="Run CSMC, FTSMC and AFOFTSMC on the paper's scenario and compare "
        "with the published Table 1.",
    )
    p.add_argument("--out", type=Path, default=Path("out/paper"), help="output directory")
    p.add_argument("--plant", choices=PLANTS, default="continuous", help="plant model")

    r = sub.add_parser("run", help="run one scenario file", description="Run a scenario file.")
    r.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    r.add_argument("--out", type=Path, default=None, help="output directory (default out/STEM)")

    _bench.add_subparser(sub)
    _study.add_subparser(sub)
    return parser


def _run_one(scenario: Scenario) -> Result:
    try:
        return simulate(scenario)
    except DivergenceError as exc:
        raise _FailureError(f"{scenario.controller}: {exc}", EXIT_DIVERGED) from None


def _timeseries_csv(result: Result) -> str:
    names = ["t"]
    columns = [result.t]
    for series in SERIES:
        data = getattr(result, series)
        names += [f"{series}1", f"{series}2"]
        columns += [data[0], data[1]]
    buf = io.StringIO()
    # %.17g keeps every float64 exactly.
    np.savetxt(
        buf,
        np.column_stack(columns),
        fmt="%.17g",
        delimiter=",",
        header=",".join(names),
        comments="",
    )
    return buf.getvalue()


def _metrics_csv(rows: Sequence[metrics.Row]) -> str:
    lines = [",".join(metrics.COLUMNS)]
    lines += [",".join([r.controller, *(repr(x) for x in r.values())]) for r in rows]
    return "\n".join(lines) + "\n"


def _metrics_json(rows: Sequence[metrics.Row], scenario: Scenario) -> str:
    doc = {
        "exoctl_version": __version__,
        "plant": scenario.plant,
        "dt": scenario.dt,
        "n_steps": scenario.n_steps,
        "units": metrics.UNITS,
        "results": {
            r.controller: {k: v for k, v in r.as_dict().items() if k != "controller"} for r in rows
        },
        "published_table1": {
            row.controller: {
                k: getattr(row, k)
                for k in ("hip_rmse", "hip_mae", "hip_max", "knee_rmse", "knee_mae", "knee_max")
            }
            for row in paper.TABLE1
        },
        "published_inconsistent": [
            {"controller": c, "field": f, "reason": why}
            for (c, f), why in paper.INCONSISTENT.items()
        ],
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def write_timeseries(result: Result, label: str, out_dir: Path) -> list[Path]:
    """Write one run's ``timeseries_<label>.csv`` to `out_dir` (created if missing).

    Written as soon as a run finishes, so an interrupted command keeps the runs it
    completed. Atomic: the file is complete or absent.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"timeseries_{label}.csv"
    atomic_write(path, _timeseries_csv(result))
    return [path]


def write_outputs(
    results: Mapping[str, Result],
    out_dir: Path,
    scenario_toml: str,
) -> list[Path]:
    """Write figures, metrics and the scenario file to `out_dir` (time series: see
    :func:`write_timeseries`).

    Parameters
    ----------
    results : mapping of str to Result
        Runs keyed by controller name, in display order.
    out_dir : Path
        Output directory; created if missing.
    scenario_toml : str
        Content of ``scenario.toml``.

    Returns
    -------
    list of Path
        Every file written.

    Raises
    ------
    OSError
        If the directory cannot be created or a file cannot be written; files already
        written stay, and no file is left half-written.
    """
    from exoctl import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = metrics.table(results)
    first = next(iter(results.values()))
    files: dict[str, str] = {
        "metrics.csv": _metrics_csv(rows),
        "metrics.json": _metrics_json(rows, first.scenario),
        "scenario.toml": scenario_toml,
    }
    written = []
    for name, text in files.items():
        atomic_write(out_dir / name, text)
        written.append(out_dir / name)
    written += plots.save_all(results, out_dir)
    return written


def _cmd_paper(args: argparse.Namespace) -> int:
    base = Scenario.paper(plant=args.plant)
    results: dict[str, Result] = {}
    written: list[Path] = []
    for name in CONTROLLERS:
        results[name] = _run_one(base.replace(controller=name))
        written += _write(partial(write_timeseries, results[name], name, args.out))
    rows = metrics.table(results)
    toml = (
        f"# `exoctl paper --plant {base.plant}` ran this scenario with controller = "
        + ", ".join(f'"{c}"' for c in CONTROLLERS)
        + "\n"
        + base.to_toml()
    )
    # Files first: a reader that stops early (`exoctl paper | head`) loses no output.
    written += _write(lambda: write_outputs(results, args.out, toml))
    print(paper.format_comparison(rows, note=f"plant={base.plant}, N={base.n_steps}"))
    print()
    print(metrics.format_table(rows))
    print(f"\nwrote {len(written)} files to {args.out}")
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    scenario = Scenario.load(args.scenario)  # OSError: reported by main() as exit 2
    result = _run_one(scenario)
    rows = metrics.table({scenario.controller: result})
    out = args.out if args.out is not None else Path("out") / args.scenario.stem
    written = _write(partial(write_timeseries, result, scenario.controller, out))
    written += _write(lambda: write_outputs({scenario.controller: result}, out, scenario.to_toml()))
    print(metrics.format_table(rows))
    print(f"\nwrote {len(written)} files to {out}")
    return EXIT_OK


def _write(write: Callable[[], list[Path]]) -> list[Path]:
    try:
        return write()
    except OSError as exc:
        where = exc.filename or "the output directory"
        raise _FailureError(
            f"cannot write {where}: {exc.strerror or exc}", EXIT_WRITE_ERROR
        ) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``exoctl`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status (see the module docstring).
    """
    args = _parser().parse_args(argv)
    commands = {"paper": _cmd_paper, "run": _cmd_run, "bench": _bench.command}
    command = {**commands, "study": _study.command}[args.command]
    try:
        return command(args)
    except _FailureError as exc:
        print(f"exoctl: error: {exc}", file=sys.stderr)
        return exc.status
    except ConfigError as exc:
        print(f"exoctl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # stdout closed by its reader (e.g. `| head`); every file is already written.
        # Point stdout at devnull so the interpreter's final flush does not fail again.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        # Reading an input file, e.g. the reference file named in the scenario.
        what = exc.filename if exc.filename is not None else "input"
        print(f"exoctl: error: cannot read {what}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("exoctl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
