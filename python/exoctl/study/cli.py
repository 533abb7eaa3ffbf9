"""``exoctl study run FILE`` and ``exoctl study report DIR``.

``exoctl study run FILE [--out DIR] [--backend local|ray] [--address ADDR] [--quiet]
[--samples N]`` runs (or resumes) a study and writes its table; default DIR is beside the
file, named after the study. ``exoctl study report DIR [--metric NAME ...]`` prints and
saves the summary table and figures. Exit status as ``exoctl``'s: 2 for an invalid study
file or a study directory whose table cannot be read, 1 if the output directory cannot be
written (it holds another study's results or files a study does not write), 130 on
Ctrl-C (every finished chunk kept).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparser", "command"]


def add_subparser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``exoctl study`` to the command line's subcommands."""
    from exoctl.cli import _out_dir  # the --out rule of every exoctl command
    from exoctl.study.engine import METRICS
    from exoctl.study.report import DEFAULT_METRICS
    from exoctl.study.runner import BACKENDS

    s = sub.add_parser(
        "study",
        help="run a study file (sweep, Monte Carlo, Sobol) or report on one",
        description="Studies at scale: one row per run, resumable, local or on Ray.",
    )
    ss = s.add_subparsers(dest="study_command", required=True, metavar="ACTION")
    r = ss.add_parser("run", help="run or resume a study file", description="Run a study file.")
    r.add_argument("file", type=Path, metavar="FILE")
    r.add_argument(
        "--out",
        type=_out_dir,
        default=None,
        help="output directory: new, empty, or this study's (resumed)",
    )
    r.add_argument("--backend", choices=BACKENDS, default="local")
    r.add_argument("--address", default=None, help="Ray cluster to join (ray backend)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--samples", type=int, default=None, help="override [study] samples")
    p = ss.add_parser("report", help="summary table and figures of a finished study")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument(
        "--metric",
        action="append",
        choices=METRICS,
        help=f"metric to show (repeatable; default {' '.join(DEFAULT_METRICS)})",
    )


def command(args: argparse.Namespace) -> int:
    """Run ``exoctl study ...`` with parsed `args`; returns the exit status."""
    if args.study_command == "report":
        from exoctl.study.report import DEFAULT_METRICS, report

        written = report(args.dir, args.metric or DEFAULT_METRICS)
        print(f"\nwrote {len(written)} files to {args.dir}")
        return 0
    from exoctl.study.runner import run_study
    from exoctl.study.spec import Study

    study = Study.load(args.file, samples=args.samples)
    try:
        result = run_study(
            study, args.out, backend=args.backend, address=args.address, quiet=args.quiet
        )
    except OSError as exc:
        # The file was read above: what fails now is the output directory (another
        # study's, a foreign one, locked) or writing into it. As `exoctl run --out`.
        from exoctl.cli import EXIT_WRITE_ERROR, _FailureError

        where = exc.filename or "the output directory"
        raise _FailureError(
            f"cannot write {where}: {exc.strerror or exc}", EXIT_WRITE_ERROR
        ) from None
    outcome = result.table.column("outcome").to_pylist()
    failed = {o: outcome.count(o) for o in sorted(set(outcome)) if o != "ok"}
    fails = ", ".join(f"{k}: {v}" for k, v in failed.items()) or "none"
    print(
        f"study {study.name!r}: {len(result)} runs ({result.computed} computed, "
        f"{result.reused} from finished chunks); failed runs: {fails}"
    )
    print(f"wrote {result.out / 'results.parquet'} and results.csv")
    return 0
