"""Benchmark the OpenSim co-simulation: wall time, and each step split into its parts.

The loop is exoctl's Rust runner (``exoctl._core.simulate(job, plant=...)``); per step it
computes the torque (Rust controller, limits, checks, recording) and calls the plant's
``step`` (:meth:`exoctl.plants.opensim.OpenSimPlant.step`: two ``setOverrideActuation``
calls, ``Manager.integrate((k + 1) T)`` and four reads of ``q`` and ``q̇``). The split
times that call from Python with a proxy plant (the timer's own cost is measured and
subtracted): exoctl's share is everything else of a step — the runner, the controller and
the crossing of the Python boundary.

Goals (benchmarks, not tests): exoctl's share under 5 % of a step; a 3 s ``opensim-leg``
co-simulation (``exoctl.simulate``, set-up included) under 0.5 s wall time.

Run from the repository root::

    python scripts/bench_opensim.py [--plant opensim-leg|opensim-human|both]
        [--controller afoftsmc] [--leg-duration 3.0] [--human-duration 1.0] [--repeat 5]

Wall times are the minimum (and median) over ``--repeat`` runs: the machine is shared, and
the minimum is the least disturbed run.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from typing import Any

import exoctl
from exoctl import _core
from exoctl.plants import opensim as opensim_plant


class _Timed:
    """A plant proxy that adds up the time spent in the plant's ``step``."""

    def __init__(self, plant: opensim_plant.OpenSimPlant) -> None:
        self.plant, self.ns = plant, 0

    def reset(self, x0: Any) -> None:
        self.plant.reset(x0)

    def step(self, tau: Any) -> Any:
        t0 = time.perf_counter_ns()
        x = self.plant.step(tau)
        self.ns += time.perf_counter_ns() - t0
        return x


def _timer_cost() -> float:
    clock = time.perf_counter_ns
    n = 200_000
    t0 = clock()
    for _ in range(n):
        clock()
    return (clock() - t0) / n


def _plant(sc: exoctl.Scenario) -> opensim_plant.OpenSimPlant:
    plant = opensim_plant.plant_for(sc)
    plant.nominal = None  # the start-up check is timed with the wall time, not the loop
    return plant


def bench(plant_name: str, controller: str, duration: float, repeat: int) -> None:
    """Print the wall times and the per-step split for one plant."""
    sc = exoctl.Scenario.paper(plant=plant_name).replace(controller=controller, duration=duration)
    n = sc.n_steps
    print(f"\n== {plant_name}: {controller}, {duration:g} s ({n} steps of {sc.dt * 1e3:g} ms)")

    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        exoctl.simulate(sc)
        walls.append(time.perf_counter() - t0)
    print(
        f"exoctl.simulate wall time (set-up, self-check, loop): min {min(walls):.3f} s, "
        f"median {statistics.median(walls):.3f} s over {repeat}"
    )

    job = exoctl.job_for(sc)
    loops, plant_parts = [], []
    cost = _timer_cost()
    for _ in range(repeat):
        plant = _plant(sc)
        t0 = time.perf_counter_ns()
        _core.simulate(job, plant=plant)
        loops.append((time.perf_counter_ns() - t0) / n)
        timed = _Timed(_plant(sc))
        t0 = time.perf_counter_ns()
        _core.simulate(job, plant=timed)
        total = (time.perf_counter_ns() - t0) / n
        inside = max(timed.ns / n - cost, 0.0)
        plant_parts.append((total - 2 * cost, inside))
    loop = min(loops)
    total, inside = min(plant_parts)
    share = max(total - inside, 0.0) / total
    print(
        f"loop only (Rust runner + OpenSim plant): {loop / 1e3:.1f} µs/step, {loop * n / 1e9:.3f} s"
    )
    print("per-step split (timed plant proxy, least disturbed run):")
    print(f"  {'OpenSim step':<28} {inside / 1e3:8.2f} µs  (write, integrate, read)")
    print(f"  {'exoctl (runner + boundary)':<28} {(total - inside) / 1e3:8.2f} µs")
    print(f"exoctl share: {100 * share:.2f} % of a step")
    goal = "met" if share < 0.05 else "NOT met"
    print(f"goal exoctl share < 5 %: {goal}")
    if plant_name == "opensim-leg" and math.isclose(duration, 3.0):
        goal = "met" if min(walls) < 0.5 else "NOT met"
        print(f"goal 3 s opensim-leg co-simulation < 0.5 s wall: {goal} ({min(walls):.3f} s)")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return 0 (goals are reported, not enforced)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", choices=("opensim-leg", "opensim-human", "both"), default="both")
    parser.add_argument("--controller", choices=("afoftsmc", "csmc", "ftsmc"), default="afoftsmc")
    parser.add_argument("--leg-duration", type=float, default=3.0)
    parser.add_argument("--human-duration", type=float, default=1.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    import opensim

    load = os.getloadavg()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} CPUs, load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; Python {platform.python_version()}, "
        f"opensim {opensim.__version__}, exoctl {exoctl.__version__}"
    )
    if args.plant in ("opensim-leg", "both"):
        bench("opensim-leg", args.controller, args.leg_duration, args.repeat)
    if args.plant in ("opensim-human", "both"):
        bench("opensim-human", args.controller, args.human_duration, max(1, args.repeat // 5))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
