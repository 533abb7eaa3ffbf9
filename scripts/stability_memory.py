"""Stability of AFOFTSMC's memory length L without a grid: prediction against simulation.

Linearises the error loop on the sliding surface with the finite GL memory
(``exoctl.analysis``: a recursion of order L + 1 whose gain is the describing function of
|e|^beta sgn e at amplitude A) and prints, as the Markdown tables of docs/studies.md:

1. per L of the memory sweep, the predicted limit cycle (amplitude where the spectral
   radius reaches 1, and its frequency) beside the sweep's max error over t >= 1.5 s on
   the continuous (default) and the discrete plant;
2. the spectral radius of the knee loop over L and the amplitude;
3. the predicted onset (the shortest L whose limit cycle exceeds the memory rule's
   threshold, 10x the late error of L = 1) beside the simulated one (the shortest L whose
   late error exceeds it, by bisection on L with the simulator), per joint;
4. the same onset over c2 and lambda (knee).

Run from the repository root::

    python scripts/stability_memory.py
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import exoctl
from exoctl import analysis
from sweep_memory import FLOOR_FACTOR, LATE_FROM_S, LENGTHS, late_max_error

RADIUS_LENGTHS = (50, 100, 150, 200, 300)
RADIUS_AMPLITUDES = (1e-4, 1e-3, 1e-2, 1e-1)
SENSITIVITY = ((50.0, -1.7), (100.0, -1.7), (200.0, -1.7), (100.0, -1.5), (100.0, -1.9))
JOINTS = ("hip", "knee")


def base(plant: str = "continuous") -> exoctl.Scenario:
    """The memory sweep's scenario: the paper's, with AFOFTSMC."""
    return exoctl.Scenario.paper().replace(controller="afoftsmc", plant=plant)


def loop_params(scenario: exoctl.Scenario, joint: int) -> dict[str, float]:
    """c1, c2, lambda, beta and T of one joint's surface loop in ``scenario``."""
    p = {**exoctl.controller_defaults("afoftsmc"), **scenario.params}
    return {
        "c1": float(p["c1"][joint]),
        "c2": float(p["c2"][joint]),
        "lam": float(p["lambda"]),
        "beta": float(p["beta"]),
        "dt": float(scenario.dt),
    }


def late(scenario: exoctl.Scenario, memory: int) -> np.ndarray:
    """Per-joint late max error at ``memory``; inf where the run diverged."""
    v = late_max_error(scenario.replace(params={**scenario.params, "memory": memory}))
    return np.full(2, np.inf) if v is None else v


def predicted_onset(scenario: exoctl.Scenario, joint: int, threshold: float) -> int | None:
    """The shortest L whose describing-function limit cycle exceeds ``threshold``."""
    return analysis.onset_memory(threshold, **loop_params(scenario, joint))


def simulated_onset(scenario: exoctl.Scenario, joint: int, threshold: float) -> int | None:
    """The shortest L whose simulated late max error exceeds ``threshold``."""
    return analysis.first_memory(lambda n: bool(late(scenario, n)[joint] > threshold), 4096)


def fmt(x: float) -> str:
    """Three significant digits, or what a diverged run or an empty value is."""
    if not np.isfinite(x):
        return "diverged" if x > 0 else "-"
    return f"{x:.3g}" if 1e-3 <= abs(x) < 1e4 else f"{x:.2e}"


def limit_cycle_table(lengths: list[int]) -> None:
    """Table 1: predicted limit cycle against the sweep's late error, per L."""
    cont, disc = base(), base("discrete")
    print(
        "| L | predicted f (Hz), hip / knee | predicted amplitude (rad), hip / knee "
        "| late max, continuous, hip / knee | late max, discrete, hip / knee |"
    )
    print("|---|---|---|---|---|")
    for n in lengths:
        cycles = [analysis.limit_cycle_amplitude(n, **loop_params(cont, j)) for j in range(2)]
        lc, ld = late(cont, n), late(disc, n)
        print(
            f"| {n} | {cycles[0][1]:.2f} / {cycles[1][1]:.2f} "
            f"| {fmt(cycles[0][0])} / {fmt(cycles[1][0])} "
            f"| {fmt(lc[0])} / {fmt(lc[1])} | {fmt(ld[0])} / {fmt(ld[1])} |"
        )


def radius_table() -> None:
    """Table 2: the knee loop's spectral radius over L and amplitude."""
    p = loop_params(base(), 1)
    heads = " | ".join(f"A = {a:g} rad" for a in RADIUS_AMPLITUDES)
    print(f"| L | {heads} |")
    print("|---|" + "---|" * len(RADIUS_AMPLITUDES))
    for n in RADIUS_LENGTHS:
        w = analysis.gl_weights(p["lam"], n)
        cells = []
        for a in RADIUS_AMPLITUDES:
            gain = analysis.loop_gain(a, c2=p["c2"], lam=p["lam"], beta=p["beta"], dt=p["dt"])
            cells.append(f"{analysis.spectral_radius(gain, w, c1=p['c1'], dt=p['dt']):.6f}")
        print(f"| {n} | " + " | ".join(cells) + " |")


def onset_table() -> list[float]:
    """Table 3: predicted and simulated onset per joint; returns the thresholds."""
    sc = base()
    floor = late(sc, 1)
    thresholds = [FLOOR_FACTOR * float(f) for f in floor]
    pred = [predicted_onset(sc, j, thresholds[j]) for j in range(2)]
    sim = [simulated_onset(sc, j, thresholds[j]) for j in range(2)]
    print("| joint | threshold (rad) | predicted onset L | simulated onset L |")
    print("|---|---|---|---|")
    for j, name in enumerate(JOINTS):
        print(f"| {name} | {fmt(thresholds[j])} | {pred[j]} | {sim[j]} |")
    both_pred = min(x for x in pred if x is not None)
    both_sim = min(x for x in sim if x is not None)
    print(f"| either (the rule) | | {both_pred} | {both_sim} |")
    return thresholds


def sensitivity_table(threshold: float) -> None:
    """Table 4: knee onset over c2 and lambda, at the default's knee threshold."""
    print("| c2 | lambda | predicted onset L (knee) | simulated onset L (knee) |")
    print("|---|---|---|---|")
    for c2, lam in SENSITIVITY:
        sc = base().replace(params={"c2": [c2, c2], "lambda": lam})
        print(
            f"| {c2:g} | {lam:g} | {predicted_onset(sc, 1, threshold)} "
            f"| {simulated_onset(sc, 1, threshold)} |"
        )


def main(argv: list[str] | None = None) -> int:
    """Print the four tables, separated by blank lines; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lengths", type=int, nargs="+", default=list(LENGTHS))
    args = parser.parse_args(argv)
    limit_cycle_table(args.lengths)
    print()
    radius_table()
    print()
    thresholds = onset_table()
    print()
    sensitivity_table(thresholds[1])
    print(f"\n(late max: max |e| over t >= {LATE_FROM_S} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
