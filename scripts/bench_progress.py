"""What a progress callback costs a single built-in run, side by side in one process.

Times ``exoctl.simulate(scenario)`` (the fast path: the bare stop flag, no counter) and
``exoctl.simulate(scenario, progress=callback)`` (the counting watch and the callback at
the start, every 20 ms and at the end), alternating the two in each round so that load
on the machine hits both alike, and prints the median and quartiles of each. Run from
the repository root::

    python scripts/bench_progress.py [--rounds 200] [--duration 3] [--memory 100]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import exoctl


def main(argv: list[str] | None = None) -> int:
    """Print one line per variant; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--duration", type=float, default=3.0, help="s of simulated time")
    parser.add_argument("--memory", type=int, default=100, help="AFOFTSMC memory L")
    args = parser.parse_args(argv)
    sc = exoctl.Scenario.paper().replace(duration=args.duration, params={"memory": args.memory})
    calls = [0]

    def progress(done: int, total: int) -> None:
        calls[0] += 1

    variants = {"no progress": {}, "progress=callback": {"progress": progress}}
    for kwargs in variants.values():  # warm up: reference cache, first-call costs
        exoctl.simulate(sc, **kwargs)  # type: ignore[arg-type]
    laps: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, kwargs in variants.items():
            t0 = time.perf_counter()
            exoctl.simulate(sc, **kwargs)  # type: ignore[arg-type]
            laps[name].append(time.perf_counter() - t0)
    print(f"AFOFTSMC, {sc.n_steps} steps, L = {args.memory}, {args.rounds} rounds (ms per run):")
    med = {}
    for name, v in laps.items():
        q1, m, q3 = np.percentile(np.array(v) * 1e3, [25, 50, 75])
        med[name] = m
        print(f"  {name:<18} median {m:.3f}  quartiles {q1:.3f} .. {q3:.3f}")
    ratio = med["progress=callback"] / med["no progress"]
    print(
        f"  with progress / without: {ratio:.3f}; callback calls per run: "
        f"{calls[0] / (args.rounds + 1):.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
