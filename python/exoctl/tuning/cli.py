"""``exoctl tune FILE [--out DIR] [--trials N] [--seed S] [--store DIR] [--force] [--quiet]``.

Tunes the file's controllers, prints the report (training objective from the starting
to the tuned gains, the held-out table, the tuned gains) and writes the output set.
Exit status as ``exoctl``'s: 2 for an invalid tune file, 1 if the output directory
cannot be written, 130 on Ctrl-C (every finished chunk kept in the store).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparser", "command"]


def add_subparser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``exoctl tune`` to the command line's subcommands."""
    t = sub.add_parser(
        "tune",
        help="tune controller gains on training conditions, evaluate them held out",
        description="Optimise each controller's gains (optuna, seeded) for the tune file's "
        "objective on its training conditions; evaluate the best on its held-out "
        "conditions; write the table and a scenario file per controller.",
    )
    t.add_argument("file", type=Path, metavar="FILE")
    from exoctl.cli import _out_dir  # the --out rule of every exoctl command

    t.add_argument("--out", type=_out_dir, default=None, help="output directory")
    t.add_argument("--trials", type=int, default=None, help="override [tune] trials")
    t.add_argument("--seed", type=int, default=None, help="override [tune] seed")
    t.add_argument("--store", type=_out_dir, default=None, help="chunk store (default OUT.store)")
    t.add_argument("--force", action="store_true", help="replace an earlier tune's output")
    t.add_argument("--quiet", action="store_true", help="no progress bar")


def command(args: argparse.Namespace) -> int:
    """Run ``exoctl tune`` with parsed `args`; returns the exit status."""
    from exoctl.tuning.runner import format_table, tune
    from exoctl.tuning.spec import TuneSpec

    spec = TuneSpec.load(args.file, trials=args.trials, seed=args.seed)
    try:
        result = tune(spec, args.out, store=args.store, force=args.force, quiet=args.quiet)
    except OSError as exc:
        # The file was read above: what fails now is writing the store or the outputs.
        from exoctl.cli import EXIT_WRITE_ERROR, _FailureError

        where = exc.filename or "the output directory"
        raise _FailureError(
            f"cannot write {where}: {exc.strerror or exc}", EXIT_WRITE_ERROR
        ) from None
    print(format_table(result))
    print(
        f"\n{result.computed} runs computed, {result.reused} from finished chunks "
        f"({result.store}); wrote {result.out}"
    )
    return 0
