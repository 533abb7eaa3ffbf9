"""Steps per second of the Gymnasium environments (exoctl.envs), for BENCHMARKS.md.

    python scripts/bench_env.py            # about a minute; prints the table and the machine
    python scripts/bench_env.py --quick    # a few seconds, smaller counts (a smoke run)

Every configuration runs the default episode set (``exoctl.envs.default_scenarios``: the
paper's setup behind the exoskeleton's limits, 3 subjects, 3 disturbances, 4 start
times) under a constant action, so the policy costs nothing and the numbers are the
environment's own, resets included (episodes end at the joint-limit stop or after
3000 steps). The process is pinned to one CPU: the environments run on one core.
Wall-clock rates are the best and the median of `--repeats` timed runs (the machine is
shared: the best run is the one least disturbed); the last column divides by the
process's CPU time instead, which other processes on the same core do not inflate.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import gymnasium
import numpy as np

import exoctl
import exoctl.envs as envs
from exoctl import _core


def _cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown CPU"
    fields = dict(line.split(":", 1) for line in out.splitlines() if ":" in line)
    name = fields.get("Model name", "unknown CPU").strip()
    return f"{name}, {fields.get('CPU(s)', '?').strip()} logical CPUs"


Bench = tuple[Callable[[], None], Callable[[], int]]


def _timed(bench: Bench, repeats: int) -> tuple[float, float, float]:
    """Rates of a benchmark's `run` (which returns its step count; its seeded first reset,
    `prepare`, is not timed), steps per second: the best and the median over `repeats`
    runs of wall time, and the best per second of this process's CPU time (what one core
    does when other processes take turns on it)."""
    prepare, run = bench
    wall, cpu = [], []
    for _ in range(repeats):
        prepare()
        start, start_cpu = time.perf_counter(), time.process_time()
        steps = run()
        wall.append(steps / (time.perf_counter() - start))
        cpu.append(steps / (time.process_time() - start_cpu))
    return max(wall), statistics.median(wall), max(cpu)


def single(steps: int, make: Callable[[], gymnasium.Env]) -> Bench:
    env = make()
    action = np.zeros(2)

    def run() -> int:
        step = env.step
        for _ in range(steps):
            _, _, terminated, truncated, _ = step(action)
            if terminated or truncated:
                env.reset()
        return steps

    def prepare() -> None:
        env.reset(seed=0)

    return prepare, run


def vector(steps: int, num_envs: int, **kwargs: object) -> Bench:
    vec = envs.GaitTrackingVectorEnv(num_envs, **kwargs)  # type: ignore[arg-type]
    actions = np.zeros((num_envs, 2))

    def run() -> int:
        for _ in range(steps):
            vec.step(actions)
        return steps * num_envs

    def prepare() -> None:
        vec.reset(seed=0)

    return prepare, run


def runner(runs: int) -> Bench:
    """The same closed loop through ``exoctl._core.simulate`` (a whole run per call, the
    trace kept): what one step costs without the environment around it."""
    scenario = envs.default_scenarios()[0]
    job = exoctl.job_for(scenario)

    def run() -> int:
        for _ in range(runs):
            _core.simulate(job)
        return runs * job.steps

    return lambda: None, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small counts: a smoke run")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    one, many, n = (2_000, 20, 256) if args.quick else (200_000, 2_000, 256)
    repeats = 1 if args.quick else args.repeats
    load_start = os.getloadavg()
    rows: list[tuple[str, float, float, float, str]] = []
    for label, kwargs in [("torque", {}), ("residual to AFOFTSMC", {"residual_to": "afoftsmc"})]:
        rate = _timed(single(one, lambda kw=kwargs: envs.GaitTrackingEnv(**kw)), repeats)
        rows.append((f"1 env, {label}, GaitTrackingEnv", *rate, ">= 100,000"))
    rate = _timed(single(one, lambda: gymnasium.make(envs.ENV_ID, residual_to="afoftsmc")), repeats)
    rows.append(("1 env, residual to AFOFTSMC, gymnasium.make (checker wrappers)", *rate, ""))
    for label, kwargs in [("torque", {}), ("residual to AFOFTSMC", {"residual_to": "afoftsmc"})]:
        rate = _timed(vector(many, n, **kwargs), repeats)
        rows.append((f"{n} envs, {label}, GaitTrackingVectorEnv", *rate, ">= 1,000,000"))
    rate = _timed(runner(2 if args.quick else 60), repeats)
    rows.append(("for comparison: exoctl.simulate of the first episode (AFOFTSMC)", *rate, ""))
    load_end = os.getloadavg()

    print(f"- date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"- CPU: {_cpu()}; pinned to one CPU")
    print(
        f"- Python {platform.python_version()}, exoctl {exoctl.__version__}, "
        f"gymnasium {gymnasium.__version__}"
    )
    print(
        f"- load average at start: {' '.join(f'{x:.2f}' for x in load_start)}; "
        f"at the end: {' '.join(f'{x:.2f}' for x in load_end)}"
    )
    print()
    print("| configuration | best steps/s | median steps/s | steps per CPU-second | goal |")
    print("|---|---|---|---|---|")
    for name, best, median, cpu, goal in rows:
        print(f"| {name} | {best:,.0f} | {median:,.0f} | {cpu:,.0f} | {goal} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
