"""Compare the paper's ambiguous readings: AFOFTSMC ``fractional_at`` and FTSMC ``law``.

- AFOFTSMC ``fractional_at``: eq. (17) uses the fractional term at step k, although
  e1(k+1) is already known at step k; ``"next"`` uses it at k+1 (then the nominal closed
  loop obeys eq. (19) exactly), ``"current"`` at k (errata item 10).
- FTSMC ``law``: ``"literal"`` is eq. (51) as printed, whose last term makes the reaching
  law anti-stable; ``"consistent"`` is derived from the surface (52) and Gao's reaching law
  (errata item 12).

Run from the repository root::

    python scripts/sweep_variants.py [--plant continuous|discrete|both]

Columns as in ``sweep_memory.py``; a diverged run shows the step and time instead.
"""

from __future__ import annotations

import argparse
import sys

import exoctl
from _sweep import run_table


def main(argv: list[str] | None = None) -> int:
    """Print one table per plant; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", choices=("continuous", "discrete", "both"), default="both")
    args = parser.parse_args(argv)
    plants = ("continuous", "discrete") if args.plant == "both" else (args.plant,)
    for plant in plants:
        base = exoctl.Scenario.paper().replace(plant=plant)
        print(f"\nplant = {plant}")
        cases = [
            (
                f"afoftsmc fractional_at={at}",
                base.replace(controller="afoftsmc", params={"fractional_at": at}),
            )
            for at in ("next", "current")
        ]
        cases += [
            (f"ftsmc law={law}", base.replace(controller="ftsmc", params={"law": law}))
            for law in ("consistent", "literal")
        ]
        run_table(cases)
    return 0


if __name__ == "__main__":
    sys.exit(main())
