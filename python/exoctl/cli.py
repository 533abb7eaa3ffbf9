"""Command-line interface: ``exoctl paper``, ``exoctl run SCENARIO.toml``, ``exoctl ref check``.

``exoctl paper [--out DIR] [--force] [--plant continuous|discrete|opensim-leg|opensim-human]``
runs the three controllers on :meth:`exoctl.Scenario.paper` (on that plant), prints
exoctl's Table 1 beside the published values and writes to DIR (default ``out/paper``):

- ``fig3_tracking.png``, ``fig4_torque.png``, ``fig5_error.png``, ``fig6_sliding.png``
- ``metrics.csv`` (one row per controller, columns of :data:`exoctl.metrics.COLUMNS`,
  then ``steps``, ``partial`` and ``stop_reason``), ``metrics.json`` (the same with units,
  run settings, how a stopped run stopped, and the published Table 1)
- ``timeseries_<controller>.csv`` (every per-step series of one run; columns
  :data:`exoctl.result.COLUMNS`, e.g. ``q_hip [rad]``)
- ``states_<controller>.sto`` and ``controls_<controller>.sto`` (the run as OpenSim
  storage files: coordinate values and speeds, actuator torques; :meth:`Result.to_sto`)
- ``scenario.toml`` (the scenario run, loadable with ``exoctl run``)
- ``fit_report.json`` (how well the periodic reference fits its samples; also printed)
- ``manifest.json`` (command, status ``complete``/``partial``/``interrupted``, files)

``exoctl run SCENARIO.toml [--out DIR] [--force]`` runs one scenario file and writes the
same kinds of files (default DIR ``out/<file stem>``).

The output directory is written as a set: into a temporary sibling directory, renamed
onto DIR at the end (:class:`exoctl._io.OutputSet`). DIR must be absent or empty, or,
with ``--force``, hold only files exoctl writes (it is then replaced whole). A second
command writing to the same DIR fails at once. A run that stops (divergence, joint
limit) keeps its samples up to the stop, and the set is marked partial; Ctrl-C or
SIGTERM keeps the runs that finished, marked interrupted, and leaves no temporary file.

``exoctl ref check FILE [--units deg] [--side l] [--columns T,H,K] [--window A B] [--open]
[--harmonics H] [--no-checks] [--out PNG]`` loads and fits a reference file, prints the
fit report and plots the samples beside the fit (default ``out/ref_<stem>.png``).

``exoctl bench [--json]`` measures per-step latency and runs per second on this computer
(:mod:`exoctl.bench`).

Exit status:

- 0 success;
- 1 an output cannot be written (also: DIR holds other files, another exoctl command
  is writing it, stdout fails);
- 2 invalid input (bad arguments, an unreadable or invalid scenario or reference file,
  a surely wrong reference, rejected parameters; message on stderr, no traceback);
- 3 a simulation diverged (partial results written);
- 4 a simulation stopped safely at a joint limit (partial results written); with
  several runs (``paper``), the status of the first run that stopped;
- 130 interrupted (Ctrl-C); 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import errno
import fnmatch
import io
import json
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any, TextIO, TypeVar

import numpy as np

from exoctl import __version__, _progress, _validate, metrics, paper
from exoctl import bench as _bench
from exoctl import parameters as _parameters
from exoctl._core import ConfigError, DivergenceError, JointLimitError
from exoctl._io import OutputSet, atomic_write, atomic_writer
from exoctl.reference import SIDES, UNITS, FitReport, check_plausible, fit_cycle_report
from exoctl.result import COLUMNS, STO_KINDS, write_table
from exoctl.scenario import CONTROLLERS, PLANTS, PRESETS, ReferenceSpec, Scenario
from exoctl.simulation import SERIES, Result, simulate
from exoctl.study import cli as _study
from exoctl.tuning import cli as _tune

__all__ = ["main", "write_outputs", "write_timeseries"]

EXIT_OK = 0
EXIT_WRITE_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_JOINT_LIMIT = 4
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

_EPILOG = (
    "exit status: 0 ok, 1 cannot write output, 2 invalid input, 3 simulation diverged "
    "(partial results written), 4 stopped at a joint limit (partial results written), "
    "130 interrupted (Ctrl-C), 143 terminated (SIGTERM)"
)

#: The files exoctl writes into an output directory; ``--force`` replaces a directory
#: only if it holds nothing else.
OUTPUT_FILES = (
    "fig[0-9]*_*.png",
    "metrics.csv",
    "metrics.json",
    "timeseries_*.csv",
    "states_*.sto",
    "controls_*.sto",
    "scenario.toml",
    "fit_report.json",
    "manifest.json",
)

_T = TypeVar("_T")


class _FailureError(Exception):
    """A handled failure: message for stderr and exit status."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


