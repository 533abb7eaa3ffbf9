"""Measure the effect of each value exoctl chose where the paper gives none.

- CSMC / FTSMC reaching rate ``q_c`` (errata item 11): default 0.6 1/s, AFOFTSMC's sigma.
- FTSMC exponent ``alpha`` (errata item 11): default 3/5, AFOFTSMC's beta.
- Initial error (errata item 16): default e0 = (0, 0.0529, 0, 0), Table 1's shared knee
  maximum error read as an initial knee error; compared with no initial error.
- Disturbance (errata item 15): ``k`` in 5 sin(k) read as the step index (default) or as
  time in seconds (``sin_time`` at 1/(2 pi) Hz, i.e. 5 sin(t)).

Run from the repository root::

    python scripts/sweep_gaps.py [--plant continuous|discrete]

Columns as in ``sweep_memory.py``.
"""

from __future__ import annotations

import argparse
import math
import sys

import exoctl
from _sweep import run_table


def main(argv: list[str] | None = None) -> int:
    """Print one table per choice; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", choices=("continuous", "discrete"), default="continuous")
    args = parser.parse_args(argv)
    base = exoctl.Scenario.paper().replace(plant=args.plant)

    print("\nreaching rate q_c (1/s), default 0.6")
    run_table(
        (f"{c} q_c={q}", base.replace(controller=c, params={"q_c": q}))
        for c in ("csmc", "ftsmc")
        for q in (0.6, 5.0, 15.0, 50.0)
    )

    print("\nFTSMC terminal exponent alpha, default 0.6")
    run_table(
        (f"ftsmc alpha={a}", base.replace(controller="ftsmc", params={"alpha": a}))
        for a in (0.2, 0.6, 0.9)
    )

    print("\ninitial error e0 = x_d(0) - x(0), default (0, 0.0529, 0, 0)")
    run_table(
        (f"{c} e0={label}", base.replace(controller=c, initial_error=e0))
        for c in ("csmc", "ftsmc", "afoftsmc")
        for label, e0 in (("knee0.0529", (0.0, 0.0529, 0.0, 0.0)), ("zero", (0.0,) * 4))
    )

    print("\ndisturbance 5 sin(k): k = step index (default) or time in s")
    time_reading = exoctl.DisturbanceSpec(
        kind="sin_time", amplitude=5.0, frequency=1.0 / (2.0 * math.pi)
    )
    run_table(
        (f"{c} {label}", base.replace(controller=c, disturbance=d))
        for c in ("csmc", "ftsmc", "afoftsmc")
        for label, d in (("k=step", base.disturbance), ("k=seconds", time_reading))
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
