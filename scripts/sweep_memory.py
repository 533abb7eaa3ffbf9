"""Sweep the AFOFTSMC memory length L on the paper's scenario: evidence for the default.

The paper does not give L, the number of past samples the Grünwald-Letnikov operator of
the fractional sliding surface keeps (errata item 6). With lambda = -1.7 the GL weights grow
with the lag, w_j ~ j^0.7 / Gamma(1.7), so in a finite window the oldest sample weighs most
and L changes the closed loop qualitatively. Run from the repository root::

    python scripts/sweep_memory.py [--plant continuous|discrete|both] [--lengths 1 10 ...]

For each L it prints hip/knee RMSE, MAE and maximum error (rad), peak torque (N·m) and
chattering (mean |u(k) - u(k-1)|, N·m per step), or the step at which the run diverged,
and the maximum error over the second half of the run (t >= 1.5 s), after the initial
error has decayed.

The rule for the default: **the longest L whose second-half maximum error stays within
10x that of L = 1 at both joints.** L = 1 is the memoryless floor (its fractional term is
negligible); staying within one order of magnitude of it means the fractional term acts
without destabilising the slow error loop, which with longer memories oscillates with
growing amplitude. The script prints the L this rule picks (on the continuous plant, the
default) and exits 1 if it is not ``exoctl.controller_defaults("afoftsmc")["memory"]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import exoctl
from _sweep import run_table

LENGTHS = (1, 10, 30, 50, 100, 150, 200, 300, 1000, 3000)
FLOOR_FACTOR = 10.0
LATE_FROM_S = 1.5


def late_max_error(scenario: exoctl.Scenario) -> np.ndarray | None:
    """Per-joint max |e| over t >= 1.5 s, or None if the run diverged."""
    try:
        result = exoctl.simulate(scenario)
    except exoctl.DivergenceError:
        return None
    late = result.t >= LATE_FROM_S
    return np.abs(result.e[:, late]).max(axis=1)


def main(argv: list[str] | None = None) -> int:
    """Print one table per plant and the rule's pick; return 1 if it is not the default."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", choices=("continuous", "discrete", "both"), default="both")
    parser.add_argument("--lengths", type=int, nargs="+", default=list(LENGTHS))
    args = parser.parse_args(argv)
    plants = ("continuous", "discrete") if args.plant == "both" else (args.plant,)
    default = exoctl.controller_defaults("afoftsmc")["memory"]
    print(f"AFOFTSMC memory sweep on Scenario.paper(); default memory = {default}")
    status = 0
    for plant in plants:
        base = exoctl.Scenario.paper().replace(controller="afoftsmc", plant=plant)
        print(f"\nplant = {plant}")
        cases = [(f"L={n}", base.replace(params={"memory": n})) for n in args.lengths]
        run_table(cases)
        late = {n: late_max_error(sc) for n, (_, sc) in zip(args.lengths, cases, strict=True)}
        print(f"\nmax |e| for t >= {LATE_FROM_S} s (hip, knee), rad:")
        for n, v in late.items():
            print(f"  L={n:<6} " + ("diverged" if v is None else f"{v[0]:.3e}  {v[1]:.3e}"))
        floor = late.get(1)
        if floor is None:
            print("rule not evaluated: L = 1 is not in the sweep (or diverged)")
            continue
        ok = [n for n, v in late.items() if v is not None and np.all(v <= FLOOR_FACTOR * floor)]
        pick = max(ok)
        print(f"rule (longest L within {FLOOR_FACTOR:g}x the L=1 floor): L = {pick}")
        if plant == "continuous" and set(LENGTHS) <= set(args.lengths) and pick != default:
            print(f"the rule picks {pick}, but the default memory is {default}")
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
