"""Run every benchmark and print the tables of BENCHMARKS.md.

1. ``cargo bench -p exo-bench --bench step`` (criterion; its medians are read back from
   ``target/criterion/<group>/<name>/new/estimates.json``);
2. ``exoctl bench --json`` (per-step latency percentiles timed in Rust, the Python
   ``Controller.step`` latency, ``exoctl.simulate_batch`` runs per second).

Usage::

    python scripts/bench.py            # about 5 minutes
    python scripts/bench.py --quick    # shorter criterion runs, noisier
    python scripts/bench.py --no-cargo # reuse the criterion results already in target/

Every number of BENCHMARKS.md is printed by this script. The machine is shared and its
speed varies by tens of percent from minute to minute; the load average before and after
is printed so a reader can judge a run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CRITERION = REPO / "target" / "criterion"

EXACT = (10, 100, 1000, 3000, 10_000)
SOE = (100, 1000, 10_000, 100_000, 1_000_000, 10_000_000)


def _sh(*cmd: str) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


def machine() -> list[str]:
    model = "?"
    for line in _sh("lscpu").splitlines():
        if line.startswith("Model name:"):
            model = line.split(":", 1)[1].strip()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return [
        f"- date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC",
        f"- CPU: {model}, {os.cpu_count()} logical CPUs (`lscpu`: "
        f"{_sh('nproc')} online), {platform.machine()}",
        f"- {_sh('rustc', '--version')}; Python {platform.python_version()}",
        f"- load average at start: {load}",
    ]


def median_ns(group: str, name: str) -> float | None:
    path = CRITERION / group / name / "new" / "estimates.json"
    if not path.is_file():
        return None
    return float(json.loads(path.read_text())["median"]["point_estimate"])


def _fmt(ns: float | None) -> str:
    if ns is None:
        return "—"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e4:
        return f"{ns / 1e3:.2f} µs"
    return f"{ns:.1f} ns"


def criterion_tables() -> list[str]:
    out = ["### Criterion medians (`cargo bench -p exo-bench --bench step`)", ""]
    out += ["| benchmark | median | derived | goal |", "|---|---|---|---|"]
    rows: list[tuple[str, float | None, str, str]] = []
    for name in ("csmc", "ftsmc"):
        rows.append((f"controller/{name}", median_ns("controller", name), "", ""))
    for m in EXACT:
        rows.append(
            (
                f"controller/afoftsmc_exact_L{m}",
                median_ns("controller", f"afoftsmc_exact_L{m}"),
                "",
                "",
            )
        )
    for m in SOE:
        rows.append(
            (f"controller/afoftsmc_soe_L{m}", median_ns("controller", f"afoftsmc_soe_L{m}"), "", "")
        )
    for m in EXACT:
        t = median_ns("gl", f"exact_L{m}")
        per = "" if t is None else f"{t / (2 * (m + 1)):.3f} ns/term/joint"
        rows.append((f"gl/exact_L{m}", t, per, "≤ 0.25 ns/term/joint"))
    for m in SOE:
        rows.append((f"gl/soe_L{m}", median_ns("gl", f"soe_L{m}"), "", "≤ 100 ns/step"))
    for name in ("discrete_affine", "discrete_step", "continuous_step", "continuous_step_default"):
        rows.append((f"model/{name}", median_ns("model", name), "", ""))
    t = median_ns("scenario", "paper_3x3000")
    rows.append(("scenario/paper_3x3000", t, "" if t is None else f"{t / 9000:.0f} ns/step", ""))
    for name in ("afoftsmc", "csmc", "ftsmc"):
        t = median_ns("batch", f"paper_{name}_x64")
        rps = "" if t is None else f"{64 / (t * 1e-9):.0f} runs/s"
        rows.append((f"batch/paper_{name}_x64", t, rps, "≥ 1500 runs/s"))
    out += [f"| {n} | {_fmt(t)} | {d} | {g} |" for n, t, d, g in rows]
    return out


def python_tables() -> list[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "bench", "--json"],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    doc = json.loads(proc.stdout)
    s = doc["settings"]
    out = [
        "### `exoctl bench --json`",
        "",
        f"Per-step latency of `Controller::step` inside the paper's closed loop, timed in Rust "
        f"({s['repeats']} runs x 3000 steps, clock cost subtracted); per-call latency of "
        f"`exoctl.Controller.step` from Python ({s['calls']} calls); `exoctl.simulate_batch` "
        f"runs per second ({s['runs']} runs, best of {s['rounds']}, "
        f"{doc['machine']['batch_threads']} threads).",
        "",
        "| controller | Rust step median | p99 | max | Python step median | p99 | runs/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, st in doc["step"].items():
        py = doc["python_step"].get(name, {})
        out.append(
            f"| {name} | {_fmt(st['median'])} | {_fmt(st['p99'])} | {_fmt(st['max'])} | "
            f"{_fmt(py.get('median'))} | {_fmt(py.get('p99'))} | "
            f"{doc['runs_per_second'].get(name, 0):.0f} |"
        )
    out += ["", "Goals: Python `Controller.step` ≤ 1 µs; ≥ 1500 runs/s."]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 s warm-up, 2 s measurement")
    ap.add_argument("--no-cargo", action="store_true", help="reuse existing criterion results")
    args = ap.parse_args()
    lines = ["## Machine", "", *machine(), ""]
    if not args.no_cargo:
        cmd = ["cargo", "bench", "-p", "exo-bench", "--bench", "step"]
        if args.quick:
            cmd += ["--", "--warm-up-time", "1", "--measurement-time", "2"]
        subprocess.run(cmd, check=True, cwd=REPO, stdout=subprocess.DEVNULL)
    lines += criterion_tables()
    lines += [""]
    lines += python_tables()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    lines += ["", f"Load average at the end: {load}"]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
