"""Benchmark the OpenSim co-simulation: wall time, and each step split into its parts.

Per step the loop (``exoctl.opensim_plant.OpenSimPlant.run``) does:

- **read**: four OpenSim calls for ``q`` and ``q̇`` (``Coordinate.getValue`` /
  ``getSpeedValue`` on the Manager's state);
- **controller**: ``exoctl.Controller.step``, the Rust controller through the bindings;
- **write**: two ``setOverrideActuation`` calls;
- **integrate**: ``Manager.integrate((k + 1) T)``;
- **bookkeeping**: exoctl's finiteness checks and the appends that record the run.

The split comes from a copy of that loop with a ``perf_counter_ns`` between the parts (the
timer's own cost is measured and subtracted). exoctl's share is controller + bookkeeping;
the uninstrumented loop's time per step is printed beside the instrumented total.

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
from collections.abc import Sequence
from typing import Any

import numpy as np

import exoctl
from exoctl import opensim_plant
from exoctl.simulation import reference_trajectory

PARTS = ("read", "controller", "write", "integrate", "bookkeeping")
EXOCTL_PARTS = ("controller", "bookkeeping")


def _inputs(sc: exoctl.Scenario) -> tuple[list[Any], tuple[float, ...], Any]:
    q_ref, qd_ref = reference_trajectory(sc)
    reference = [
        (float(a), float(b), float(c), float(d))
        for a, b, c, d in zip(q_ref[0], q_ref[1], qd_ref[0], qd_ref[1], strict=True)
    ]
    x0 = tuple(np.asarray(reference[0]) - np.asarray(sc.initial_error))
    disturbance = opensim_plant.disturbance_series(sc)
    return reference, x0, disturbance


def _fresh(sc: exoctl.Scenario) -> tuple[opensim_plant.OpenSimPlant, exoctl.Controller]:
    _, x0, _ = _inputs(sc)
    plant = opensim_plant.plant_for(sc)
    plant.reset(x0)
    ctrl = exoctl.Controller(sc.controller, sc.core_params(), leg=sc.leg.build(), dt=sc.dt)
    return plant, ctrl


def _timer_cost() -> float:
    clock = time.perf_counter_ns
    n = 200_000
    t0 = clock()
    for _ in range(n):
        clock()
    return (clock() - t0) / n


def instrumented(
    plant: opensim_plant.OpenSimPlant,
    ctrl: exoctl.Controller,
    reference: Sequence[Any],
    disturbance: Sequence[Any],
) -> dict[str, float]:
    """The production loop with a timer between its parts; mean ns per step of each part."""
    clock = time.perf_counter_ns
    manager = plant._manager
    hip, knee = plant._coords
    motor_hip, motor_knee = plant._motors
    step, dt, isfinite = ctrl.step, plant.dt, math.isfinite
    xs: list[Any] = []
    us: list[Any] = []
    ss: list[Any] = []
    acc = dict.fromkeys(PARTS, 0)
    n = len(reference) - 1
    for k in range(n):
        t0 = clock()
        st = manager.getState()
        x = (hip.getValue(st), knee.getValue(st), hip.getSpeedValue(st), knee.getSpeedValue(st))
        t1 = clock()
        ok = isfinite(x[0] + x[1] + x[2] + x[3])
        t2 = clock()
        u, s = step(x, reference[k], reference[k + 1])
        t3 = clock()
        ok = ok and isfinite(u[0] + u[1] + s[0] + s[1])
        xs.append(x)
        us.append(u)
        ss.append(s)
        d = disturbance[k]
        a, b = u[0] + d[0], u[1] + d[1]
        t4 = clock()
        motor_hip.setOverrideActuation(st, a)
        motor_knee.setOverrideActuation(st, b)
        t5 = clock()
        manager.integrate((k + 1) * dt)
        t6 = clock()
        assert ok
        acc["read"] += t1 - t0
        acc["bookkeeping"] += (t2 - t1) + (t4 - t3)
        acc["controller"] += t3 - t2
        acc["write"] += t5 - t4
        acc["integrate"] += t6 - t5
    # Six timer calls per step, each part is bracketed by two: one timer cost per interval.
    cost = _timer_cost()
    out = {p: acc[p] / n for p in PARTS}
    for p in PARTS:
        intervals = 2 if p == "bookkeeping" else 1
        out[p] = max(out[p] - intervals * cost, 0.0)
    return out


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

    reference, _, disturbance = _inputs(sc)
    loops, splits = [], []
    for _ in range(repeat):
        plant, ctrl = _fresh(sc)
        t0 = time.perf_counter_ns()
        plant.run(ctrl, reference, disturbance)
        loops.append((time.perf_counter_ns() - t0) / n)
        plant, ctrl = _fresh(sc)
        splits.append(instrumented(plant, ctrl, reference, disturbance))
    loop = min(loops)
    split = {p: min(s[p] for s in splits) for p in PARTS}
    total = sum(split.values())
    print(f"loop only (OpenSimPlant.run): {loop / 1e3:.1f} µs/step, {loop * n / 1e9:.3f} s")
    print("per-step split (instrumented loop, min over runs):")
    for p in PARTS:
        owner = "exoctl" if p in EXOCTL_PARTS else "OpenSim"
        print(f"  {p:<12} {split[p] / 1e3:8.2f} µs  {100 * split[p] / total:6.2f} %  ({owner})")
    share = sum(split[p] for p in EXOCTL_PARTS) / total
    print(f"  {'total':<12} {total / 1e3:8.2f} µs")
    print(f"exoctl share (controller + bookkeeping): {100 * share:.2f} % of a step")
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
