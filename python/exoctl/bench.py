"""``exoctl bench``: how fast exoctl runs on this computer.

It measures, on the paper's scenario (:meth:`exoctl.Scenario.paper`: 3000 steps, the
continuous plant, the paper's disturbance):

- the per-step latency of each controller's ``step`` inside the closed loop, timed in
  Rust around every step (median, 99th percentile and maximum; the clock's own cost, the
  median of an empty timing, is subtracted), i.e. what a firmware loop pays per period;
- the per-call latency of :class:`exoctl.Controller` ``.step`` called from Python (same
  statistics, Python's clock), i.e. what an external Python loop pays;
- the runs per second of :func:`exoctl.simulate_batch` (one controller per run, the best
  of a few rounds), i.e. the throughput of a robustness study on every core.

``exoctl bench --json`` prints the same numbers as JSON (``scripts/bench.py`` reads it).
The numbers depend on the machine and on its load; rerun on the target computer.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from exoctl import __version__, _core
from exoctl import _validate as v
from exoctl.scenario import CONTROLLERS, Scenario
from exoctl.simulation import job_for, reference_trajectory, simulate_batch

__all__ = [
    "PAPER_STEPS",
    "SIZES",
    "Latency",
    "Report",
    "add_subparser",
    "check_sizes",
    "command",
    "format_report",
    "measure",
]


@dataclass(frozen=True)
class Latency:
    """Summary of per-step latencies in ns."""

    median: float
    p99: float
    max: float
    count: int

    @classmethod
    def of(cls, laps_ns: np.ndarray) -> Latency:
        """Median, 99th percentile and maximum of `laps_ns`."""
        return cls(
            median=float(np.median(laps_ns)),
            p99=float(np.percentile(laps_ns, 99)),
            max=float(np.max(laps_ns)),
            count=int(laps_ns.size),
        )


@dataclass(frozen=True)
class Report:
    """Everything ``exoctl bench`` measured, with the machine it ran on."""

    machine: dict[str, str | int]
    step: dict[str, Latency] = field(default_factory=dict)
    python_step: dict[str, Latency] = field(default_factory=dict)
    runs_per_second: dict[str, float] = field(default_factory=dict)
    settings: dict[str, int] = field(default_factory=dict)


def machine() -> dict[str, str | int]:
    """CPU model, logical CPUs, batch threads, Python and exoctl versions."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": model,
        "logical_cpus": os.cpu_count() or 1,
        "batch_threads": _core.batch_threads(),
        "python": platform.python_version(),
        "exoctl": __version__,
    }


def _python_step_laps(scenario: Scenario, calls: int) -> np.ndarray:
    """Per-call wall time of ``exoctl.Controller.step`` from Python, ns."""
    ctrl = _core.Controller(
        scenario.controller,
        dict(scenario.core_params()),
        leg=scenario.leg.build(),
        dt=scenario.dt,
    )
    q_ref, qd_ref = reference_trajectory(scenario)
    refs = [tuple(x) for x in np.vstack([q_ref, qd_ref]).T.tolist()]
    n = len(refs) - 1
    clock = time.perf_counter_ns
    empty = np.empty(10_000)
    for i in range(empty.size):
        t0 = clock()
        empty[i] = clock() - t0
    overhead = float(np.median(empty))
    laps = np.empty(calls)
    step = ctrl.step
    for i in range(calls):
        k = i % n
        x, r, r_next = refs[k], refs[k], refs[k + 1]
        t0 = clock()
        step(x, r, r_next)
        laps[i] = clock() - t0
    return np.maximum(laps - overhead, 0.0)