class _TerminatedError(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so the same cleanup runs."""


def _out_dir(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("the output directory must not be empty")
    return Path(text)


def _png_file(text: str) -> Path:
    # `ref check` writes one PNG: another suffix (r.pdf) got PNG bytes under its name.
    if not text.strip():
        raise argparse.ArgumentTypeError("the PNG file name must not be empty")
    path = Path(text)
    if path.suffix.lower() != ".png" or not path.stem:
        raise argparse.ArgumentTypeError(
            f"the plot is a PNG file: name it NAME.png, got {_validate.shown(text)}"
        )
    return path


def _columns(text: str) -> tuple[str, ...]:
    names = tuple(c.strip() for c in text.split(","))
    if len(names) != 3 or not all(names):
        raise argparse.ArgumentTypeError("expected 3 comma-separated names: TIME,HIP,KNEE")
    return names


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="exoctl",
        description="Gait-tracking sliding-mode control of a 2-DOF lower-limb exoskeleton.",
        epilog=_EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"exoctl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "paper",
        help="reproduce the paper's Section 4 (three controllers, Table 1, Figs. 3-6)",
        description="Run CSMC, FTSMC and AFOFTSMC on the paper's scenario and compare "
        "with the published Table 1.",
        epilog=_EPILOG,
    )
    p.add_argument("--out", type=_out_dir, default=Path("out/paper"), help="output directory")
    p.add_argument("--plant", choices=PLANTS, default="continuous", help="plant model")
    p.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="paper",
        help="paper: the published setup; realistic: encoders, delay, motors, limits and "
        "friction of docs/realism.md (Table 1 is still printed beside the published one)",
    )

    r = sub.add_parser(
        "run", help="run one scenario file", description="Run a scenario file.", epilog=_EPILOG
    )
    r.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    r.add_argument("--out", type=_out_dir, default=None, help="output directory (default out/STEM)")
    for command in (p, r):
        command.add_argument(
            "--force",
            action="store_true",
            help="replace an output directory that holds an earlier run's files",
        )
        command.add_argument(
            "--quiet", action="store_true", help="no progress bar (shown only on a terminal)"
        )

    ref = sub.add_parser("ref", help="reference trajectory tools", epilog=_EPILOG)
    ref_sub = ref.add_subparsers(dest="ref_command", required=True, metavar="COMMAND")
    c = ref_sub.add_parser(
        "check",
        help="fit a reference file, print the fit report and plot data beside fit",
        description="Load and fit a reference file as a scenario would; print the fit "
        "report; plot the samples beside the periodic fit. Exit status 2 if the reference "
        "looks wrong (the plot is still written).",
        epilog=_EPILOG,
    )
    c.add_argument("file", type=Path, metavar="FILE", help=".csv, .mot or .sto file")
    c.add_argument("--units", choices=UNITS, default=None, help="angle units (default: the file's)")
    c.add_argument("--side", choices=SIDES, default=None, help="leg of a .mot/.sto (default r)")
    c.add_argument("--columns", type=_columns, default=None, metavar="TIME,HIP,KNEE")
    c.add_argument("--window", type=float, nargs=2, default=None, metavar=("START", "STOP"))
    c.add_argument("--harmonics", type=int, default=ReferenceSpec().harmonics)
    c.add_argument(
        "--open",
        action="store_true",
        help="the last sample is not the next stride's first (closed = false)",
    )
    c.add_argument("--no-checks", action="store_true", help="accept a reference that looks wrong")
    c.add_argument(
        "--out", type=_png_file, default=None, help="PNG file (default out/ref_STEM.png)"
    )

    _bench.add_subparser(sub)
    _parameters.add_subparser(sub)
    _study.add_subparser(sub)
    _tune.add_subparser(sub)
    return parser


# --------------------------------------------------------------------------- runs


@dataclass(frozen=True)
class _Stop:
    """How a run that did not complete stopped."""

    reason: str  # "diverged" or "joint_limit"
    message: str
    status: int
    step: int
    t: float
    joint: str | None = None
    q: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "reason": self.reason,
            "message": self.message,
            "step": self.step,
            "t": self.t,
            "joint": self.joint,
            "q": self.q,
        }


#: A run's bar shows only once it has taken this long (s): a built-in run of a few
#: milliseconds draws nothing, an OpenSim run of half a minute shows its steps and ETA.
BAR_DELAY = 0.5


def _run_one(
    scenario: Scenario, label: str = "", quiet: bool = True
) -> tuple[Result, _Stop | None]:
    """Run `scenario`; a run that stops returns its samples up to the stop.

    Unless `quiet`, a progress bar on stderr (a terminal only) shows its steps.
    """
    bar = _progress.bar(scenario.n_steps, unit="step", quiet=quiet, desc=label, delay=BAR_DELAY)
    try:
        progress = None if bar is None else _progress.to_bar(bar)
        return simulate(scenario, progress=progress), None
    except JointLimitError as exc:
        joint = ("hip", "knee")[exc.joint] if exc.joint in (0, 1) else str(exc.joint)
        stop = _Stop(
            "joint_limit", str(exc), EXIT_JOINT_LIMIT, exc.step, exc.t, joint, float(exc.q)
        )
        return Result.from_arrays(scenario, exc.partial), stop
    except DivergenceError as exc:
        stop = _Stop("diverged", str(exc), EXIT_DIVERGED, exc.step, exc.t)
        return Result.from_arrays(scenario, exc.partial), stop
    finally:
        if bar is not None:
            bar.close()


def _row(label: str, result: Result) -> metrics.Row | None:
    # Indicators need 2 samples (chattering is a difference); a run that stops at its
    # first step has 1.
    return metrics.summarize(result, label) if result.n_steps >= 2 else None


# --------------------------------------------------------------------------- files


def _write_timeseries_csv(result: Result, path: Path) -> None:
    series = [getattr(result, name)[j] for name in SERIES for j in (0, 1)]
    # Streamed in blocks of rows (a run of MAX_STEPS steps is a 3 GB file).
    with atomic_writer(path) as f:
        write_table(f, result.t, series, delimiter=",", header=COLUMNS)


_STATUS_COLUMNS = ("steps", "partial", "stop_reason")


def _metrics_csv(results: Mapping[str, Result], stops: Mapping[str, _Stop]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*metrics.COLUMNS, *_STATUS_COLUMNS])
    for label, result in results.items():
        row = _row(label, result)
        values = [repr(x) for x in row.values()] if row else [""] * (len(metrics.COLUMNS) - 1)
        stop = stops.get(label)
        status = [result.n_steps, "true" if stop else "false", stop.reason if stop else ""]
        writer.writerow([label, *values, *status])
    return buf.getvalue()


def _metrics_json(
    results: Mapping[str, Result], stops: Mapping[str, _Stop], scenario: Scenario
) -> str:
    entries = {}
    for label, result in results.items():
        row = _row(label, result)
        values = row.as_dict() if row else dict.fromkeys(metrics.COLUMNS)
        entry = {k: v for k, v in values.items() if k != "controller"}
        stop = stops.get(label)
        entry |= {
            "steps": result.n_steps,
            "partial": stop is not None,
            "stop": stop.as_dict() if stop else None,
        }
        entries[label] = entry
    doc = {
        "exoctl_version": __version__,
        "plant": scenario.plant,
        "dt": scenario.dt,
        "n_steps": scenario.n_steps,
        "partial": bool(stops),
        "units": metrics.UNITS,
        "results": entries,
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


def _json(doc: Mapping[str, Any]) -> str:
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def write_timeseries(result: Result, label: str, out_dir: Path) -> list[Path]:
    """Write one run's ``timeseries_<label>.csv``, ``states_<label>.sto`` and
    ``controls_<label>.sto`` to `out_dir` (created if missing).

    Atomic: each file is complete or absent.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"timeseries_{label}.csv"
    _write_timeseries_csv(result, path)
    return [path, *(result.to_sto(out_dir / f"{kind}_{label}.sto", kind) for kind in STO_KINDS)]


def _padded(result: Result, n: int) -> Result:
    """`result` on an `n`-sample grid, NaN after its last sample (nothing is drawn there)."""
    if result.n_steps == n:
        return result
    t = np.arange(n, dtype=np.float64) * result.scenario.dt
    pad = [(0, 0), (0, n - result.n_steps)]
    series = [np.pad(getattr(result, s), pad, constant_values=np.nan) for s in SERIES]
    return Result(result.scenario, t, *series)


def write_outputs(
    results: Mapping[str, Result],
    out_dir: Path,
    scenario_toml: str,
    *,
    stops: Mapping[str, Any] | None = None,
    report: FitReport | None = None,
) -> list[Path]:
    """Write figures, metrics, the scenario and the fit report to `out_dir` (time series:
    see :func:`write_timeseries`).

    Parameters
    ----------
    results : mapping of str to Result
        Runs keyed by controller name, in display order. A run that stopped early has
        fewer samples; the figures show it up to its stop.
    out_dir : Path
        Output directory; created if missing.
    scenario_toml : str
        Content of ``scenario.toml``.
    stops : mapping, optional
        How each run that stopped early stopped (marks its metrics partial).
    report : FitReport, optional
        Written as ``fit_report.json``.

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

    stops = stops or {}
    out_dir.mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values()))
    files: dict[str, str] = {
        "metrics.csv": _metrics_csv(results, stops),
        "metrics.json": _metrics_json(results, stops, first.scenario),
        "scenario.toml": scenario_toml,
    }
    if report is not None:
        files["fit_report.json"] = _json(report.to_dict())
    written = []
    for name, text in files.items():
        atomic_write(out_dir / name, text)
        written.append(out_dir / name)
    n = max(r.n_steps for r in results.values())
    written += plots.save_all({k: _padded(r, n) for k, r in results.items()}, out_dir)
    return written


def _is_output(name: str) -> bool:
    return any(fnmatch.fnmatchcase(name, pattern) for pattern in OUTPUT_FILES)


def _write(write: Callable[[], _T]) -> _T:
    try:
        return write()
    except OSError as exc:
        where = _file_name(exc.filename) if exc.filename else "the output directory"
        raise _FailureError(
            f"cannot write {where}: {exc.strerror or exc}", EXIT_WRITE_ERROR
        ) from None


def _file_name(name: object) -> str:
    """A file name for a message, cut like any quoted value when it is long (a 300-character
    --out was quoted whole, with its lock file's name)."""
    text = os.fsdecode(name) if isinstance(name, (str, bytes, os.PathLike)) else str(name)
    return text if len(text) <= _validate.QUOTE_LIMIT else _validate.shown(text)


@contextlib.contextmanager
def _output_set(out: Path, force: bool) -> Iterator[OutputSet]:
    outputs = _write(partial(OutputSet, out, force=force, ours=_is_output))
    try:
        # Inside the try: a signal just after entering still removes the staging.
        _write(outputs.__enter__)
        yield outputs
    finally:
        outputs.__exit__(None, None, None)


def _write_manifest(command: str, status: str, directory: Path) -> None:
    files = [p.name for p in directory.iterdir() if not p.name.startswith(".")]
    doc = {
        "exoctl_version": __version__,
        "command": command,
        "status": status,
        "files": sorted({*files, "manifest.json"}),
    }
    atomic_write(directory / "manifest.json", _json(doc))


@dataclass
class _Outcome:
    results: dict[str, Result]
    stops: dict[str, _Stop]
    report: FitReport
    files: int


def _produce(
    command: str,
    runs: Mapping[str, Scenario],
    scenario_toml: str,
    out: Path,
    force: bool,
    quiet: bool = True,
) -> _Outcome:
    """Run `runs` and write their output set to `out`; see the module docstring."""
    # Load and check the reference before anything is written: a surely wrong one is
    # refused here (exit 2) with nothing to clean up.
    report = next(iter(runs.values())).reference.fit()[1]
    results: dict[str, Result] = {}
    stops: dict[str, _Stop] = {}
    with _output_set(out, force) as outputs:
        staged = outputs.path
        try:
            for name, scenario in runs.items():
                results[name], stop = _run_one(scenario, name, quiet)
                if stop is not None:
                    stops[name] = stop
                    _error(f"{name}: {stop.message}")
                _write(partial(write_timeseries, results[name], name, staged))
            _write(
                lambda: write_outputs(results, staged, scenario_toml, stops=stops, report=report)
            )
        except KeyboardInterrupt:
            # Keep what is complete (the finished runs' time series, perhaps some
            # figures), as a set marked interrupted.
            _write(partial(atomic_write, staged / "scenario.toml", scenario_toml))
            _write(partial(atomic_write, staged / "fit_report.json", _json(report.to_dict())))
            _write(partial(_write_manifest, command, "interrupted", staged))
            _write(outputs.commit)
            raise
        status = "partial" if stops else "complete"
        _write(partial(_write_manifest, command, status, staged))
        files = len(list(staged.iterdir()))
        _write(outputs.commit)
    return _Outcome(results, stops, report, files)


# --------------------------------------------------------------------------- printing


def _error(message: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        print(f"exoctl: error: {message}", file=sys.stderr, flush=True)


class _Stdout:
    """Every subcommand's stdout: a stand-in for ``sys.stdout`` while :func:`main` runs.

    It is the one place that decides what a failed stdout write means, whether the
    command prints with :meth:`say` or with ``print()`` (``params``, ``study``,
    ``tune``, ``bench``): a reader that went away (EPIPE, ``| head``) or a closed stdout
    (EBADF, a closed file object) wants no output; any other error (a full disk, ENOSPC)
    is a failure to write output, recorded in :attr:`failure` and reported by
    :func:`main` after the command finished. Either way printing stops and the command
    goes on: its files are written and its own exit status is kept.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.gone = False
        #: "cannot write to stdout: ..." once a write failed other than EPIPE/EBADF.
        self.failure: str | None = None

    @staticmethod
    def say(text: str = "") -> None:
        """Print a line to stdout (through the current :class:`_Stdout`)."""
        if sys.stdout is not None:
            print(text, flush=True)

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self.stream.write(text)
            except (OSError, ValueError) as exc:
                self._failed(exc)
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self.stream.flush()
            except (OSError, ValueError) as exc:
                self._failed(exc)

    def __getattr__(self, name: str) -> Any:
        # encoding, isatty, fileno, ...: those of the real stream.
        return getattr(self.stream, name)

    def _failed(self, exc: BaseException) -> None:
        self.gone = True
        # Point stdout at devnull so that the interpreter's final flush of the text the
        # stream still buffers does not fail again.
        with contextlib.suppress(OSError, ValueError, AttributeError, io.UnsupportedOperation):
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.stream.fileno())
        if isinstance(exc, OSError) and exc.errno not in (errno.EPIPE, errno.EBADF):
            self.failure = f"cannot write to stdout: {exc.strerror or exc}"


def _summary_lines(outcome: _Outcome, n_steps: int) -> list[str]:
    lines = [f"\n{outcome.report.summary()}"]
    for name, stop in outcome.stops.items():
        kept = outcome.results[name].n_steps
        lines.append(
            f"{name}: partial run, stopped at step {stop.step} (t = {stop.t:g} s, "
            f"{stop.reason}); its metrics cover {kept} of {n_steps} samples"
        )
    return lines


def _status(outcome: _Outcome) -> int:
    return next((s.status for s in outcome.stops.values()), EXIT_OK)


def _cmd_paper(args: argparse.Namespace) -> int:
    base = PRESETS[args.preset](plant=args.plant)
    flags = f"--plant {base.plant}" + ("" if args.preset == "paper" else f" --preset {args.preset}")
    toml = (
        f"# `exoctl paper {flags}` ran this scenario with controller = "
        + ", ".join(f'"{c}"' for c in CONTROLLERS)
        + "\n"
        + base.to_toml()
    )
    runs = {name: base.replace(controller=name) for name in CONTROLLERS}
    outcome = _produce("paper", runs, toml, args.out, args.force, args.quiet)
    rows = [r for k, res in outcome.results.items() if (r := _row(k, res)) is not None]
    note = f"plant={base.plant}, N={base.n_steps}"
    if args.preset != "paper":
        note += f", preset={args.preset}"
    _Stdout.say(paper.format_comparison(rows, note=note))
    _Stdout.say()
    _Stdout.say(metrics.format_table(rows))
    for line in _summary_lines(outcome, base.n_steps):
        _Stdout.say(line)
    _Stdout.say(f"\nwrote {outcome.files} files to {args.out}")
    return _status(outcome)


def _cmd_run(args: argparse.Namespace) -> int:
    scenario = Scenario.load(args.scenario)  # OSError: reported by main() as exit 2
    out = args.out if args.out is not None else Path("out") / args.scenario.stem
    runs = {scenario.controller: scenario}
    outcome = _produce("run", runs, scenario.to_toml(), out, args.force, args.quiet)
    rows = [r for k, res in outcome.results.items() if (r := _row(k, res)) is not None]
    _Stdout.say(metrics.format_table(rows))
    for line in _summary_lines(outcome, scenario.n_steps):
        _Stdout.say(line)
    _Stdout.say(f"\nwrote {outcome.files} files to {out}")
    return _status(outcome)


def _cmd_ref(args: argparse.Namespace) -> int:
    from exoctl import plots

    spec = ReferenceSpec(
        path=str(args.file),
        harmonics=args.harmonics,
        window=args.window,
        closed=not args.open,
        units=args.units,
        columns=args.columns,
        side=args.side,
        checks=not args.no_checks,
    )
    samples = spec.samples()
    # Fitted without the checks so that a suspicious file is still plotted; checked below.
    series, report = fit_cycle_report(samples, spec.harmonics, closed=spec.closed, checks=False)
    out = args.out if args.out is not None else Path("out") / f"ref_{args.file.stem}.png"
    figure = plots.reference_figure(samples, series, report)

    def save() -> Path:
        out.parent.mkdir(parents=True, exist_ok=True)
        return plots.save_png(figure, out)

    _write(save)
    _Stdout.say(report.summary())
    _Stdout.say(f"wrote {out}")
    if spec.checks:
        check_plausible(samples, closed=spec.closed)
    return EXIT_OK


# --------------------------------------------------------------------------- main


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise _TerminatedError


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _reserve_std_fds() -> None:
    # If the command was started with stdout (or stdin/stderr) closed, the next file it
    # opens would get that descriptor, and a later print would write into that file.
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            os.open(os.devnull, os.O_RDWR)  # takes the lowest free descriptor: `fd`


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
    _reserve_std_fds()
    args = _parser().parse_args(argv)
    commands = {
        "paper": _cmd_paper,
        "run": _cmd_run,
        "ref": _cmd_ref,
        "bench": _bench.command,
        "params": _parameters.command,
        "study": _study.command,
        "tune": _tune.command,
    }
    command = commands[args.command]
    real = sys.stdout
    stdout = _Stdout(real) if real is not None else None
    sys.stdout = stdout
    try:
        status = _dispatch(command, args)
        if stdout is not None:
            stdout.flush()  # what print() left buffered, inside the guard
    finally:
        sys.stdout = real
    if stdout is not None and stdout.failure is not None:
        _error(stdout.failure)
        # The command's own outcome wins (a safe stop at a joint limit is 4 even if its
        # summary could not be printed; its files are written).
        return status if status != EXIT_OK else EXIT_WRITE_ERROR
    return status


def _dispatch(command: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run `command`, turning its exceptions into an exit status (module docstring)."""
    try:
        with _sigterm_as_interrupt():
            return command(args)
    except _FailureError as exc:
        _error(str(exc))
        return exc.status
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        # Reading an input file (the scenario, or the reference file it names); output
        # and stdout errors are _FailureError above.
        what = _file_name(exc.filename) if exc.filename is not None else "input"
        _error(f"cannot read {what}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, _TerminatedError)
        with contextlib.suppress(OSError, ValueError):
            print(f"exoctl: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
