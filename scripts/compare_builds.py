"""Compare two installed builds of exoctl side by side, in one session, interleaved.

Each build is a Python interpreter with exoctl installed (for example a virtual
environment of the previous commit and one of this commit, both built in release mode
with ``pip install .``). For each round, in alternation, it runs ``exoctl bench --json``
and a timing of a 3 s ``opensim-leg`` co-simulation (when opensim is installed) in each
interpreter, then prints the medians over rounds and the after/before ratios::

    python scripts/compare_builds.py --before /tmp/before/bin/python \\
        --after .venv/bin/python [--rounds 3]

Interleaving spreads the shared machine's drift over both builds; the load average before
and after is printed so a reader can judge the run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

OPENSIM_LEG = """
import time, exoctl
sc = exoctl.Scenario.paper(plant="opensim-leg")
exoctl.simulate(sc.replace(duration=0.05))  # imports, model building, first-use costs
walls = []
for _ in range(3):
    t0 = time.perf_counter()
    exoctl.simulate(sc)
    walls.append(time.perf_counter() - t0)
print(min(walls))
"""


def _bench(python: str) -> dict[str, float]:
    out = subprocess.run(
        [python, "-m", "exoctl.cli", "bench", "--json", "--runs", "256", "--rounds", "3"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    doc = json.loads(out)
    values: dict[str, float] = {}
    for name, rate in doc["runs_per_second"].items():
        values[f"batch runs/s {name}"] = float(rate)
    for name, lat in doc["python_step"].items():
        values[f"Controller.step median ns {name}"] = float(lat["median"])
    for name, lat in doc["step"].items():
        values[f"Rust step median ns {name}"] = float(lat["median"])
    return values


def _opensim_leg(python: str) -> float | None:
    proc = subprocess.run([python, "-c", OPENSIM_LEG], capture_output=True, text=True)
    if proc.returncode != 0:
        return None
    return float(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Print the comparison table; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", required=True, help="python of the earlier build")
    parser.add_argument("--after", default=sys.executable, help="python of the later build")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    samples: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    for _ in range(args.rounds):
        for label, python in (("before", args.before), ("after", args.after)):
            for key, value in _bench(python).items():
                samples[label].setdefault(key, []).append(value)
            wall = _opensim_leg(python)
            if wall is not None:
                samples[label].setdefault("opensim-leg 3 s run, s", []).append(wall)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"\nmedian of {args.rounds} interleaved rounds")
    print("| measure | before | after | after / before |")
    print("|---|---|---|---|")
    for key in samples["before"]:
        if key not in samples["after"]:
            continue
        b = statistics.median(samples["before"][key])
        a = statistics.median(samples["after"][key])
        print(f"| {key} | {b:.4g} | {a:.4g} | {a / b:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