#: Bounds of :func:`measure`'s counts, ``name: (smallest, largest)``, checked before
#: anything runs (10**14 rounds ran for ever, 10**14 calls or runs were a MemoryError):
#: ``repeats`` runs of 3000 steps keep one lap per step (1000: 3 million laps, 24 MB);
#: ``calls`` laps of a Python call (10**6: 8 MB, a few seconds per controller); ``runs``
#: results of a round held at once, at most the core's ``MAX_BATCH_STEPS`` steps of the
#: 3000-step scenario (33,333 runs); ``rounds`` of those (100). ``repeats`` and ``rounds``
#: start at 1 (0 ran one anyway); ``calls = 0`` and ``runs = 0`` skip their parts.
#: Steps of the measured scenario, :meth:`exoctl.Scenario.paper` (3 s at 1 ms).
PAPER_STEPS = 3000
SIZES: dict[str, tuple[int, int]] = {
    "repeats": (1, 1000),
    "calls": (0, 1_000_000),
    "runs": (0, _core.MAX_BATCH_STEPS // PAPER_STEPS),
    "rounds": (1, 100),
}


def check_sizes(flag: str = "{}", **counts: Any) -> dict[str, int]:
    """Check :func:`measure`'s counts against :data:`SIZES`.

    Parameters
    ----------
    flag : str
        How a count is named in the message (``"--{}"`` for the command line).
    **counts : int
        ``repeats``, ``calls``, ``runs``, ``rounds``.

    Returns
    -------
    dict of str to int

    Raises
    ------
    ConfigError
        For a count that is not an integer in its range.
    """
    checked = {}
    for name, value in counts.items():
        low, high = SIZES[name]
        checked[name] = v.integer(flag.format(name), value, minimum=low, maximum=high)
    return checked


def measure(
    controllers: Sequence[str] = CONTROLLERS,
    *,
    repeats: int = 10,
    calls: int = 30_000,
    runs: int = 256,
    rounds: int = 3,
) -> Report:
    """Run the measurements ``exoctl bench`` prints.

    Parameters
    ----------
    controllers : sequence of str
        Controller names, each with its default parameters.
    repeats : int
        Closed-loop runs of 3000 steps timed per controller (Rust-side step latency).
    calls : int
        ``Controller.step`` calls timed per controller from Python.
    runs : int
        Runs per ``simulate_batch`` round; the best of `rounds` rounds is reported.
    rounds : int
        Rounds of `runs` runs per controller.

    Returns
    -------
    Report

    Raises
    ------
    ConfigError
        For a count outside its range in :data:`SIZES`.
    """
    sizes = check_sizes(repeats=repeats, calls=calls, runs=runs, rounds=rounds)
    repeats, calls, runs, rounds = (sizes[k] for k in ("repeats", "calls", "runs", "rounds"))
    report = Report(
        machine=machine(),
        settings={"repeats": repeats, "calls": calls, "runs": runs, "rounds": rounds},
    )
    base = Scenario.paper()
    for name in controllers:
        sc = base.replace(controller=name)
        report.step[name] = Latency.of(_core.step_latencies(job_for(sc), repeats))
        if calls > 0:
            report.python_step[name] = Latency.of(_python_step_laps(sc, calls))
        if runs > 0:
            batch = [sc] * runs
            simulate_batch(batch[: min(runs, 8)])  # warm up: page faults, thread pool
            best = 0.0
            for _ in range(rounds):
                t0 = time.perf_counter()
                simulate_batch(batch)
                best = max(best, runs / (time.perf_counter() - t0))
            report.runs_per_second[name] = best
    return report


def _ns(x: float) -> str:
    return f"{x / 1000:.2f} µs" if x >= 10_000 else f"{x:.0f} ns"


def format_report(report: Report) -> str:
    """The text ``exoctl bench`` prints."""
    m, s = report.machine, report.settings
    lines = [
        f"exoctl {m['exoctl']} on {m['cpu']}, {m['logical_cpus']} logical CPUs, "
        f"{m['batch_threads']} batch threads, Python {m['python']}",
        "paper scenario: 3000 steps of 1 ms, continuous plant, disturbance 5 sin k",
        "",
        f"per-step latency of Controller::step in the closed loop, timed in Rust "
        f"({s['repeats']} runs x 3000 steps):",
        f"{'controller':<12}{'median':>10}{'p99':>10}{'max':>10}",
    ]
    lines += [
        f"{name:<12}{_ns(v.median):>10}{_ns(v.p99):>10}{_ns(v.max):>10}"
        for name, v in report.step.items()
    ]
    if report.python_step:
        lines += [
            "",
            f"per-call latency of exoctl.Controller.step from Python ({s['calls']} calls):",
            f"{'controller':<12}{'median':>10}{'p99':>10}{'max':>10}",
        ]
        lines += [
            f"{name:<12}{_ns(v.median):>10}{_ns(v.p99):>10}{_ns(v.max):>10}"
            for name, v in report.python_step.items()
        ]
    if report.runs_per_second:
        lines += [
            "",
            f"runs per second, exoctl.simulate_batch ({s['runs']} runs of one controller, "
            f"best of {s['rounds']}):",
        ]
        lines += [f"{name:<12}{v:>10.0f}" for name, v in report.runs_per_second.items()]
    return "\n".join(lines)


def add_subparser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``exoctl bench`` to the command line's subcommands."""
    b = sub.add_parser(
        "bench",
        help="measure per-step latency and runs per second on this computer",
        description="Per-step latency (median, p99, max) of each controller and runs per "
        "second of exoctl.simulate_batch on the paper's scenario, on this computer.",
    )
    b.add_argument("--repeats", type=int, default=10, help="timed closed-loop runs per controller")
    b.add_argument("--calls", type=int, default=30_000, help="timed Python step calls")
    b.add_argument("--runs", type=int, default=256, help="runs per simulate_batch round")
    b.add_argument("--rounds", type=int, default=3, help="simulate_batch rounds (best is kept)")
    b.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLERS,
        help="controller to measure (repeatable; default all)",
    )
    b.add_argument("--json", action="store_true", help="print the numbers as JSON")


def command(args: argparse.Namespace) -> int:
    """Run ``exoctl bench`` with parsed `args`; returns the exit status."""
    # Checked here too, to name the options; a ConfigError is the CLI's bad-input exit.
    sizes = check_sizes(
        "--{}", repeats=args.repeats, calls=args.calls, runs=args.runs, rounds=args.rounds
    )
    report = measure(args.controller or CONTROLLERS, **sizes)
    if args.json:
        print(json.dumps(asdict(report), indent=2))
    else:
        print(format_report(report))
    return 0
