"""How each controller behaves behind actuator limits (issue: trustworthy under faults).

Runs the paper's scenario for each controller with no limits, with the documented
exoskeleton profile (``LimitsSpec.exoskeleton()``: 100 N·m, 1e4 N·m/s, joint range) and
with a tighter 40 N·m / 2e3 N·m/s profile, and prints the usual error and torque columns
plus the share of steps at the torque limit. Run from the repository root::

    python scripts/sweep_limits.py [--plant continuous|discrete]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import exoctl
from _sweep import run_table
from exoctl import LimitsSpec

TIGHT = LimitsSpec(max_torque=(40.0, 40.0), max_rate=(2e3, 2e3))


def main(argv: list[str] | None = None) -> int:
    """Print the table and the saturated share; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", choices=("continuous", "discrete"), default="continuous")
    args = parser.parse_args(argv)
    base = exoctl.Scenario.paper().replace(plant=args.plant)
    profiles = {"none": LimitsSpec(), "exoskeleton": LimitsSpec.exoskeleton(), "tight": TIGHT}
    cases = [
        (f"{c} limits={p}", base.replace(controller=c, limits=lim))
        for c in ("csmc", "ftsmc", "afoftsmc")
        for p, lim in profiles.items()
    ]
    run_table(cases)
    print("\nshare of steps at the torque limit (hip, knee):")
    for label, sc in cases:
        if sc.limits.max_torque is None:
            continue
        try:
            res = exoctl.simulate(sc)
        except exoctl.ExoError as exc:
            print(f"  {label}: {type(exc).__name__}: {exc}")
            continue
        cap = np.asarray(sc.limits.max_torque)[:, None]
        share = (np.abs(res.tau) >= cap * (1 - 1e-12)).mean(axis=1)
        print(f"  {label}: {share[0]:.3%}, {share[1]:.3%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
